import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxctrl
from jaxctrl.plants import PlanarChain

from conftest import MANIPULATORS

angles = st.floats(-np.pi, np.pi, allow_nan=False)
rates = st.floats(-5.0, 5.0, allow_nan=False)


def _vec(draw_list, n):
    return jnp.asarray(draw_list[:n], dtype=float)


def test_registry_names_and_defaults():
    assert set(jaxctrl.plants.names()) == {
        "single_link_rigid", "single_link_flexible", "two_link", "two_link_lab",
        "three_link_planar", "otdirm", "otdirm_published"}
    arm = jaxctrl.plants.make("two_link")
    assert float(arm.m1) == 10.0 and float(arm.L2) == 0.5 and float(arm.g) == 9.8
    lab = jaxctrl.plants.make("two_link_lab")
    np.testing.assert_allclose(lab.joint_friction.viscous, [0.2, 0.4])
    np.testing.assert_allclose(lab.joint_friction.coulomb, [0.12, 0.16])
    three = jaxctrl.plants.make("three_link_planar")
    np.testing.assert_allclose(three.masses, [5.4, 29.5, 18.5])
    ot = jaxctrl.plants.make("otdirm")
    assert float(ot.g) == 9.81
    np.testing.assert_allclose(ot.joint_friction.viscous, [20, 4, 4])
    assert float(jaxctrl.plants.make("two_link", m2=12.0).m2) == 12.0


@pytest.mark.parametrize("name,param", [
    ("two_link", "m1"), ("two_link", "L2"), ("two_link_lab", "m2"), ("three_link_planar", "L3"),
    ("otdirm", "m3"), ("otdirm_published", "L1"), ("single_link_rigid", "Jm"),
    ("single_link_flexible", "Ja"), ("single_link_flexible", "ka")])
@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_nonpositive_parameter_raises_naming_it(name, param, bad):
    with pytest.raises(ValueError, match=f"'{param}'"):
        jaxctrl.plants.make(name, **{param: bad})


def test_unknown_plant_and_parameter():
    with pytest.raises(ValueError, match="valid plants are"):
        jaxctrl.plants.make("scara")
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['mass'\]"):
        jaxctrl.plants.make("two_link", mass=3.0)
    with pytest.raises(ValueError, match="'friction'"):
        jaxctrl.plants.make("two_link", friction=jaxctrl.Friction([1.0], [0.0]))
    with pytest.raises(ValueError, match="'viscous'"):
        jaxctrl.Friction(viscous=[-1.0, 0.0], coulomb=[0.0, 0.0])


@jax.jit
def _skew_defect_jit(plant, q, qd):
    _, d_dot = jax.jvp(plant.mass_matrix, (q,), (qd,))
    n_mat = d_dot - 2 * plant.coriolis(q, qd)
    return jnp.max(jnp.abs(n_mat + n_mat.T))


def _skew_defect(plant, q, qd):
    """max |(D_dot - 2C) + (D_dot - 2C)^T| with D_dot = dD/dq . qd by forward mode."""
    return float(_skew_defect_jit(plant, q, qd))


@jax.jit
def _mass_and_eigs(plant, q):
    D = plant.mass_matrix(q)
    return D, jnp.linalg.eigvalsh(D)


@pytest.mark.parametrize("name", MANIPULATORS)
@settings(max_examples=25, deadline=None)
@given(q=st.lists(angles, min_size=3, max_size=3), qd=st.lists(rates, min_size=3, max_size=3))
def test_mass_matrix_spd_and_skew_symmetry(name, q, qd):
    plant = jaxctrl.plants.make(name)
    n = plant.n_dof
    q, qd = _vec(q, n), _vec(qd, n)
    D, eigs = _mass_and_eigs(plant, q)
    np.testing.assert_allclose(D, D.T, atol=1e-14)
    assert float(jnp.min(eigs)) > 0
    assert _skew_defect(plant, q, qd) < 1e-10
    np.testing.assert_allclose(_coriolis_pair(plant, q, qd)[0], _coriolis_pair(plant, q, qd)[1],
                               atol=1e-12)


