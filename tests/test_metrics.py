import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctrl import metrics

T, A = 3.0, 2.0
TS = jnp.linspace(0.0, T, 30001)
E = jnp.exp(-A * TS)


@pytest.mark.parametrize("fn,closed", [
    (metrics.ise, (1 - np.exp(-2 * A * T)) / (2 * A)),
    (metrics.iae, (1 - np.exp(-A * T)) / A),
    (metrics.iate, (1 - (1 + A * T) * np.exp(-A * T)) / A**2),
    (metrics.iste, (1 - (1 + 2 * A * T) * np.exp(-2 * A * T)) / (4 * A**2)),
    (metrics.ist2e, (2 - (2 + 4 * A * T + 4 * A**2 * T**2) * np.exp(-2 * A * T)) / (8 * A**3)),
])
def test_integral_criteria_against_closed_forms(fn, closed):
    np.testing.assert_allclose(fn(TS, E), closed, rtol=1e-7)
    # per channel on (T, n), and sign-independent
    two = jnp.stack([E, -E], axis=1)
    np.testing.assert_allclose(fn(TS, two), [closed, closed], rtol=1e-7)


def test_general_criterion_equals_named_ones():
    np.testing.assert_allclose(metrics.integral_criterion(TS, E, 1, 2), metrics.iste(TS, E))
    np.testing.assert_allclose(metrics.integral_criterion(TS, E, 1, 1), metrics.iate(TS, E))


def test_mse_tv_and_two_norm():
    ts = jnp.linspace(0.0, 2 * np.pi, 100001)
    x = jnp.stack([3 * jnp.sin(ts), jnp.ones_like(ts)], axis=1)
    np.testing.assert_allclose(metrics.total_variation(ts, x), [12.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(metrics.mse(ts, x)[1], 1.0)
    np.testing.assert_allclose(metrics.mse(ts, x)[0], 4.5, rtol=1e-4)
    np.testing.assert_allclose(metrics.input_2norm(ts, x)[1], np.sqrt(ts.shape[0]))


def test_tail_rms_is_the_rms_of_the_last_fifth():
    x = jnp.concatenate([jnp.full((80, 2), 100.0), jnp.stack([jnp.full(20, 3.0), jnp.arange(20.0)], 1)])
    np.testing.assert_allclose(metrics.tail_rms(None, x), [3.0, np.sqrt(np.mean(np.arange(20.0) ** 2))])
    np.testing.assert_allclose(metrics.tail_rms(None, x, fraction=0.5)[0], np.sqrt((30 * 1e4 + 20 * 9) / 50))
    batched = jax.jit(jax.vmap(lambda y: metrics.tail_rms(None, y)))(jnp.stack([x, 2 * x]))
    np.testing.assert_allclose(batched[1], 2 * batched[0])


def test_reaching_time():
    ts = jnp.linspace(0, 1, 1001)
    s = jnp.stack([jnp.exp(-10 * ts), jnp.ones_like(ts)], axis=1)
    t = metrics.reaching_time(ts, s, 1e-2)
    np.testing.assert_allclose(t[0], np.log(100) / 10, atol=1e-3)
    assert np.isinf(t[1])
    # a signal that leaves the band again is not settled until it comes back for good
    bump = jnp.where((ts > 0.5) & (ts < 0.6), 1.0, 0.0)
    np.testing.assert_allclose(metrics.reaching_time(ts, bump, 0.1), 0.6, atol=2e-3)


def test_closed_form_reaching_times():
    # (5.18) as printed and the nonsingular TSM formula NOTES item 2 recommends
    np.testing.assert_allclose(metrics.tsmc_reaching_time(1.0, 200.0, 5, 3), 300.0)
    t_ns = metrics.nonsingular_tsm_reaching_time(0.3, 200.0, 5.0, 3.0)
    np.testing.assert_allclose(t_ns, 5 * 0.3 ** 0.4 / (2 * 200.0 ** 0.6))
    assert 0.03 < float(t_ns) < 0.1  # ~0.06 s, the order of §5.5's reported times
    assert np.isfinite(metrics.btsmc_reaching_time(0.5, 980.0, 100.0, 5.0, 3.0))
    assert np.isfinite(metrics.ibtsmc_reaching_time(0.5, 980.0, 100.0, 540.0, 5.0, 3.0))


def test_metrics_are_differentiable_and_jittable_at_zero_error():
    ts = jnp.linspace(0.0, 1.0, 11)
    for fn in (metrics.ise, metrics.iste, metrics.ist2e, metrics.mse, metrics.input_2norm,
               metrics.tail_rms):
        g = jax.jit(jax.grad(lambda x: jnp.sum(fn(ts, x + 1e-3))))(jnp.zeros(11))
        assert np.all(np.isfinite(g))
    batched = jax.vmap(lambda x: metrics.iste(ts, x))(jnp.ones((4, 11)))
    np.testing.assert_allclose(batched, 0.5 * np.ones(4))


def test_the_integral_criterion_with_traced_exponents_is_each_named_one():
    from jaxctrl.tune.objective import CRITERION_EXPONENTS

    ts = jnp.linspace(0.0, 2.0, 201)
    x = jnp.stack([jnp.sin(3 * ts) * jnp.exp(-ts), 0.1 * jnp.cos(ts)], axis=1)
    shared = jax.jit(metrics.integral_criterion_of)  # one program for every (b, m)
    for name, (b, m) in CRITERION_EXPONENTS.items():
        named = getattr(metrics, name)
        # the same products; under jit XLA may fuse them to within one rounding
        np.testing.assert_allclose(shared(ts, x, jnp.asarray(b), jnp.asarray(m)), named(ts, x),
                                   rtol=1e-14, atol=0)
        g = jax.grad(lambda y: jnp.sum(shared(ts, y, jnp.asarray(b), jnp.asarray(m))))(x)
        np.testing.assert_allclose(g, jax.grad(lambda y: jnp.sum(named(ts, y)))(x), rtol=1e-12, atol=1e-15)
