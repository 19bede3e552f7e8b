"""Step-response characteristics with python-control's keys (MATLAB's `stepinfo`), pure JAX.

For a response y(t) to a step towards Y (`y_final`, default the last sample), starting from 0:

    RiseTime      t(first y >= hi Y) - t(first y >= lo Y)    (lo, hi = rise_time_limits)
    SettlingTime  first time after which |y / Y - 1| < settling_threshold
    SettlingMin   min(min y after the rise, Y);  SettlingMax  max(max y after the rise, Y)
    Overshoot     100 (max y - |Y|) / |Y| when positive, else 0            [%]
    Undershoot    -100 min y / Y when y goes below 0 (against Y), else 0     [%]
    Peak          max |y|;  PeakTime its time;  SteadyStateValue  Y

("y >= a" reads "sign(Y) (y - a) >= 0" for a negative step.) A level never reached gives NaN, as
does a non-finite Y (then Peak and PeakTime are inf, as in python-control). The conventions
follow python-control's `step_info`, so the numbers agree with it (tested); a step that starts
from y0 != 0 is measured on y - y0 with Y - y0.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


KEYS = ("RiseTime", "SettlingTime", "SettlingMin", "SettlingMax", "Overshoot", "Undershoot",
        "Peak", "PeakTime", "SteadyStateValue")


def _one_channel(ts, y, y_final, threshold, lo, hi):
    n = ts.shape[0]
    index = jnp.arange(n)
    nan = jnp.array(jnp.nan, y.dtype)
    finite = jnp.isfinite(y_final)
    sign = jnp.sign(y_final)

    def first_reaching(fraction):
        reached = sign * (y - fraction * y_final) >= 0
        i = jnp.argmax(reached)  # the first True (0 when none: masked below)
        return i, jnp.any(reached)

    i_lo, ok_lo = first_reaching(lo)
    i_hi, ok_hi = first_reaching(hi)
    rise = jnp.where(ok_lo & ok_hi, ts[i_hi] - ts[i_lo], nan)

    outside = jnp.abs(y / y_final - 1) >= threshold
    settled = jnp.max(jnp.where(outside, index + 1, 0))  # one past the last sample outside
    settling = jnp.where(settled < n, ts[jnp.minimum(settled, n - 1)], nan)

    after_rise = index >= i_hi
    s_min = jnp.minimum(jnp.min(jnp.where(after_rise, y, jnp.inf)), y_final)
    s_max = jnp.maximum(jnp.max(jnp.where(after_rise, y, -jnp.inf)), y_final)
    s_min, s_max = jnp.where(ok_hi, s_min, nan), jnp.where(ok_hi, s_max, nan)

    excess = jnp.abs(jnp.max(sign * y)) - jnp.abs(y_final)
    overshoot = jnp.where(excess > 0, jnp.abs(100 * excess / y_final), 0.0)
    y_under = y[jnp.argmin(sign * y)]
    undershoot = jnp.where(sign * y_under < 0, -100 * y_under / y_final, 0.0)

    i_peak = jnp.argmax(jnp.abs(y))
    inf = jnp.array(jnp.inf, y.dtype)
    values = (rise, settling, s_min, s_max, overshoot, undershoot, jnp.abs(y[i_peak]), ts[i_peak], y_final)
    values = [jnp.where(finite, v, nan) for v in values[:6]] + [
        jnp.where(finite, values[6], inf), jnp.where(finite, values[7], inf), y_final]
    return dict(zip(KEYS, values))


def step_info(ts, y, y_final=None, settling_threshold=0.02, rise_time_limits=(0.1, 0.9)) -> dict:
    """python-control's step-response characteristics of `y` sampled at `ts`, per joint.

    ts: (T,) increasing times; y: (T,) or (T, n) (a column per joint); y_final: the value the
    step goes to (scalar or (n,); default y[-1]). Returns {key: scalar or (n,) array} with the
    keys of `KEYS`; works under `jit` and `vmap` (the thresholds are Python numbers).
    """
    ts, y = jnp.asarray(ts), jnp.asarray(y)
    lo, hi = (float(v) for v in rise_time_limits)
    if not 0 <= lo < hi <= 1:
        raise ValueError(f"metrics.step_info: parameter 'rise_time_limits' must be (lo, hi) with "
                         f"0 <= lo < hi <= 1, got {rise_time_limits!r}")
    threshold = float(settling_threshold)
    if not 0 < threshold < 1:
        raise ValueError("metrics.step_info: parameter 'settling_threshold' must be in (0, 1), "
                         f"got {settling_threshold!r}")
    if ts.ndim != 1 or y.ndim not in (1, 2) or y.shape[0] != ts.shape[0] or ts.shape[0] < 2:
        raise ValueError("metrics.step_info: parameters 'ts' (T,) and 'y' (T,) or (T, n) must share "
                         f"T >= 2 samples, got {ts.shape} and {y.shape}")
    from ._validation import check_time_grid

    ts = check_time_grid("metrics.step_info", ts)
    dtype = jnp.result_type(y.dtype, ts.dtype, jnp.float32)
    ts, y = ts.astype(dtype), y.astype(dtype)
    final = y[-1] if y_final is None else jnp.broadcast_to(jnp.asarray(y_final, dtype), y.shape[1:])
    if y.ndim == 1:
        info = _one_channel(ts, y, final, threshold, lo, hi)
    else:
        per_joint = jax.vmap(_one_channel, in_axes=(None, 1, 0, None, None, None))
        info = per_joint(ts, y, final, threshold, lo, hi)
    return {k: info[k] for k in KEYS}  # python-control's order (pytrees sort dict keys)
