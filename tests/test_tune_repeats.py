"""K seeds of a tuner as one vmapped batch (`tune.run_repeats`) and `jaxctrl tune --repeats`."""

import json

import jax
import numpy as np
import pytest

import jaxctrl
from jaxctrl import cli, tune

SCN = jaxctrl.scenarios.make("two_link_ch3", t1=1.5)


@pytest.fixture(scope="module")
def objective():
    return tune.objective(SCN, "pid", ["Kp", "Kd"])


def test_each_repeat_computes_what_its_own_run_computes(objective):
    keys = jax.random.split(jax.random.key(3), 4)
    rep = tune.run_repeats(tune.PSO(n_particles=8), objective, keys, 4)
    for k in (0, 3):
        alone = tune.run(tune.PSO(n_particles=8), objective, keys[k], 4, progress=False,
                         step_check=False)
        np.testing.assert_allclose(rep.best_costs[k], alone.best_cost, rtol=1e-9)
        np.testing.assert_allclose(rep.best_thetas[k], alone.best_theta, rtol=1e-9)
        np.testing.assert_allclose(rep.history[k], alone.history["best"], rtol=1e-9)
    assert rep.median == pytest.approx(np.median(rep.best_costs))
    q1, q3 = np.percentile(rep.best_costs, [25, 75])
    assert rep.iqr == pytest.approx(q3 - q1)
    # the evaluations to the (median) target: the first iteration whose running best reaches it
    for k in range(4):
        hit = np.nonzero(rep.history[k] <= rep.target)[0]
        expected = (hit[0] + 1) * 8 if hit.size else np.inf
        assert rep.evals_to_target[k] == expected
    assert np.sum(np.isfinite(rep.evals_to_target)) >= 2


def test_repeats_refuse_what_they_cannot_run(objective):
    with pytest.raises(ValueError, match="keys"):
        tune.run_repeats(tune.PSO(), objective, jax.random.key(0), 2)
    with pytest.raises(ValueError, match="single-cost"):
        tune.run_repeats(tune.PSO(), tune.objective(SCN, "pid", ["Kp", "Kd"], cost="iste,tv"),
                         jax.random.split(jax.random.key(0), 2), 2)


def test_the_repeats_command_writes_medians_and_paired_tests(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "_enable_compilation_cache", lambda: None)
    out = tmp_path / "r"
    argv = ["tune", "--controller", "pid", "--params", "Kp,Kd", "--t1", "1.5", "--tuner",
            "pso,nelder_mead", "--budget", "24", "--population", "8", "--repeats", "5",
            "--no-resolve-steps", "--no-progress", "--out", str(out)]
    assert cli.main(argv) == 0
    data = json.loads((out / "repeats.json").read_text())
    assert set(data) == {"pso", "nelder_mead"}
    assert len(data["pso"]["best_costs"]) == 5
    assert data["pso"]["median"] == pytest.approx(np.median(data["pso"]["best_costs"]))
    test = data["nelder_mead"]["wilcoxon_against_pso"]
    assert "p" in test and 0.0 <= test["p"] <= 1.0
    assert "median best" in capsys.readouterr().out


def test_objectives_of_one_structure_share_a_compiled_loop():
    from jaxctrl import scenarios

    runs = {}
    for share in (False, True):
        for level in (3.0, 6.0):
            scn = scenarios.make("two_link_ch3", t1=1.2, disturbance_percent=level)  # step at 1 s
            obj = tune.objective(scn, "smc", "lam,K_w,phi")
            runs[share, level] = tune.run(tune.PSO(n_particles=4), obj, jax.random.key(1), 2,
                                          progress=False, step_check=False, share_compiled=share)
    for level in (3.0, 6.0):  # the same program: the same tuning
        assert runs[True, level].best_cost == pytest.approx(runs[False, level].best_cost, rel=1e-12)
    assert runs[True, 6.0].compile_s == 0.0  # the second level reused the first's loop
    assert runs[False, 6.0].compile_s > 0.0  # folded constants: one compilation per level
    assert runs[True, 3.0].best_cost != runs[True, 6.0].best_cost  # the values did change
    # another integral criterion is data too: the same loop, the criterion's own values
    scn = scenarios.make("two_link_ch3", t1=1.2, disturbance_percent=3.0)
    for cost in ("iate", "ise", "ist2e"):
        obj = tune.objective(scn, "smc", "lam,K_w,phi", cost=cost)
        shared = tune.run(tune.PSO(n_particles=4), obj, jax.random.key(1), 2, progress=False,
                          step_check=False, share_compiled=True)
        alone = tune.run(tune.PSO(n_particles=4), obj, jax.random.key(1), 2, progress=False,
                         step_check=False)
        assert shared.compile_s == 0.0 and alone.compile_s > 0.0, cost
        assert shared.best_cost == pytest.approx(alone.best_cost, rel=1e-12), cost
    rep = tune.run_repeats(tune.PSO(n_particles=4), obj, jax.random.split(jax.random.key(1), 2), 2,
                           share_compiled=True)
    again = tune.run_repeats(tune.PSO(n_particles=4), tune.objective(scn, "smc", "lam,K_w,phi", cost="iae"),
                             jax.random.split(jax.random.key(1), 2), 2, share_compiled=True)
    assert again.compile_s < 0.05 * rep.compile_s and np.all(np.isfinite(rep.best_costs))


def test_random_starts_leave_the_defaults_and_repeat_like_separate_runs():
    from jaxctrl import scenarios

    scn = scenarios.make("two_link_ch3", t1=0.5)
    obj = tune.objective(scn, "smc", "lam,K_w,phi")
    keys = jax.random.split(jax.random.key(4), 2)
    nm = tune.NelderMead()
    rep = tune.run_repeats(nm, obj, keys, 3, start="random")
    for i in range(2):
        alone = tune.run(nm, obj, keys[i], 3, progress=False, step_check=False, start="random")
        assert alone.best_cost == pytest.approx(rep.best_costs[i], rel=1e-9, nan_ok=True)
    box = tune._base.Box(lo=obj.search_lo, hi=obj.search_hi, z0=obj.z0)
    starts = [np.asarray(box.started("random", k).z0) for k in keys]
    assert not np.allclose(starts[0], starts[1]) and not np.allclose(starts[0], np.asarray(obj.z0))
    assert all(np.all(s >= np.asarray(obj.search_lo)) and np.all(s <= np.asarray(obj.search_hi))
               for s in starts)
    assert np.asarray(box.started("defaults", keys[0]).z0) == pytest.approx(np.asarray(obj.z0))
    with pytest.raises(ValueError, match="parameter 'start'"):
        tune.run(nm, obj, keys[0], 1, progress=False, step_check=False, start="best")