@jax.jit
def _coriolis_pair(plant, q, qd):
    return plant.coriolis_torque(q, qd), plant.coriolis(q, qd) @ qd


def test_otdirm_published_fails_the_identities_as_documented():
    plant = jaxctrl.plants.make("otdirm_published")
    q, qd = jnp.array([0.3, 0.7, 0.1]), jnp.array([1.0, -0.5, 0.4])
    # D11 depends on q1 (a rotation about a vertical axis cannot change T) ...
    d_q1 = jax.jacfwd(lambda a: plant.mass_matrix(q.at[0].set(a))[0, 0])(q[0])
    assert abs(float(d_q1)) > 1e-3
    # ... and D_dot - 2C is not skew-symmetric.
    assert _skew_defect(plant, q, qd) > 1e-2


def test_two_link_equals_its_lagrangian_twin():
    hand = jaxctrl.plants.make("two_link")
    twin = PlanarChain(masses=[10.0, 10.0], lengths=[0.5, 0.5], g=9.8)
    @jax.jit
    @jax.vmap
    def terms(plant, x):
        q, qd = x[:2], x[2:]
        return (plant.mass_matrix(q), plant.coriolis(q, qd), plant.gravity(q),
                plant.potential_energy(q))

    xs = jax.random.uniform(jax.random.key(0), (200, 4), minval=-3, maxval=3)
    batch = lambda p: jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (200,) + a.shape), p)
    for a, b in zip(terms(batch(hand), xs), terms(batch(twin), xs)):
        np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)


def test_two_link_matches_printed_equation_3_24():
    arm = jaxctrl.plants.make("two_link")
    m1 = m2 = 10.0; L1 = L2 = 0.5; g = 9.8
    q1, q2, qd1, qd2 = 0.4, -1.1, 0.7, -0.3
    q, qd = jnp.array([q1, q2]), jnp.array([qd1, qd2])
    D = arm.mass_matrix(q)
    c2 = np.cos(q2)
    np.testing.assert_allclose(D[0, 0], (m1 / 3 + m2) * L1**2 + m2 * L2**2 / 3 + m2 * L1 * L2 * c2)
    np.testing.assert_allclose(D[0, 1], m2 * (L2**2 / 3 + 0.5 * L1 * L2 * c2))
    np.testing.assert_allclose(D[1, 1], m2 * L2**2 / 3)
    s2 = np.sin(q2)
    C1 = -m2 * L1 * L2 * s2 * qd1 - 0.5 * m2 * L1 * L2 * s2 * qd2
    C2 = 0.5 * m2 * L1 * L2 * s2 * qd1
    np.testing.assert_allclose(arm.coriolis(q, qd) @ qd, [C1 * qd2, C2 * qd1], atol=1e-13)
    G1 = ((0.5 * m1 + m2) * L1 * np.cos(q1) + 0.5 * m2 * L2 * np.cos(q1 + q2)) * g
    np.testing.assert_allclose(arm.gravity(q), [G1, 0.5 * m2 * L2 * np.cos(q1 + q2) * g])


def test_otdirm_lagrangian_entries_match_notes():
    p = jaxctrl.plants.make("otdirm")
    m1, m2, m3, L1, L2, g = 3.0, 2.0, 2.5, 0.14, 0.32, 9.81
    q = jnp.array([0.4, 0.9, 0.2])
    c2, s2 = np.cos(0.9), np.sin(0.9)
    D = np.asarray(p.mass_matrix(q))
    expected = np.array([
        [m1 * L1**2 / 3 + m2 * (L1 + L2 * c2 / 2) ** 2 + m3 * (L1 + L2 * c2) ** 2, 0, 0],
        [0, m2 * L2**2 / 4 + m3 * L2**2, m3 * L2 * c2],
        [0, m3 * L2 * c2, m3]])
    np.testing.assert_allclose(D, expected, atol=1e-13)
    np.testing.assert_allclose(p.potential_energy(q), (m2 / 2 + m3) * g * L2 * s2 + m3 * g * 0.2)
    np.testing.assert_allclose(p.gravity(q), [0, (m2 / 2 + m3) * g * L2 * c2, m3 * g], atol=1e-13)


