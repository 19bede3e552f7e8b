"""The lower bounds on Ch 4-5's printed MSE, TV and 2-norm (jaxctrl.thesis.printed_bounds)."""

import jax
import numpy as np
import pytest

from jaxctrl import controllers, scenarios, simulate
from jaxctrl.thesis import printed_bounds
from jaxctrl.thesis.tables import tables


@pytest.fixture(scope="module")
def judged():
    result = printed_bounds.bounds()
    return result, printed_bounds.judge(result, tables())


@pytest.mark.parametrize("plant", ["otdirm", "otdirm_published"])
def test_the_torque_along_the_reference_is_the_inverse_dynamics(plant):
    scn = scenarios.make("otdirm_ch4", plant=plant, t1=2.0)
    ts, tau, gravity, tau_d = printed_bounds.along_reference(scn)
    q, qd, qdd = jax.vmap(scn.reference)(ts[::97])
    # the plant's forward dynamics under tau* reproduce the reference's acceleration
    back = jax.vmap(scn.plant.forward_dynamics)(q, qd, tau[::97])
    np.testing.assert_allclose(np.asarray(back), np.asarray(qdd), atol=1e-9)
    np.testing.assert_allclose(gravity[::97], np.asarray(jax.vmap(scn.plant.gravity)(q)), atol=1e-12)
    # the stated disturbance [5, .5, .5] sin 5t
    np.testing.assert_allclose(tau_d[:, 0], 5.0 * np.sin(5.0 * ts), atol=1e-12)


def test_the_mse_floor_is_the_initial_error_over_the_samples(judged):
    result, _ = judged
    floor = result["mse_floor"]["otdirm_ch4"]
    assert floor["samples"] == 300_001
    np.testing.assert_allclose(floor["e0"], [0.9, -0.9, -0.9])
    np.testing.assert_allclose(floor["floor"], 0.81 / 300_001)
    assert result["mse_floor"]["otdirm_ch4_smc"]["floor"] == [0.0, 0.0, 0.0]  # q(0) = q_d(0)


def test_a_tracking_law_needs_at_least_the_bound():
    # bsmc on the stated set-up tracks to ~1e-4 rad after 5 s: its tail TV and 2-norm are
    # above exact tracking's (the laws chatter, so by far)
    scn = scenarios.make("otdirm_ch4", t1=6.0)
    traj = simulate(scn, controllers.make("bsmc", scn.plant))
    ts = np.asarray(traj.ts)
    tail = ts >= 5.0 - 1e-12
    assert np.sqrt(np.mean(np.asarray(traj.error)[tail] ** 2)) < 1e-3
    _, tau, _, tau_d = printed_bounds.along_reference(scn)
    need = (tau - tau_d)[tail]
    law = np.asarray(traj.tau)[tail]
    assert np.all(np.abs(np.diff(law, axis=0)).sum(0) >= np.abs(np.diff(need, axis=0)).sum(0))
    assert np.all(np.sqrt((law ** 2).sum(0)) >= np.sqrt((need ** 2).sum(0)))


def test_the_printed_tables_against_the_bounds(judged):
    _, rows = judged
    by = lambda measure: [r for r in rows if r["measure"] == measure]  # noqa: E731
    # every NN law's MSE in Tables 4.8-5.13 is below the initial error's floor; the cited
    # CRLSMC values and Table 4.5.1 (no initial error) are not
    mse = [r for r in by("mse") if r["table"] != "4.5.1"]
    assert all(r["impossible"] == (r["law"] != "CRLSMC") for r in mse)
    assert not any(r["impossible"] for r in by("mse") if r["table"] == "4.5.1")
    # every printed TV is below exact tracking's under every reading
    assert len(by("tv")) == 45 and all(r["impossible"] and not r["possible_under"] for r in by("tv"))
    # the 2-norms are possible only without friction and disturbance on the printed model, and
    # within 1-7 % of its gravity torque's 2-norm
    norms = by("norm")
    assert not any(r["impossible"] for r in norms)
    every = set.intersection(*(set(r["possible_under"]) for r in norms))
    assert every == {"otdirm_published, no friction, no disturbance"}
    ratios = [r["gravity_norm_ratio"] for r in norms if r["law"] != "CRLSMC"]
    assert 1.0 < min(ratios) and max(ratios) < 1.07


def test_the_item_reports_the_counts(judged):
    result, rows = judged
    text = printed_bounds.format_result(dict(result, rows=rows), None)
    assert "| TV | 45 | 45 |" in text and "| 2-norm | 45 | 0 |" in text
    assert "every printed TV is possible: none" in text
