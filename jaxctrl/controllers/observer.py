"""The RBFNN adaptive observer NNAO, Eqs. (4.19)-(4.30), and its composition with any controller.

Positions q are measured, velocities p = qd estimated (reading 6, docs/thesis-readings.md):

    q_hat_dot = p_hat + Lambda1 q_tilde                                            (4.23)
    p_hat_dot = W_o^T sigma_o(q_hat, p_hat) + D^-1(q) tau + Lambda2 q_tilde
                + Lambda3 q_tilde_dot                                              (4.24)
    W_o_dot   = B_o sigma_o(q_hat, p_hat) p_tilde^T                                (4.30)

with q_tilde = q - q_hat, p_tilde = p - p_hat and Lambda2 = Lambda1 Lambda3 (after 4.29).
W_o^T sigma_o approximates H(q, p) = -D^-1 (C p + G + F) (4.21). W_o(0) = 0 unless
`initial_weights` gives it (the abstract's off-line PSO of the weights, `thesis.offline_weights`).

As printed the correction needs q_tilde_dot = p_tilde - Lambda1 q_tilde, and (4.30) needs p_tilde:
the velocity being estimated (reading 13). `form`:
- "realisable" (default): q_tilde_dot is a first-order filtered derivative of the measured
  q_tilde, omega_f (q_tilde - r) with r_dot = omega_f (q_tilde - r), and p_tilde is estimated
  as that plus Lambda1 q_tilde; only positions are used.
- "printed": the thesis's form with the true velocity (for comparison with the thesis).

`Observed(controller, observer)` feeds any controller the estimates (q_hat, q_hat_dot) in place
of the measurement; its state is (observer state, controller state).
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Array
from ..fast_paths import kernels
from ..networks import RBFLayer, check_initial_weights, initial_weights
from ..plants import AbstractManipulator
from ..plants._base import model_terms
from ._base import AbstractController, Measurement


class Estimate(NamedTuple):
    """What an observed controller sees: q_hat, q_hat_dot = p_hat + Lambda1 q_tilde (4.23) as
    the measurement (q, qd), and the velocity estimate p_hat itself ((4.41) builds X_hat from it)."""

    q: Array
    qd: Array
    p_hat: Array


class NNAO(eqx.Module):
    """The NN adaptive observer; state (q_hat, p_hat, W_o, r)."""

    model: AbstractManipulator
    network: RBFLayer
    Lambda1: Array
    Lambda3: Array
    B_o: Array
    omega_f: Array
    form: str = eqx.field(static=True, default="realisable")
    adapt: bool = eqx.field(static=True, default=True)
    initial_weights: Array | None = None  # W_o(0); None: zeros

    def __check_init__(self):
        check_initial_weights("NNAO", self.initial_weights, self.network)
        if self.form not in ("realisable", "printed"):
            raise ValueError(f"NNAO: parameter 'form' must be 'realisable' or 'printed', got {self.form!r}")

    @property
    def Lambda2(self):
        return self.Lambda1 * self.Lambda3

    def init(self, scenario):
        dtype = jnp.result_type(scenario.q0)
        n = scenario.n_dof
        weights = initial_weights("NNAO", self.initial_weights, self.network, n, dtype)
        # starts at the measured position, at rest, with the filter settled on q_tilde = 0
        return (scenario.q0, jnp.zeros(n, dtype=dtype), weights, jnp.zeros(n, dtype=dtype))

    def estimate(self, q, state) -> Estimate:
        """(q_hat, q_hat_dot, p_hat) with q_hat_dot = p_hat + Lambda1 q_tilde (4.23)."""
        q_hat, p_hat, _, _ = state
        return Estimate(q_hat, p_hat + self.Lambda1 * (q - q_hat), p_hat)

    def _velocity_error_terms(self, measurement: Measurement, state):
        """(q_tilde_dot, p_tilde) as the chosen form computes them."""
        q_hat, p_hat, _, r = state
        q_tilde = measurement.q - q_hat
        if self.form == "printed":
            p_tilde = measurement.qd - p_hat
            return p_tilde - self.Lambda1 * q_tilde, p_tilde
        q_tilde_dot = self.omega_f * (q_tilde - r)
        return q_tilde_dot, q_tilde_dot + self.Lambda1 * q_tilde

    def derivative(self, measurement: Measurement, tau, state):
        q_hat, p_hat, weights, r = state
        q_tilde = measurement.q - q_hat
        q_tilde_dot, p_tilde = self._velocity_error_terms(measurement, state)
        sigma = self.network(jnp.concatenate([q_hat, p_hat]))
        D = model_terms(self.model, measurement.q, measurement.qd).D
        q_hat_dot = p_hat + self.Lambda1 * q_tilde
        p_hat_dot = (kernels.rmatvec(weights, sigma) + kernels.solve(D, tau) + self.Lambda2 * q_tilde
                     + self.Lambda3 * q_tilde_dot)
        w_dot = sigma[:, None] * (self.B_o * p_tilde)[None, :] if self.adapt else jnp.zeros_like(weights)
        r_dot = self.omega_f * (q_tilde - r) if self.form == "realisable" else jnp.zeros_like(r)
        return (q_hat_dot, p_hat_dot, w_dot, r_dot)


class Observed(AbstractController):
    """Any controller driven by the NNAO's estimates instead of the measured (q, qd).

    Build with `Observed.compose(controller, observer)`; `model` is the controller's.
    """

    model: AbstractManipulator
    controller: AbstractController
    observer: NNAO

    @classmethod
    def compose(cls, controller: AbstractController, observer: NNAO) -> "Observed":
        return cls(model=controller.model, controller=controller, observer=observer)

    def init(self, scenario):
        return (self.observer.init(scenario), self.controller.init(scenario))

    def __call__(self, t, measurement, reference, state):
        obs_state, ctrl_state = state
        estimate = self.observer.estimate(measurement.q, obs_state)
        return self.controller(t, estimate, reference, ctrl_state)

    def state_derivative(self, t, measurement, reference, state):
        return self.torque_and_derivative(t, measurement, reference, state)[1]

    def torque_and_derivative(self, t, measurement, reference, state):
        """The estimate once, the law's torque and state derivative at it in one evaluation,
        the observer driven by that torque."""
        obs_state, ctrl_state = state
        estimate = self.observer.estimate(measurement.q, obs_state)
        tau, d_ctrl = self.controller.torque_and_derivative(t, estimate, reference, ctrl_state)
        return tau, (self.observer.derivative(measurement, tau, obs_state), d_ctrl)

    def outputs(self, t, measurement, reference, state):
        obs_state, ctrl_state = state
        estimate = self.observer.estimate(measurement.q, obs_state)
        out = dict(self.controller.outputs(t, estimate, reference, ctrl_state))
        q_hat, p_hat, w_o, _ = obs_state
        out.update(q_hat=q_hat, p_hat=p_hat, q_tilde=measurement.q - q_hat,
                   p_tilde=measurement.qd - p_hat,
                   observer_weight_norm=jnp.sqrt(jnp.sum(w_o**2)))
        return out
