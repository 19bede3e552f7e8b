"""The signed power sig(x)^a = sign(x) |x|^a of the terminal surfaces (reading 2, docs/thesis-readings.md).

The thesis writes e^(Omega1/Omega2) on signed errors; read as the real odd root
sig(e)^a. Its derivative a |x|^(a-1) is finite at x = 0 for a >= 1 but its second derivative is
not (and for a < 1, as in (5.3)'s e^(2/3), the first derivative is infinite at 0). `sig_power`
has a custom JVP whose derivative uses max(|x|, eps)^(a-1), eps = 1e-12 by default, so values,
first and second derivatives are finite everywhere; away from |x| < eps it is exact.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

DEFAULT_EPS = 1e-12


def abs_power_safe(x, a, eps=DEFAULT_EPS):
    """max(|x|, eps)^a: |x|^a with the base kept away from zero (finite for any real a)."""
    return jnp.maximum(jnp.abs(x), eps) ** a


@jax.custom_jvp
def sig_power(x, a):
    """sign(x) |x|^a, with derivative a max(|x|, eps)^(a-1) (finite at x = 0)."""
    return jnp.sign(x) * jnp.abs(x) ** a


@sig_power.defjvp
def _sig_power_jvp(primals, tangents):
    x, a = primals
    tx, ta = tangents
    y = sig_power(x, a)
    dy_dx = a * abs_power_safe(x, a - 1.0)
    # d/da sign(x)|x|^a = y log|x|; zero at x = 0 where y = 0
    dy_da = y * jnp.log(jnp.maximum(jnp.abs(x), DEFAULT_EPS))
    return y, dy_dx * tx + dy_da * ta
