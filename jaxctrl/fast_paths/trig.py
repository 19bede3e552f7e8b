"""sin and cos in plain arithmetic, which XLA's CPU backend vectorises (fast path "trig").

XLA on CPU evaluates float64 `sin`/`cos` one element at a time, while multiply-adds, `tanh`
and `exp` run several lanes at once; a manipulator's vector field is dominated by them. These
versions are plain arithmetic, so XLA fuses and vectorises them with the rest of the step:

    k = round(x 2/pi),  r = x - k pi/2   (Cody-Waite: pi/2 split in three parts whose products
                                          with k are exact, so r is accurate for |x| < ~1e6)
    sin r, cos r on |r| <= pi/4 by the minimax polynomials of fdlibm's kernels (degree 13/14),
    then the quadrant k mod 4 picks +-sin r or +-cos r.

Accuracy (tested against NumPy): within 2 ulp for |x| < 1e5 in float64; float32 inputs use a
float32 split of pi/2 and stay within a few ulp. Beyond ~1e6 rad the reduction loses digits
(the values stay in [-1, 1]); such angles only occur in rollouts that diverged anyway.
Derivatives are exact (custom JVP: sin' = cos, cos' = -sin), to any order.

Plants call it through `jaxctrl.fast_paths.kernels` (`kernels.sincos`), which selects it for
batched rollouts with the "trig" fast path and falls back to `jnp.sin` / `jnp.cos` otherwise.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

_TWO_OVER_PI = 0.63661977236758134308
# pi/2 = P1 + P2 + P3 (+ ...): float64 parts with 33 significant bits each (fdlibm's pio2_1..3)
_PIO2_F64 = (1.57079632673412561417e00, 6.07710050630396597660e-11, 2.02226624871116645580e-21)
# float32 parts (Cephes' sinf split, doubled)
_PIO2_F32 = (1.5703125, 4.837512969970703125e-4, 7.54978995489188216e-8)
# sin r = r + r^3 (S1 + z S2 + ... + z^5 S6), z = r^2, |r| <= pi/4
_SIN = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
        2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
# cos r = 1 - z/2 + z^2 (C1 + z C2 + ... + z^5 C6)
_COS = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
        -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def _horner(z, coefficients):
    acc = jnp.full_like(z, coefficients[-1])
    for c in coefficients[-2::-1]:
        acc = acc * z + c
    return acc


def _sincos(x):
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(jnp.result_type(float))
    parts = _PIO2_F32 if x.dtype == np.float32 else _PIO2_F64
    if x.dtype not in (np.float32, np.float64):  # bfloat16, float16: no speed to win
        return jnp.sin(x), jnp.cos(x)
    k = jnp.round(x * _TWO_OVER_PI)
    r = ((x - k * parts[0]) - k * parts[1]) - k * parts[2]
    z = r * r
    sin_r = r + r * z * _horner(z, _SIN)
    half_z = 0.5 * z
    w = 1.0 - half_z
    # fdlibm's compensated 1 - z/2: keeps cos r within an ulp near r = pi/4
    cos_r = w + (((1.0 - w) - half_z) + z * z * _horner(z, _COS))
    quadrant = k.astype(jnp.int32) & 3
    odd = (quadrant & 1) == 1
    sin_x = jnp.where(odd, cos_r, sin_r)
    cos_x = jnp.where(odd, sin_r, cos_r)
    sin_x = jnp.where(quadrant >= 2, -sin_x, sin_x)
    cos_x = jnp.where((quadrant == 1) | (quadrant == 2), -cos_x, cos_x)
    return sin_x, cos_x


# jitted so that its trace is made once per shape and reused at every call; XLA inlines it
_sincos_traced_once = jax.jit(_sincos)


@jax.custom_jvp
def sincos(x):
    """(sin x, cos x) with one shared argument reduction."""
    return _sincos_traced_once(x)


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos(x)
    return (s, c), (c * dx, -s * dx)


def sin(x):
    """sin x, vectorisable (see the module docstring); derivatives through `sincos`'s JVP."""
    return sincos(x)[0]


def cos(x):
    """cos x, vectorisable (see the module docstring); derivatives through `sincos`'s JVP."""
    return sincos(x)[1]
