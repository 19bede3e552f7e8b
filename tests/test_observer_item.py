"""The observer's convergence: `metrics.observer_convergence` and the `observer.convergence` item."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctrl import metrics
from jaxctrl.thesis import observer_item
from jaxctrl.thesis.items import TINY


def test_observer_convergence_on_a_closed_form():
    ts = jnp.linspace(0.0, 4.0, 4001)
    decay = jnp.exp(-ts)[:, None] * jnp.array([[1.0, 0.5]])
    out = metrics.observer_convergence(ts, decay, decay, tol_q=np.exp(-2.0), tol_p=np.exp(-3.0))
    np.testing.assert_allclose(np.asarray(out["t_q"]), [2.0, 2.0 - np.log(2.0)], atol=2e-3)
    np.testing.assert_allclose(np.asarray(out["t_p"]), [3.0, 3.0 - np.log(2.0)], atol=2e-3)
    # (1/T) int ||p~||^2 = 1.25 (1 - e^-2T) / (2T)
    assert float(out["mean_p_tilde_sq"]) == pytest.approx(1.25 * (1 - np.exp(-8.0)) / 8.0, rel=1e-6)
    # jit, vmap and grad of the time average
    f = lambda a: metrics.observer_convergence(ts, a * decay, a * decay)["mean_p_tilde_sq"]  # noqa: E731
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(f))(jnp.array([1.0, 2.0]))),
                               [float(f(1.0)), float(f(2.0))], rtol=1e-12)
    assert float(jax.grad(f)(1.0)) == pytest.approx(2.0 * float(f(1.0)), rel=1e-9)
    never = metrics.observer_convergence(ts, jnp.ones((4001, 1)), jnp.ones((4001, 1)))
    assert np.isinf(np.asarray(never["t_q"])).all()


@pytest.mark.slow  # ~15 s of rollouts: the judges' logic runs on fake rows by default
def test_the_item_measures_every_observer_law(tmp_path):
    result = observer_item.run(TINY, tmp_path)
    assert [r["law"] for r in result["rows"]] == list(observer_item.OBSERVER_LAWS)
    for r in result["rows"]:
        assert r["status"] == 0
        # the observer starts at the state (q~(0) = 0) and its position error stays small
        assert max(r["tail_rms_q"]) < 1e-2
    assert (tmp_path / result["figures"][0]).stat().st_size > 10_000
    assert "| nnaobsmc | otdirm_ch4 |" in observer_item.format_result(result, TINY)


def test_the_observer_judge_on_given_rows():
    from jaxctrl.thesis import claims

    rows = [dict(law=f"nnao{k}", converged=k != "smc", tail_rms_p=[0.1, 0.0, 0.0])
            for k in ("smc", "bsmc", "ibsmc")]
    found = {c["id"]: c for c in claims.claims({"observer.convergence": {"rows": rows}})}
    assert found["observer_converges"]["verdict"] == "partly holds"
    assert found["observer_converges"]["evidence"].startswith("2 of 3 laws settle")
