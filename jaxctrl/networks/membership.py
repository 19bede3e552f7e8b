"""The eight membership functions of the thesis's training-error study (Tables 2.6.1, 3.3.1),
with MATLAB Fuzzy Logic Toolbox names, argument order and values.

    gaussmf(x, sigma, c)               exp(-(x - c)^2 / (2 sigma^2))
    gauss2mf(x, sigma1, c1, sigma2, c2) left Gaussian (sigma1, c1) for x < c1, right Gaussian
                                        (sigma2, c2) for x > c2, 1 between (their product if c1 > c2)
    gbellmf(x, a, b, c)                1 / (1 + |(x - c) / a|^(2 b))
    trimf(x, a, b, c)                  max(min((x - a)/(b - a), (c - x)/(c - b)), 0)
    trapmf(x, a, b, c, d)              max(min((x - a)/(b - a), 1, (d - x)/(d - c)), 0)
    pimf(x, a, b, c, d)                smf(x; a, b) zmf(x; c, d) (quadratic splines)
    dsigmf(x, a1, c1, a2, c2)          |sig(a1 (x - c1)) - sig(a2 (x - c2))|
    psigmf(x, a1, c1, a2, c2)          sig(a1 (x - c1)) sig(a2 (x - c2))

with sig(u) = 1 / (1 + e^-u). Degenerate edges follow MATLAB (trimf with a = b is 1 at x = b
and falls on the right only). Every function is pure `jnp`, broadcasts over its arguments and
has finite gradients with respect to x and every parameter everywhere: divisions and powers
are guarded with the double-`where` idiom, so a kink or a zero width gives a one-sided or zero
derivative, never NaN. `MEMBERSHIP_FUNCTIONS` maps the names to the functions; `N_PARAMS` to
their parameter counts.
"""

from __future__ import annotations

import jax.numpy as jnp


def _safe_div(num, den):
    """num / den, 0 where den == 0 (with a finite gradient there)."""
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0)


def _gauss(x, sigma, c):
    z = _safe_div(x - c, sigma)
    return jnp.exp(-0.5 * z * z)


def gaussmf(x, sigma, c):
    """Gaussian curve exp(-(x - c)^2 / (2 sigma^2)) (MATLAB `gaussmf(x, [sigma c])`)."""
    return _gauss(x, sigma, c)


def gauss2mf(x, sigma1, c1, sigma2, c2):
    """Two-sided Gaussian (MATLAB `gauss2mf(x, [sig1 c1 sig2 c2])`): f1 f2 with
    f1 = gaussmf(x, sigma1, c1) for x <= c1 else 1, f2 = gaussmf(x, sigma2, c2) for x >= c2 else 1."""
    left = jnp.where(x <= c1, _gauss(x, sigma1, c1), 1.0)
    right = jnp.where(x >= c2, _gauss(x, sigma2, c2), 1.0)
    return left * right


def gbellmf(x, a, b, c):
    """Generalised bell 1 / (1 + |(x - c) / a|^(2 b)) (MATLAB `gbellmf(x, [a b c])`)."""
    u = jnp.abs(_safe_div(x - c, a))
    positive = u > 0
    power = jnp.where(positive, jnp.exp(2.0 * b * jnp.log(jnp.where(positive, u, 1.0))), 0.0)
    return 1.0 / (1.0 + power)


def trimf(x, a, b, c):
    """Triangle with feet a, c and peak b (MATLAB `trimf(x, [a b c])`)."""
    rise = jnp.where(a != b, _safe_div(x - a, b - a), jnp.where(x >= b, 1.0, 0.0))
    fall = jnp.where(b != c, _safe_div(c - x, c - b), jnp.where(x <= b, 1.0, 0.0))
    return jnp.clip(jnp.minimum(rise, fall), 0.0, 1.0)


def trapmf(x, a, b, c, d):
    """Trapezoid with feet a, d and shoulders b, c (MATLAB `trapmf(x, [a b c d])`)."""
    rise = jnp.where(a != b, _safe_div(x - a, b - a), jnp.where(x >= a, 1.0, 0.0))
    fall = jnp.where(c != d, _safe_div(d - x, d - c), jnp.where(x <= d, 1.0, 0.0))
    return jnp.clip(jnp.minimum(jnp.minimum(rise, fall), 1.0), 0.0, 1.0)


