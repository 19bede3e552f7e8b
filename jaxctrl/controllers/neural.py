"""RBF neural-network adaptive sliding-mode control: NNSMC, NNBSMC, NNIBSMC, NNTSMC, NNBTSMC,
NNIBTSMC (Theorems 4.3.1, 4.6.1, 4.10.1, 5.3.1, 5.7.1, 5.11.1).

With s = qd_r - qd from the family's surface and X = [qdd_d, qd_d, q_d, qd, q] (4.7),

    tau     = tau_c + tau_NN                    (reading 14, docs/thesis-readings.md; `include_tau0=True` adds tau_0)
    tau_c   = k1 s + K f(s / phi),  K = K_w D(q)
    tau_NN  = W_hat^T sigma(X)                  (4.8)
    W_hat_dot = B sigma(X) s^T                  (4.10), (4.67), (4.135), (5.26), ...

tau_NN learns f(X) = D qdd_r + C qd_r + F + G (4.7), the model-based part itself, so adding
tau_0 as well compensates twice (reading 14): the default leaves it out. `adapt=False`
freezes the weights (the comparison the tests make). The theorems need k1 > 2.
`reaching_sign = -1` flips tau_c (the tests' broken law).

`phi_twice=True` divides the surface by phi before it enters the law, s_hat = s / phi, and
then uses f(s_hat / phi): the printed observer-based laws (4.40), (4.43) (reading 4).
`network_velocity="p_hat"` builds X_hat from the observer's p_hat (4.41) where the measurement
is an observer `Estimate` (the default uses the velocity the surface uses, q_hat_dot (4.23)).
The printed observer-based laws (4.43), (4.80), (4.149), (5.38), (5.97), (5.154),
tau = Lambda3 s_hat + K tanh(s_hat / phi) + W^T sigma(X_hat), are this law with k1 = Lambda3,
`phi_twice=True` and `network_velocity="p_hat"` (the catalogue's `law_form="printed"`).

Choices the thesis leaves open (fields, defaults in the catalogue): k1 = 10, B = 50,
the RBF basis (7 neurons on the diagonal of [-1.5, 1.5]^(5n), width sqrt(5n)), initial W = 0.
`initial_weights` (an (n_neurons, n) array) starts W elsewhere: the abstract's weights
"adjusted off-line using PSO" are this field tuned by a selector (`thesis.offline_weights`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Array
from ..fast_paths import kernels
from ..networks import RBFLayer, check_initial_weights, initial_weights
from ..plants import AbstractManipulator
from ._base import AbstractController
from .smc import model_terms
from .surfaces import AbstractSurface
from .switching import check_switching, switch


def network_input(reference, q, qd):
    """X = [qdd_d, qd_d, q_d, qd, q] (4.7)."""
    return jnp.concatenate([reference.qdd, reference.qd, reference.q, qd, q])


class NeuralSlidingModeController(AbstractController):
    """tau = [tau_0] + k1 s + K_w D(q) f(s / phi) + W^T sigma(X); state (int e, W)."""

    model: AbstractManipulator
    surface: AbstractSurface
    network: RBFLayer
    K_w: Array
    phi: Array
    k1: Array
    B: Array
    switching: str = eqx.field(static=True, default="tanh")
    include_tau0: bool = eqx.field(static=True, default=False)
    adapt: bool = eqx.field(static=True, default=True)
    phi_twice: bool = eqx.field(static=True, default=False)
    network_velocity: str = eqx.field(static=True, default="qd")
    reaching_sign: float = eqx.field(static=True, default=1.0)
    initial_weights: Array | None = None  # W(0); None: zeros

    def __check_init__(self):
        check_switching(self.switching)
        check_initial_weights("NeuralSlidingModeController", self.initial_weights, self.network)
        if self.network_velocity not in ("qd", "p_hat"):
            raise ValueError("NeuralSlidingModeController: parameter 'network_velocity' must be "
                             f"'qd' or 'p_hat', got {self.network_velocity!r}")

    def init(self, scenario):
        dtype = jnp.result_type(scenario.q0)
        n = scenario.n_dof
        weights = initial_weights("NeuralSlidingModeController", self.initial_weights,
                                  self.network, n, dtype)
        return (jnp.zeros(n, dtype=dtype), weights)

    def _signals(self, measurement, reference, state):
        z, weights = state
        e = reference.q - measurement.q
        ed = reference.qd - measurement.qd
        terms = self.surface(e, ed, z)
        s = terms.s / self.phi if self.phi_twice else terms.s
        velocity = measurement.qd
        if self.network_velocity == "p_hat" and hasattr(measurement, "p_hat"):
            velocity = measurement.p_hat
        sigma = self.network(network_input(reference, measurement.q, velocity))
        return e, terms, s, sigma, weights

    def _torques(self, measurement, reference, state, signals=None):
        e, terms, s, sigma, weights = signals or self._signals(measurement, reference, state)
        D, h = model_terms(self.model, measurement.q, measurement.qd)
        tau_c = self.reaching_sign * (self.k1 * s + kernels.matvec(D, self.K_w * switch(self.switching, s / self.phi)))
        tau_nn = kernels.rmatvec(weights, sigma)
        tau = tau_c + tau_nn
        if self.include_tau0:
            tau = tau + kernels.matvec(D, reference.qdd + terms.v_eq) + h
        return tau, tau_c, tau_nn, s

    def __call__(self, t, measurement, reference, state):
        return self._torques(measurement, reference, state)[0]

    def state_derivative(self, t, measurement, reference, state, signals=None):
        e, terms, s, sigma, weights = signals or self._signals(measurement, reference, state)
        z_dot = e if self.surface.uses_integral else jnp.zeros_like(e)
        w_dot = sigma[:, None] * (self.B * s)[None, :] if self.adapt else jnp.zeros_like(weights)
        return (z_dot, w_dot)

    def torque_and_derivative(self, t, measurement, reference, state):
        signals = self._signals(measurement, reference, state)  # surface and sigma(X) once
        return (self._torques(measurement, reference, state, signals)[0],
                self.state_derivative(t, measurement, reference, state, signals))

    def outputs(self, t, measurement, reference, state):
        tau, tau_c, tau_nn, s = self._torques(measurement, reference, state)
        return {"s": s, "tau_c": tau_c, "tau_nn": tau_nn,
                "weight_norm": jnp.sqrt(jnp.sum(state[1] ** 2))}
