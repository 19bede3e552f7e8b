"""The closed loop's vector field and its sampled signals, one evaluation at a time.

    d/dt (x, c) = ( f_plant(t, x, tau + tau_d(t)),  g_controller(t, y(x), r(t), c) )
    tau = controller(t, y(x), r(t), c),   y(x) = (q, qd) measured,  r(t) = (q_d, qd_d, qdd_d)

A manipulator's model terms are evaluated once per evaluation (`AbstractManipulator.at_state`)
and handed to the controller wherever its nominal model is the plant (`plants.model_terms`);
with the "entry_arithmetic" fast path the torque reaches qdd joint by joint
(`kernels.entry_wise`); a scenario's `speed_limit` governs qdd (`jaxctrl.speed_limit`).
`jaxctrl.simulate` integrates `vector_field` and records `sample`.
"""

from __future__ import annotations

import contextlib

import jax.numpy as jnp

from . import fast_paths as _fast_paths
from .controllers import Measurement
from .plants import AbstractManipulator
from .plants._base import AtState, evaluated
from .speed_limit import governed_acceleration


def evaluated_plant(scenario, measurement):
    """The plant with its model terms evaluated once at the measured state (a manipulator's
    `at_state`), or the plant itself."""
    plant = scenario.plant
    if not isinstance(plant, AbstractManipulator):
        return plant
    return plant.at_state(measurement.q, measurement.qd)


def controller_context(plant):
    """The context the controller runs in: the plant's evaluated terms given to every model
    of the controller that is the plant (`plants.model_terms`)."""
    return evaluated(plant) if isinstance(plant, AtState) else contextlib.nullcontext()


def vector_field(t, y, args):
    """d/dt (plant state, controller state) at time t; args = (scenario, controller)."""
    scenario, controller = args
    plant_state, ctrl_state = y
    m = Measurement(*scenario.plant.measure(plant_state))
    plant = evaluated_plant(scenario, m)
    ref = scenario.reference(t)
    limit = scenario.speed_limit
    with controller_context(plant):
        # a speed-limited joint's acceleration is governed as a vector (speed_limit.py)
        entries = None if limit is not None else torque_entries(plant, controller, t, m, ref,
                                                                ctrl_state)
        if entries is not None:
            # joint by joint from the controller's torque to qdd (`kernels.entry_wise`)
            tau, d_ctrl = entries
            tau, tau_d = law_and_disturbance(scenario, t, tau)
            qdd = plant.forward_dynamics_entries([tau[i] + tau_d[i] for i in range(len(tau))])
            _, qd = plant_state  # a rigid arm's state, as in `AbstractManipulator.dynamics`
            return (qd, qdd), d_ctrl
        tau, d_ctrl = controller.torque_and_derivative(t, m, ref, ctrl_state)
    tau, tau_d = law_and_disturbance(scenario, t, tau)
    d_plant = plant.dynamics(t, plant_state, tau + tau_d)
    if limit is not None:  # a rigid arm (scenarios.make checks): d_plant = (qd, qdd)
        qd, qdd = d_plant
        d_plant = (qd, governed_acceleration(plant.mass_matrix(m.q), m.qd, qdd, limit))
    return d_plant, d_ctrl


def law_and_disturbance(scenario, t, tau):
    """(the law's torque, tau_d) at t from the controller's torque ((n,) or n entries): with
    `scenario.disturbance_feedforward`, the law is (2.1)'s computed torque with tau_d fed
    forward, tau - tau_d, which cancels a known torque-independent disturbance."""
    tau_d = scenario.disturbance.on_torque(t, tau)
    if not scenario.disturbance_feedforward:
        return tau, tau_d
    if isinstance(tau, (list, tuple)):
        return [tau[i] - tau_d[i] for i in range(len(tau))], tau_d
    return tau - tau_d, tau_d


def torque_entries(plant, controller, t, m, ref, ctrl_state):
    """The controller's torque as per-joint values where the loop can go entry-wise: a rigid
    arm evaluated with D as entries, the "entry_arithmetic" path on, and a law that has the
    form (`torque_entries_and_derivative`); else None."""
    if not (isinstance(plant, AtState) and isinstance(plant.D, _fast_paths.kernels.Small)
            and _fast_paths.kernels.entry_wise(plant.n_dof)):
        return None
    return controller.torque_entries_and_derivative(t, m, ref, ctrl_state)


def sample(t, y, args):
    """Signals recorded at one saved time."""
    scenario, controller = args
    plant_state, ctrl_state = y
    m = Measurement(*scenario.plant.measure(plant_state))
    ref = scenario.reference(t)
    with controller_context(evaluated_plant(scenario, m)):
        tau = controller(t, m, ref, ctrl_state)
        outputs = controller.outputs(t, m, ref, ctrl_state)
    tau, tau_d = law_and_disturbance(scenario, t, tau)
    return dict(q=m.q, qd=m.qd, q_ref=ref.q, qd_ref=ref.qd, tau=tau, tau_d=tau_d,
                outputs=outputs)