def _smf(x, a, b):
    """MATLAB's S-shaped spline: 0 below a, 1 above b, two quadratics meeting at (a + b) / 2."""
    width = b - a
    low = 2.0 * _safe_div(x - a, width) ** 2
    high = 1.0 - 2.0 * _safe_div(x - b, width) ** 2
    middle = 0.5 * (a + b)
    inside = jnp.where(x <= middle, low, high)
    ramp = jnp.where(x >= b, 1.0, jnp.where(x <= a, 0.0, inside))
    return jnp.where(a > b, jnp.where(x >= middle, 1.0, 0.0), ramp)  # MATLAB's a > b: a step


def _zmf(x, a, b):
    """MATLAB's Z-shaped spline: 1 below a, 0 above b (1 - smf)."""
    return 1.0 - _smf(x, a, b)


def pimf(x, a, b, c, d):
    """Pi-shaped curve smf(x; a, b) zmf(x; c, d) (MATLAB `pimf(x, [a b c d])`)."""
    return _smf(x, a, b) * _zmf(x, c, d)


def _sig(x, a, c):
    return 1.0 / (1.0 + jnp.exp(-a * (x - c)))


def dsigmf(x, a1, c1, a2, c2):
    """|sig(a1 (x - c1)) - sig(a2 (x - c2))| (MATLAB `dsigmf(x, [a1 c1 a2 c2])`)."""
    diff = _sig(x, a1, c1) - _sig(x, a2, c2)
    # |.| with derivative 0 (not the sign's 0/0) where the two sigmoids cross
    return jnp.where(diff >= 0, diff, -diff)


def psigmf(x, a1, c1, a2, c2):
    """sig(a1 (x - c1)) sig(a2 (x - c2)) (MATLAB `psigmf(x, [a1 c1 a2 c2])`)."""
    return _sig(x, a1, c1) * _sig(x, a2, c2)


MEMBERSHIP_FUNCTIONS = {
    "gaussmf": gaussmf, "gauss2mf": gauss2mf, "pimf": pimf, "dsigmf": dsigmf,
    "psigmf": psigmf, "gbellmf": gbellmf, "trimf": trimf, "trapmf": trapmf,
}
N_PARAMS = {"gaussmf": 2, "gauss2mf": 4, "pimf": 4, "dsigmf": 4, "psigmf": 4, "gbellmf": 3,
            "trimf": 3, "trapmf": 4}


def initial_params(mf: str, lo, hi, n: int):
    """(n, N_PARAMS[mf]) parameters of n functions of type `mf` evenly covering [lo, hi].

    MATLAB `genfis1`'s grid: centres evenly spaced from lo to hi, neighbours crossing near 0.5
    (the widths scale with the spacing); sigmoidal pairs (dsigmf, psigmf) bracket each centre.
    """
    lo, hi = float(lo), float(hi)
    span = hi - lo if hi > lo else 1.0
    centres = jnp.linspace(lo, hi, n) if n > 1 else jnp.array([0.5 * (lo + hi)])
    step = span / max(n - 1, 1)
    one = jnp.ones_like(centres)
    if mf == "gaussmf":
        return jnp.stack([one * step / (2 * jnp.sqrt(2 * jnp.log(2.0))), centres], axis=1)
    if mf == "gauss2mf":
        sigma = step / (2 * jnp.sqrt(2 * jnp.log(2.0)))
        return jnp.stack([one * sigma, centres - 0.1 * step, one * sigma, centres + 0.1 * step], axis=1)
    if mf == "gbellmf":
        return jnp.stack([one * step / 2, one * 2.0, centres], axis=1)
    if mf == "trimf":
        return jnp.stack([centres - step, centres, centres + step], axis=1)
    if mf == "trapmf":
        return jnp.stack([centres - 0.75 * step, centres - 0.25 * step, centres + 0.25 * step,
                          centres + 0.75 * step], axis=1)
    if mf == "pimf":
        return jnp.stack([centres - step, centres - 0.25 * step, centres + 0.25 * step,
                          centres + step], axis=1)
    slope = 8.0 / step  # the sigmoids' transition about step/2 wide
    if mf == "dsigmf":
        return jnp.stack([one * slope, centres - step / 2, one * slope, centres + step / 2], axis=1)
    if mf == "psigmf":
        return jnp.stack([one * slope, centres - step / 2, -one * slope, centres + step / 2], axis=1)
    raise ValueError(f"unknown membership function {mf!r}; valid ones are {list(MEMBERSHIP_FUNCTIONS)}")
