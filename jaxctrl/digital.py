"""A digital controller on the continuous plant: sampling with zero-order hold, encoder
quantisation, measurement noise and torque saturation (§4.8.2's laboratory arm, before one is built).

`scenarios.Sampling` is the scenario's description (`scenarios.make(..., sample_rate=, quantisation=,
torque_limit=, noise=)`); `simulate` wraps the controller in `Digital`, which at every sample
t_k = k T (T = 1 / sample_rate, a whole number of the scenario's steps):

    q_m     = Q(q(t_k) + n_k),  Q(x) = quantisation * round(x / quantisation),  n_k ~ N(0, noise^2)
    qd_m    = (q_m - q_m,prev) / T          (the encoder's backward difference; qd(0) at t = 0)
    tau_k   = clip(controller(t_k, (q_m, qd_m), r(t_k), c_k), -torque_limit, torque_limit)
    c_{k+1} = c_k + T * controller.state_derivative(t_k, (q_m, qd_m), r(t_k), c_k)

and holds tau_k until t_{k+1}; the controller's own states (integrals, NN weights, observer)
are integrated by forward Euler at the sample rate, as on a microcontroller. The noise is drawn
from `key` folded with k, so a rollout is reproducible and a batch of keys vmaps. Rounding has a
zero derivative almost everywhere: gradients through a quantised loop see only the unquantised
paths (use `quantisation=None` for gradient tuning).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .controllers import AbstractController, Measurement
from .scenarios import Sampling

RMCS_220X_RESOLUTION = 0.2 * jnp.pi / 180.0  # rad: the lab arm's encoder (0.2 deg, §4.8.2)


class Digital(AbstractController):
    """`controller` run at the sampling of `sampling` (see module doc); state
    (controller state, held torque, previous measured position, sample index)."""

    controller: AbstractController
    sampling: Sampling
    period: float = eqx.field(static=True)
    period_steps: int = eqx.field(static=True)

    def __init__(self, controller: AbstractController, sampling: Sampling, dt: float):
        self.controller = controller
        self.sampling = sampling
        self.period_steps = sampling.period_steps(dt)
        self.period = self.period_steps * dt

    @property
    def model(self):
        return self.controller.model

    def _measure(self, q, k):
        s = self.sampling
        if s.noise is not None:
            key = jax.random.fold_in(s.key, k.astype(jnp.int32))
            q = q + s.noise * jax.random.normal(key, q.shape, q.dtype)
        if s.quantisation is not None:
            q = s.quantisation * jnp.round(q / s.quantisation)
        return q

    def _limit(self, tau):
        lim = self.sampling.torque_limit
        return tau if lim is None else jnp.clip(tau, -lim, lim)

    def _tick(self, t, measurement, reference, ctrl_state):
        tau, d = self.controller.torque_and_derivative(t, measurement, reference, ctrl_state)
        tau = self._limit(tau)
        ctrl_state = jax.tree_util.tree_map(lambda c, dc: c + self.period * dc, ctrl_state, d)
        return tau, ctrl_state

    def init(self, scenario):
        ctrl_state = self.controller.init(scenario)
        # the sample counter is a float state entry: the solver adds dt * 0 to it
        k = jnp.zeros((), jnp.result_type(scenario.q0))
        q_m = self._measure(jnp.asarray(scenario.q0), k)
        # the first sample: the initial velocity is taken as known (no previous count yet)
        tau, ctrl_state = self._tick(scenario.t0, Measurement(q_m, jnp.asarray(scenario.qd0)),
                                     scenario.reference(scenario.t0), ctrl_state)
        return (ctrl_state, tau, q_m, k + 1)

    def sample(self, t, measurement, reference, state):
        """The state after the sample at t (called by `simulate` every `period_steps` steps)."""
        ctrl_state, _, q_prev, k = state
        q_m = self._measure(measurement.q, k)
        qd_m = (q_m - q_prev) / self.period
        tau, ctrl_state = self._tick(t, Measurement(q_m, qd_m), reference, ctrl_state)
        return (ctrl_state, tau, q_m, k + 1)

    def __call__(self, t, measurement, reference, state):
        return state[1]  # zero-order hold

    def state_derivative(self, t, measurement, reference, state):
        return jax.tree_util.tree_map(jnp.zeros_like, state)

    def outputs(self, t, measurement, reference, state):
        ctrl_state, _, q_m, _ = state
        out = dict(self.controller.outputs(t, measurement, reference, ctrl_state))
        out["q_measured"] = q_m
        return out