def test_flexible_link_matches_second_order_equations():
    """(1.14)-(1.17) against (1.11)-(1.12) written out directly."""
    p = jaxctrl.plants.make("single_link_flexible")
    Jm, Ja, fm, ka, da, r = 9e-4, 10.9, 6.3e-2, 1.5e5, 70.0, 1 / 118
    phi_m, phi_a, w_m, w_a, tau = 0.3, 0.002, 1.5, 0.01, 0.2
    x = jnp.array([phi_m, r * phi_m - phi_a, w_m, w_a])
    dx = np.asarray(p.dynamics(0.0, x, jnp.array([tau])))
    acc_m = (tau - fm * w_m - r * da * (r * w_m - w_a) - r * ka * (r * phi_m - phi_a)) / Jm
    acc_a = (da * (r * w_m - w_a) + ka * (r * phi_m - phi_a)) / Ja
    np.testing.assert_allclose(dx, [w_m, r * w_m - w_a, acc_m, acc_a], rtol=1e-12)
    rigid = p.nominal_model
    np.testing.assert_allclose(rigid.mass_matrix(jnp.zeros(1)), [[Jm + r**2 * Ja]])


def test_flexible_link_tends_to_rigid_when_stiff():
    scn_kwargs = dict(t1=0.5, dt=1e-4, disturbance=None)
    stiff = jaxctrl.plants.make("single_link_flexible", ka=1e9, da=1e4)
    rigid = jaxctrl.plants.make("single_link_rigid")
    out = []
    for plant in (stiff, rigid):
        scn = jaxctrl.scenarios.make("single_link_ch2", plant=plant, **scn_kwargs)
        ctrl = jaxctrl.controllers.make("pd", rigid)
        out.append(jaxctrl.simulate(scn, ctrl, solver="dopri5", rtol=1e-9, atol=1e-11, save_every=100).q)
    np.testing.assert_allclose(out[0], out[1], atol=2e-4)


ENERGY_PLANTS = ["two_link", "two_link_lab", "three_link_planar", "otdirm"]


@pytest.mark.parametrize("name", ENERGY_PLANTS)
def test_energy_conserved_without_friction_or_input(name):
    plant = jaxctrl.plants.make(name, friction=False)
    n = plant.n_dof
    q0 = jnp.linspace(0.3, 0.9, n)
    scn = jaxctrl.Scenario(
        plant=plant, reference=jaxctrl.references.Sinusoids(jnp.zeros((n, 1)), jnp.ones((n, 1))),
        disturbance=jaxctrl.disturbances.NoDisturbance(), q0=q0, qd0=jnp.full(n, 0.5),
        t1=5.0, dt=1e-2)
    ctrl = jaxctrl.controllers.make("zero", plant)
    traj = jaxctrl.simulate(scn, ctrl, solver="dopri8", rtol=1e-13, atol=1e-13, save_every=10)
    assert int(traj.status) == 0
    energy = jax.vmap(plant.energy)(traj.q, traj.qd)
    kinetic = jax.vmap(plant.kinetic_energy)(traj.q, traj.qd)
    scale = max(abs(float(energy[0])), float(jnp.max(kinetic)))
    drift = float(jnp.max(jnp.abs(energy - energy[0]))) / scale
    assert drift < 1e-8, drift
    assert float(jnp.max(kinetic)) > 0.1 * scale  # the arm really moved
