"""`metrics.step_info` against python-control's `step_info` (an independent implementation)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctrl import metrics

control = pytest.importorskip("control")

T = np.linspace(0.0, 12.0, 2401)
SYSTEMS = {
    "underdamped": ([4.0], [1.0, 1.2, 4.0]),
    "first order": ([2.0], [1.0, 2.0]),
    "non-minimum phase": ([-1.0, 1.0], [1.0, 2.0, 1.0]),  # undershoot
    "negative step": ([-3.0], [1.0, 2.0, 3.0]),
}


def _response(num, den):
    return control.step_response(control.tf(num, den), T)[1]


@pytest.mark.parametrize("name", list(SYSTEMS))
@pytest.mark.parametrize("options", [{}, dict(settling_threshold=0.05, rise_time_limits=(0.05, 0.95))])
def test_step_info_agrees_with_python_control(name, options):
    y = _response(*SYSTEMS[name])
    expected = control.step_info(y, T, SettlingTimeThreshold=options.get("settling_threshold", 0.02),
                                 RiseTimeLimits=options.get("rise_time_limits", (0.1, 0.9)))
    got = metrics.step_info(T, y, **options)
    assert set(got) == set(expected)
    for key, value in expected.items():
        np.testing.assert_allclose(float(got[key]), value, rtol=1e-12, err_msg=key)


def test_step_info_per_joint_with_a_given_final_value_under_jit_and_vmap():
    y = np.column_stack([_response(*SYSTEMS["underdamped"]), _response(*SYSTEMS["negative step"])])
    finals = np.array([1.0, -1.0])
    got = jax.jit(metrics.step_info)(T, y, finals)
    for j in range(2):
        expected = control.step_info(y[:, j], T, yfinal=finals[j])
        for key, value in expected.items():
            np.testing.assert_allclose(float(got[key][j]), value, rtol=1e-12, err_msg=key)
    # a batch of responses (e.g. a swarm's rollouts) in one call
    batch = jax.vmap(lambda yy: metrics.step_info(T, yy))(jnp.stack([y, 2 * y]))
    np.testing.assert_allclose(batch["Overshoot"][0], batch["Overshoot"][1], rtol=1e-12)
    np.testing.assert_allclose(batch["Peak"][1], 2 * batch["Peak"][0], rtol=1e-12)


def test_unreached_levels_are_nan_and_bad_input_is_refused():
    ramp = np.linspace(0.0, 0.5, T.size)  # never reaches 90 % of 1
    info = metrics.step_info(T, ramp, y_final=1.0)
    assert np.isnan(info["RiseTime"]) and np.isnan(info["SettlingTime"])
    assert float(info["Peak"]) == 0.5
    with pytest.raises(ValueError, match="rise_time_limits"):
        metrics.step_info(T, ramp, rise_time_limits=(0.9, 0.1))
    with pytest.raises(ValueError, match="strictly increasing"):
        metrics.step_info(T[::-1], ramp)
    with pytest.raises(ValueError, match="strictly increasing"):
        metrics.iste(np.array([0.0, 1.0, 1.0]), np.ones(3))


def test_a_traced_non_increasing_grid_is_an_error_inside_jit():
    f = jax.jit(lambda ts: metrics.iste(ts, jnp.ones(3)))
    assert float(f(jnp.array([0.0, 1.0, 2.0]))) == pytest.approx(2.0)
    with pytest.raises(Exception, match="strictly increasing"):
        jax.block_until_ready(f(jnp.array([0.0, 2.0, 1.0])))
