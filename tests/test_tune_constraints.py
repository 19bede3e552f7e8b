"""Tuning results an engineer can use: theta shapes, constraints, the step check, rank tests."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

import jaxctrl
from jaxctrl import stats, tune
from jaxctrl.tune import constraints as C

SCN = jaxctrl.scenarios.make("two_link_ch3", t1=1.5)  # the 800 N m step acts from 1 s


@pytest.fixture(scope="module")
def pid_objective():
    return tune.objective(SCN, "pid", ["Kp", "Kd"], cost="iste")


@pytest.mark.parametrize("theta", [[400.0, 60.0, 1e9], [400.0], [[400.0, 60.0], [1.0, 2.0]]])
def test_a_theta_of_the_wrong_shape_is_refused_naming_the_parameters(pid_objective, theta):
    with pytest.raises(ValueError, match=r"shape \(2,\).*\['Kp', 'Kd'\].*got shape"):
        pid_objective(jnp.asarray(theta))
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        pid_objective.search_cost(jnp.asarray(theta))


def test_a_4_gain_objective_given_2_values_says_so_not_a_broadcasting_error():
    obj = tune.objective(SCN, "pidsmcb", ["Kp", "Ki", "Kd", "K_w"])
    with pytest.raises(ValueError, match=r"shape \(4,\).*got shape \(2,\)"):
        obj(jnp.ones(2))


def test_constraint_values_are_those_of_the_trajectory(pid_objective):
    theta = np.array([500.0, 60.0])
    traj = jaxctrl.simulate(SCN, pid_objective.controller_for(theta), save_every=10)
    tau, e, ts = np.asarray(traj.tau), np.asarray(traj.error), np.asarray(traj.ts)
    peak = np.abs(tau).max(axis=0)
    rate = np.abs(np.diff(tau, axis=0)).sum(axis=0) / (ts[-1] - ts[0])
    late = np.abs(e[ts >= 1.2]).max(axis=0)
    got = C.report([C.max_torque(peak.max() * 2), C.max_torque_rate(rate.max() / 2),
                    C.max_error(late.max() * 1.5, after=1.2)], traj)
    np.testing.assert_allclose(got["max_torque"]["value"], peak, rtol=1e-12)
    np.testing.assert_allclose(got["max_torque_rate"]["value"], rate, rtol=1e-12)
    np.testing.assert_allclose(got["max_error"]["value"], late, rtol=1e-12)
    assert got["max_torque"]["holds"] and not got["max_torque_rate"]["holds"]
    assert got["max_error"]["holds"]
    np.testing.assert_allclose(got["max_torque"]["margin"], 0.5, rtol=1e-12)
    np.testing.assert_allclose(got["max_torque_rate"]["margin"], -1.0, rtol=1e-12)


def test_the_feasibility_rule_ranks_every_infeasible_point_behind_every_feasible_one():
    limit = 1200.0
    plain = tune.objective(SCN, "pid", ["Kp", "Kd"])
    limited = tune.objective(SCN, "pid", ["Kp", "Kd"], constraints={"max_torque": limit})
    thetas = jnp.array([[100.0, 20.0], [500.0, 60.0], [5000.0, 300.0], [20000.0, 900.0]])
    peaks = [np.abs(np.asarray(jaxctrl.simulate(SCN, plain.controller_for(t), save_every=10).tau)).max()
             for t in thetas]
    costs = np.asarray(tune.evaluate(limited, thetas, devices=1))
    free = np.asarray(tune.evaluate(plain, thetas, devices=1))
    for cost, base, peak in zip(costs, free, peaks):
        if peak <= limit:
            np.testing.assert_allclose(cost, base, rtol=1e-12)
        else:  # INFEASIBLE + the violation, finite: not a divergence
            np.testing.assert_allclose(cost, C.INFEASIBLE + peak / limit - 1.0, rtol=1e-12)
    assert any(p > limit for p in peaks) and any(p <= limit for p in peaks)
    # the penalised cost is differentiable in the violation: a gradient leads back
    g = jax.grad(lambda t: limited(t))(thetas[3])
    assert np.all(np.isfinite(g)) and np.any(g != 0)


def test_a_torque_limit_below_the_step_disturbance_is_refused_before_the_run():
    with pytest.raises(ValueError, match="300 N m on joint 0 is below the 800 N m step"):
        tune.objective(SCN, "pid", ["Kp", "Kd"], constraints={"max_torque": 300.0})
    with pytest.raises(ValueError, match="unknown constraint"):
        tune.objective(SCN, "pid", ["Kp", "Kd"], constraints={"max_force": 3.0})
    with pytest.raises(ValueError, match="positive number"):
        C.max_torque(-1.0)
    with pytest.raises(ValueError, match="3 limits; the arm has 2"):
        tune.objective(SCN, "pid", ["Kp", "Kd"], constraints=[C.max_torque([1e4, 1e4, 1e4])])


def test_a_tuning_under_a_torque_limit_ends_feasible_and_reports_it():
    obj = tune.objective(SCN, "pid", ["Kp", "Kd"], constraints={"max_torque": 1200.0},
                         bounds={"Kp": (50.0, 5e4), "Kd": (5.0, 2e3)})
    res = tune.run(tune.PSO(n_particles=8), obj, jax.random.key(1), 4, progress=False,
                   step_check=False)
    assert res.constraints["max_torque"]["holds"]
    assert max(res.constraints["max_torque"]["value"]) <= 1200.0
    assert res.best_cost < C.INFEASIBLE and res.n_infeasible > 0
    assert res.n_infeasible == int(np.sum(res.history["n_infeasible"]))
    assert "constraints" in res.as_dict() and res.step_check is None


def test_the_step_check_flags_a_gain_rk4_does_not_resolve_and_passes_one_it_does():
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.5, dt=2e-3)
    obj = tune.objective(scn, "pid", ["Kp", "Kd"])
    calm = tune.step_check(obj, np.array([400.0, 40.0]))
    # a double pole at -1300 /s: lambda dt = -2.6, near the edge of RK4's region (-2.785);
    # the cost moves 6 %, the peak torque 150 %
    stiff = tune.step_check(obj, np.array([1.69e6, 2600.0]))
    assert calm["resolved"] and calm["dt"] == [2e-3, 1e-3, 2e-4]
    assert calm["relative_change"]["cost"][0] < 0.1
    assert not stiff["resolved"]
    for key in ("cost", "peak_torque", "tail_error"):
        assert len(calm[key]) == 3 and calm["relative_change"][key][-1] == 0.0
    assert tune.step_check(obj, np.array([400.0, 40.0]), factors=(1, 10))["dt"] == [2e-3, 2e-4]
    with pytest.raises(ValueError, match="factors"):
        tune.step_check(obj, np.array([400.0, 40.0]), factors=(2, 10))


def test_run_records_the_step_check_of_its_best_point(pid_objective):
    res = tune.run(tune.PSO(n_particles=4), pid_objective, jax.random.key(0), 2, progress=False)
    assert set(res.step_check) >= {"dt", "cost", "peak_torque", "tail_error", "relative_change",
                                   "resolved"}
    assert res.as_dict()["step_check"]["resolved"] == res.step_check["resolved"]
    np.testing.assert_allclose(res.step_check["cost"][0], res.best_cost, rtol=1e-9)


def test_resolve_steps_makes_an_unresolved_point_infeasible():
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.5, dt=2e-3)
    # every step sampled: the torque peak of the unresolved point lasts one step
    obj = tune.objective(scn, "pid", ["Kp", "Kd"], resolve_steps=True, save_every=1)
    plain = tune.objective(scn, "pid", ["Kp", "Kd"], save_every=1)
    thetas = jnp.array([[400.0, 40.0], [1.69e6, 2600.0]])
    costs = np.asarray(tune.evaluate(obj, thetas, devices=1))
    np.testing.assert_allclose(costs[0], tune.evaluate(plain, thetas[:1], devices=1)[0], rtol=1e-12)
    assert np.isfinite(costs[1]) and costs[1] > C.INFEASIBLE
    with pytest.raises(ValueError, match="step_tolerances"):
        tune.objective(scn, "pid", ["Kp", "Kd"], resolve_steps=True, step_tolerances=(0.1,))


@pytest.mark.parametrize("case", ["exact", "asymptotic", "ties", "zeros"])
def test_wilcoxon_agrees_with_scipy(case):
    rng = np.random.default_rng(3)
    n = {"exact": 15, "asymptotic": 70, "ties": 11, "zeros": 25}[case]
    x = rng.normal(size=n)
    y = x + rng.normal(0.4, 1.0, size=n)
    if case == "ties":
        x, y = np.round(x), np.round(y)
    if case == "zeros":
        y[:3] = x[:3]
    ours, ref = stats.wilcoxon(x, y), scipy.stats.wilcoxon(x, y)
    np.testing.assert_allclose(ours.statistic, ref.statistic, rtol=1e-12)
    np.testing.assert_allclose(ours.p, ref.pvalue, rtol=1e-9)


def test_friedman_agrees_with_scipy_with_and_without_ties():
    rng = np.random.default_rng(4)
    groups = [rng.normal(size=9) + 0.4 * j for j in range(4)]
    for data in (groups, [np.round(g) for g in groups]):
        ours, ref = stats.friedman(*data), scipy.stats.friedmanchisquare(*data)
        np.testing.assert_allclose(ours.statistic, ref.statistic, rtol=1e-12)
        np.testing.assert_allclose(ours.p, ref.pvalue, rtol=1e-9)
    with pytest.raises(ValueError, match="at least 3 groups"):
        stats.friedman(groups[0], groups[1])
    with pytest.raises(ValueError, match="same length"):
        stats.wilcoxon([1.0, 2.0], [1.0])


def test_non_dominated_keeps_exactly_the_points_no_other_point_dominates():
    rng = np.random.default_rng(5)
    costs = np.concatenate([rng.random((60, 2)), [[0.5, 0.5], [0.5, 0.5], [np.inf, 0.0]]])
    chosen = tune.non_dominated(costs)
    finite = np.all(np.isfinite(costs), axis=1)
    for i in range(len(costs)):
        dominated = any(np.all(costs[j] <= costs[i]) and np.any(costs[j] < costs[i])
                        for j in range(len(costs)) if finite[j])
        duplicate_before = any(np.all(costs[j] == costs[i]) for j in range(i))
        assert (i in chosen) == (finite[i] and not dominated and not duplicate_before)


@pytest.fixture(scope="module")
def pid_front():
    obj = tune.objective(SCN, "pid", ["Kp", "Kd"], cost=("iste", "tv"),
                         bounds={"Kp": (100.0, 1e5), "Kd": (10.0, 1e3)})
    return obj, tune.pareto(obj, tune.PSO(n_particles=8), jax.random.key(0), n_iters=6,
                            n_weights=8)


def test_the_front_is_non_dominated_and_matches_an_exhaustive_grid(pid_front):
    obj, front = pid_front
    assert front.costs.shape[1] == 2 and len(front.costs) >= 5
    for i, c in enumerate(front.costs):  # no returned point dominates another
        others = np.delete(front.costs, i, axis=0)
        assert not np.any(np.all(others <= c, axis=1) & np.any(others < c, axis=1))
    # the returned gains reproduce their costs
    np.testing.assert_allclose(np.asarray(obj(jnp.asarray(front.thetas[0]))), front.costs[0], rtol=1e-9)
    # an exhaustive 24 x 24 log grid of the same box: its front lies no lower than ours by
    # more than the grid's own resolution, and ours is no lower than any grid point allows
    kp, kd = np.meshgrid(np.geomspace(100.0, 1e5, 24), np.geomspace(10.0, 1e3, 24))
    grid = np.stack([kp.ravel(), kd.ravel()], axis=1)
    costs = np.asarray(tune.evaluate(obj, grid, devices=1))
    best = costs[tune.non_dominated(costs)]
    for c in best:  # every grid front point is matched or beaten by ours within 20 %
        close = np.all(front.costs <= c * 1.2, axis=1)
        assert np.any(close), (c, front.costs)


def test_a_front_of_one_weight_is_the_weighted_tuning(pid_front):
    # weight (1, 0) minimises log ISTE: PSO compares costs only, so its run is tune.run's on
    # ISTE with the same key, and the front's least ISTE is that run's best cost
    obj, _ = pid_front
    key = jax.random.key(3)
    one = tune.pareto(obj, tune.PSO(n_particles=8), key, n_iters=4, weights=[[1.0, 0.0]])
    iste = tune.objective(SCN, "pid", ["Kp", "Kd"], bounds={"Kp": (100.0, 1e5), "Kd": (10.0, 1e3)})
    alone = tune.run(tune.PSO(n_particles=8), iste, jax.random.split(key, 1)[0], 4,
                     progress=False, step_check=False)
    np.testing.assert_allclose(one.costs[:, 0].min(), alone.best_cost, rtol=1e-9)
    np.testing.assert_array_equal(one.weights, [[1.0, 0.0]])
    for bad in ([[0.5, 0.4]], [[1.0, 0.0, 0.0]], [[-0.5, 1.5]]):
        with pytest.raises(ValueError, match="parameter 'weights'"):
            tune.pareto(obj, tune.PSO(n_particles=8), key, n_iters=1, weights=bad)


def test_run_refuses_a_multi_cost_objective(pid_front):
    obj, _ = pid_front
    with pytest.raises(ValueError, match="tune.pareto"):
        tune.run(tune.PSO(n_particles=4), obj, jax.random.key(0), 1)
    with pytest.raises(ValueError, match="two or more costs"):
        tune.pareto(tune.objective(SCN, "pid", ["Kp", "Kd"]))
    with pytest.raises(ValueError, match="distinct"):
        tune.objective(SCN, "pid", ["Kp", "Kd"], cost=("iste", "iste"))


def test_median_index_is_the_lower_median_with_nan_last():
    assert stats.median_index([3.0, 1.0, 2.0]) == 2
    assert stats.median_index([4.0, 1.0, 3.0, 2.0]) == 3  # lower median (2.0) of an even count
    assert stats.median_index([np.nan, 1.0, 2.0]) == 2  # NaN ranks last
    values = np.random.default_rng(0).normal(size=9)
    assert values[stats.median_index(values)] == np.median(values)
    with pytest.raises(ValueError, match="'values'"):
        stats.median_index([])
