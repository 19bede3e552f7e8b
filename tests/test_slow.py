"""Long checks: `python -m pytest -m slow`."""

import time

import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl


@pytest.mark.slow
@pytest.mark.parametrize("name", ["otdirm_ch4", "three_link_ch3", "two_link_lab"])
def test_thesis_grid_30s_at_1e4(name):
    """The thesis's 0..30 s grid at 1e-4 s (300 001 samples) stays affordable and bounded."""
    scn = jaxctrl.scenarios.make(name, t1=30.0, dt=1e-4)
    ctrl = jaxctrl.controllers.make("pid", scn.plant)
    start = time.perf_counter()
    traj = jaxctrl.simulate(scn, ctrl)
    traj.q.block_until_ready()
    assert time.perf_counter() - start < 120
    assert traj.q.shape == (300_001, scn.n_dof) and int(traj.status) == 0
    tail = np.asarray(traj.error)[-60_000:]
    assert np.max(np.abs(tail)) < 0.5
    # the 2-norm of input depends on the grid (NOTES item 9): 10x the samples ~ sqrt(10)x
    coarse = jaxctrl.simulate(scn, ctrl, save_every=10)
    ratio = np.asarray(jaxctrl.metrics.input_2norm(traj.ts, traj.tau) /
                       jaxctrl.metrics.input_2norm(coarse.ts, coarse.tau))
    np.testing.assert_allclose(ratio, np.sqrt(10), rtol=0.05)


@pytest.mark.slow
def test_energy_conserved_over_30s_otdirm():
    plant = jaxctrl.plants.make("otdirm", friction=False)
    scn = jaxctrl.Scenario(plant=plant, reference=jaxctrl.references.Sinusoids.sin_cos(["sin", "cos", "cos"]),
                           disturbance=jaxctrl.disturbances.NoDisturbance(), q0=jnp.array([0.3, 0.5, 0.1]),
                           qd0=jnp.array([1.0, -0.5, 0.2]), t1=30.0, dt=1e-2)
    traj = jaxctrl.simulate(scn, jaxctrl.controllers.make("zero", plant), solver="dopri8",
                            rtol=1e-13, atol=1e-13, save_every=10)
    energy = np.asarray(jax_energy(plant, traj))
    assert np.max(np.abs(energy - energy[0])) / abs(energy[0]) < 1e-7


def jax_energy(plant, traj):
    import jax
    return jax.vmap(plant.energy)(traj.q, traj.qd)


@pytest.mark.slow
def test_tune_with_no_arguments_reaches_a_controller_that_tracks(tmp_path):
    """The README's first command: every tuner ends below ISTE 1e-4 on the default 3 s."""
    import json

    from jaxctrl.cli import main

    assert main(["tune", "--no-progress", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert set(result) == {"pso", "ga", "nelder_mead", "gradient"}
    for name, r in result.items():
        assert r["best_cost"] <= 1e-4, (name, r["best_cost"])
        # issue 23: the optimum is one the integrator resolves (cost within 10 % at dt/10)
        assert r["step_check"]["resolved"], (name, r["step_check"])
        assert r["step_check"]["relative_change"]["cost"][0] <= 0.1


@pytest.mark.slow
def test_tune_under_1500_nm_returns_laws_within_it_that_track(tmp_path):
    import json

    from jaxctrl.cli import main

    assert main(["tune", "--max-torque", "1500", "--no-progress", "--out", str(tmp_path)]) == 0
    for name, r in json.loads((tmp_path / "result.json").read_text()).items():
        assert max(r["peak_torque"]) <= 1500.0 and r["tracks"], name
        assert r["constraints"]["max_torque"]["holds"], name


@pytest.mark.slow
def test_tune_with_the_actuator_saturated_tracks_through_the_limit(tmp_path):
    """--saturate: the scenario clips the torque at the limit (jaxctrl.saturation) during the
    tuning, so the law tracks through the saturated transient and its peak is the limit."""
    import json

    from jaxctrl.cli import main

    argv = ["tune", "--controller", "smcb", "--tuner", "pso", "--budget", "60", "--population",
            "12", "--max-torque", "1000", "--saturate", "--no-progress", "--out", str(tmp_path)]
    assert main(argv) == 0
    r = json.loads((tmp_path / "result.json").read_text())["pso"]
    assert max(r["peak_torque"]) <= 1000.0 + 1e-9 and r["tracks"], r
    assert r["constraints"]["max_torque"]["holds"]
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["saturate"] is True


@pytest.mark.slow
def test_the_smcb_front_on_two_link_ch3_has_ten_points(tmp_path):
    import json

    from jaxctrl.cli import main

    argv = ["tune", "--scenario", "two_link_ch3", "--controller", "smcb", "--cost", "iste,tv",
            "--no-progress", "--out", str(tmp_path)]
    assert main(argv) == 0
    front = json.loads((tmp_path / "front.json").read_text())
    assert len(front["points"]) >= 10
    assert (tmp_path / "front.png").stat().st_size > 20_000
