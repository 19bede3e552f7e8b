"""Learned gain scheduling: the batched data set, Scheduled controllers, ANOVA, model files, CLI."""

import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl import controllers, networks, schedule, stats, tune
from jaxctrl.controllers.scheduled import constant_model

SCN = jaxctrl.scenarios.make("two_link_ch3", t1=1.2)  # the step acts from 1 s
PRINTED = dict(gains="thesis")  # the gain set of the untuned gains
BOUNDS = {"K_w": (1e3, 1e7), "phi": (1e-2, 10.0)}
LEVELS = [2.0, 5.0, 9.0]
PSO = tune.PSO(n_particles=6)


@pytest.fixture(scope="module")
def small_dataset():  # Table 3.4.5's printed PID gains fixed, as the thesis's data set
    return schedule.dataset(SCN, "pidsmcb", ["K_w", "phi"], LEVELS, test_levels=[7.55],
                            tuner=PSO, n_iters=3, seed=3, bounds=BOUNDS, progress=False,
                            controller_options=PRINTED)


def test_the_batched_data_set_equals_per_level_tunings(small_dataset):
    ds = small_dataset
    assert ds.levels.tolist() == [2.0, 5.0, 7.55, 9.0] and ds.test.tolist() == [False, False, True, False]
    keys = jax.random.split(jax.random.key(3), 4)
    for i, level in list(enumerate(ds.levels))[1:3]:
        obj = schedule.objective_at(SCN, "pidsmcb", ["K_w", "phi"], level, bounds=BOUNDS,
                                    controller_options=PRINTED)
        one = tune.run(PSO, obj, keys[i], 3, devices=1, progress=False, step_check=False)
        np.testing.assert_allclose(ds.gains[i], one.best_theta, rtol=1e-9)
        # the same gains; the cost agrees to the rollout's sensitivity to operation order (a
        # stiff boundary layer at K_w / phi ~ 1e5 amplifies rounding to ~1e-3 relative)
        np.testing.assert_allclose(ds.cost[i], one.best_cost, rtol=2e-2)
    # the harder the disturbance, the larger the tuned cost
    assert np.all(np.diff(ds.cost) > 0)
    p = ds.provenance
    assert p["controller"] == "pidsmcb" and p["seed"] == 3 and p["budget_per_level"] == 18
    assert p["fixed_gains"]["Kp"] == [734.5, 747.2] and p["jaxctrl_version"] == jaxctrl.__version__


def test_data_set_files_round_trip(small_dataset, tmp_path):
    small_dataset.save(str(tmp_path))
    back = schedule.Dataset.load(str(tmp_path / "dataset.json"))
    np.testing.assert_allclose(back.gains, small_dataset.gains)
    assert back.params == ("K_w", "phi") and back.test.tolist() == small_dataset.test.tolist()
    lines = (tmp_path / "dataset.csv").read_text().splitlines()
    assert lines[0] == "level,test,K_w,phi,J" and len(lines) == 5


def test_an_interrupted_data_set_resumes_from_the_levels_done(small_dataset, tmp_path):
    path = str(tmp_path / "progress.json")
    calls = []

    def interrupt(levels_done, it, total):
        calls.append(levels_done)
        if levels_done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        schedule.dataset(SCN, "pidsmcb", ["K_w", "phi"], LEVELS, test_levels=[7.55], tuner=PSO,
                         n_iters=3, seed=3, bounds=BOUNDS, block_size=2, checkpoint=path,
                         progress=interrupt, controller_options=PRINTED)
    assert len(json.load(open(path))["rows"]) == 2
    resumed_calls = []
    ds = schedule.dataset(SCN, "pidsmcb", ["K_w", "phi"], LEVELS, test_levels=[7.55], tuner=PSO,
                          n_iters=3, seed=3, bounds=BOUNDS, block_size=2, checkpoint=path,
                          resume=True, progress=lambda *a: resumed_calls.append(a[0]),
                          controller_options=PRINTED)
    assert min(resumed_calls) == 2  # the first block was not tuned again
    np.testing.assert_allclose(ds.gains, small_dataset.gains, rtol=1e-9)
    with pytest.raises(ValueError, match="different data set"):
        schedule.dataset(SCN, "pidsmcb", ["K_w", "phi"], LEVELS, tuner=PSO, n_iters=3, seed=4,
                         bounds=BOUNDS, block_size=2, checkpoint=path, resume=True, progress=False)
    for foreign in (b"\x80\x04junk", b"[1, 2]"):  # a pickle, JSON of another shape
        open(path, "wb").write(foreign)
        with pytest.raises(ValueError, match="not a jaxctrl data-set checkpoint"):
            schedule.dataset(SCN, "pidsmcb", ["K_w", "phi"], LEVELS, tuner=PSO, n_iters=3, seed=3,
                             bounds=BOUNDS, block_size=2, checkpoint=path, resume=True, progress=False)


def _anfis_models(ds):
    models, _ = schedule.train_anfis(ds, mf="gaussmf", n_mfs=2, epochs=5)
    return models


def test_a_scheduled_controller_is_its_base_law_at_the_models_gains(small_dataset):
    models = _anfis_models(small_dataset)
    ctrl = schedule.scheduled(small_dataset, models).at_level(6.0)
    gains = np.asarray(ctrl.scheduled_gains())
    expected = [float(models[g](jnp.array([6.0]))) for g in ("K_w", "phi")]
    np.testing.assert_allclose(gains, np.maximum(expected, 1e-6), rtol=1e-12)
    base = controllers.make("pidsmcb", SCN.plant, gains="thesis", K_w=gains[0], phi=gains[1])
    # one evaluation of the law at random states: the same torque and state derivative
    rng = np.random.default_rng(0)
    ref = SCN.reference(0.3)
    for _ in range(5):
        meas = controllers.Measurement(jnp.asarray(rng.normal(size=2)), jnp.asarray(rng.normal(size=2)))
        z = jnp.asarray(rng.normal(size=2))
        np.testing.assert_allclose(ctrl(0.3, meas, ref, z), base(0.3, meas, ref, z), rtol=1e-12)
        np.testing.assert_allclose(ctrl.state_derivative(0.3, meas, ref, z),
                                   base.state_derivative(0.3, meas, ref, z), rtol=1e-12)
    scn = eqx.tree_at(lambda s: s.disturbance, SCN,
                      jaxctrl.disturbances.StepDisturbance.percent_of_max(6.0, SCN.max_torque, 2, 1.0))
    a = jaxctrl.simulate(scn, ctrl, save_every=10)
    b = jaxctrl.simulate(scn, base, save_every=10)
    before = np.asarray(a.ts) < 1.0  # after the step the stiff boundary layer amplifies rounding
    np.testing.assert_allclose(a.q[before], b.q[before], rtol=1e-9, atol=1e-12)
    iste = [float(jnp.sum(jaxctrl.metrics.iste(t.ts, t.error))) for t in (a, b)]
    np.testing.assert_allclose(iste[0], iste[1], rtol=2e-2)
    assert "scheduled_gains" in a.outputs
    # the level is read from a scenario's step
    np.testing.assert_allclose(ctrl.for_scenario(scn).level, 6.0)


def test_scheduled_controller_under_jit_vmap_grad(small_dataset):
    # a smooth, moderate schedule (K_w / phi ~ 3e3): the tuned ones sit in a stiff boundary
    # layer where rollouts agree only to ~1e-3 between operation orders
    levels = np.array([0.0, 5.0, 10.0])
    smooth = schedule.Dataset(levels=levels, params=("K_w", "phi"),
                              gains=np.stack([5e3 + 300.0 * levels, 2.0 + 0.1 * levels], 1),
                              cost=np.zeros(3), test=np.zeros(3, bool),
                              provenance=small_dataset.provenance)
    ctrl = schedule.scheduled(smooth, _anfis_models(smooth))

    # one objective over the level and the K_w model's consequents: jit, vmap, grad
    obj = tune.objective(SCN, ctrl, {"level": lambda c: c.level, "w": lambda c: c.models[0].inner.consequent},
                         bounds={"level": (-1.0, 20.0), "w": (-1e9, 1e9)}, disturbance_levels=[5.0])
    theta = obj.decode(obj.z0).at[0].set(6.0)
    f = jax.jit(lambda t: obj(t))
    thetas = jnp.stack([theta.at[0].set(3.0), theta])
    np.testing.assert_allclose(jax.jit(jax.vmap(lambda t: obj(t)))(thetas), [f(t) for t in thetas],
                               rtol=1e-10)
    g = jax.jit(jax.grad(lambda t: obj(t)))(theta)
    h = 1e-4
    fd = (f(theta.at[0].add(h)) - f(theta.at[0].add(-h))) / (2 * h)
    np.testing.assert_allclose(g[0], fd, rtol=1e-4)
    assert np.all(np.isfinite(g)) and np.any(g[1:] != 0)  # through the model's weights too


def test_scheduled_validation():
    base = controllers.make("pidsmcb", SCN.plant, gains="thesis")
    with pytest.raises(ValueError, match="2 models for 1 gains"):
        controllers.Scheduled(base, (constant_model(1.0), constant_model(2.0)), ["K_w"])
    with pytest.raises(ValueError, match="unknown gain 'K'"):
        controllers.Scheduled(base, (constant_model(1.0),), ["K"])
    one = controllers.Scheduled(base, (constant_model(500.0),), ["K_w[1]"])
    np.testing.assert_allclose(one.scheduled_base().K_w, [992.9, 500.0])


def test_anova1_equals_scipy_f_oneway():
    scipy_stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(1)
    groups = [rng.normal(0.0, 1.0, 7), rng.normal(0.8, 1.0, 5), rng.normal(0.3, 2.0, 9)]
    a = stats.anova1(*groups)
    ref = scipy_stats.f_oneway(*groups)
    np.testing.assert_allclose([a.F, a.p], [ref.statistic, ref.pvalue], rtol=1e-10)
    assert (a.df_between, a.df_within) == (2, 18)
    table = a.table
    np.testing.assert_allclose(table[2]["SS"], np.var(np.concatenate(groups)) * 21, rtol=1e-12)
    assert "| Columns |" in a.markdown()
    with pytest.raises(ValueError, match="at least 2 groups"):
        stats.anova1([1.0, 2.0])


def test_model_files_round_trip_and_refuse_other_files(tmp_path):
    x = np.linspace(0, 1, 20)
    anfis, _ = networks.fit_anfis(x[:, None], x**2, mf="gbellmf", n_mfs=3, epochs=3)
    W1, b1, W2, b2 = networks.mlp.nguyen_widrow(jax.random.key(0), 1, 4, 2)  # no training needed
    z = jnp.zeros
    mlp = networks.MLP(W1=W1, b1=b1, W2=W2, b2=b2, x_lo=z(1), x_hi=jnp.ones(1), y_lo=z(2),
                       y_hi=jnp.ones(2))
    for model, name in ((anfis, "a.eqx"), (mlp, "m.eqx")):
        networks.save_model(str(tmp_path / name), model)
        back = networks.load_model(str(tmp_path / name))
        np.testing.assert_allclose(jax.vmap(back)(jnp.asarray(x[:, None])),
                                   jax.vmap(model)(jnp.asarray(x[:, None])), rtol=1e-12)
    import pickle

    (tmp_path / "p.eqx").write_bytes(pickle.dumps({"x": 1}))
    with pytest.raises(ValueError, match="not a jaxctrl model file"):
        networks.load_model(str(tmp_path / "p.eqx"))


def test_schedule_cli_writes_every_file(tmp_path):
    from jaxctrl.cli import main

    out = tmp_path / "run"
    rc = main(["schedule", "--levels", "0:10:5", "--test-levels", "7.55,9.35", "--budget", "12",
               "--population", "6", "--t1", "1.2", "--epochs", "3", "--n-mfs", "2",
               "--models", "anfis", "--out", str(out), "--no-progress"])
    assert rc == 0
    for name in ("dataset.json", "dataset.csv", "training.json", "comparison.json", "comparison.md",
                 "anova.json", "anova.png", "models/anfis_gauss2mf_K_w.eqx"):
        assert (out / name).exists(), name
    training = json.loads((out / "training.json").read_text())
    assert set(training["training_rmse"]["anfis"]["gauss2mf"]) == {"K_w", "phi"}
    assert "3.3.1" in training["thesis"]
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert rows[0]["level"] == 7.55 and np.isfinite(rows[0]["J_ANFIS"]) and rows[0]["thesis"]
    anova = json.loads((out / "anova.json").read_text())
    assert set(anova["groups"]) == {"PSO", "ANFIS"} and anova["df_within"] == 2
    assert main(["schedule", "--levels", "3:1:1", "--out", str(out)]) == 2
    assert main(["schedule", "--mf", "bell", "--out", str(out)]) == 2
    assert main(["schedule", "--budget", "3", "--out", str(out)]) == 2


# tail: RMS error over 1.5..2 s, the second half-second after the 10 % step at 1 s
@pytest.mark.parametrize("name, scenario, tail", [("absmc", "single_link_ch2", 0.02),
                                                  ("nn_apidsmcb", "two_link_ch3", 0.15),
                                                  ("anfis_apidsmcb", "two_link_ch3", 0.15)])
def test_registered_scheduled_controllers_track_and_transform(name, scenario, tail):
    assert controllers.thesis_scenario(name) == scenario
    scn = jaxctrl.scenarios.make(scenario, t1=2.0)
    ctrl = controllers.make(name, scn.plant)  # the shipped models, scheduled at the printed 10 %
    assert isinstance(ctrl, controllers.Scheduled) and float(ctrl.level) == 10.0
    traj = jaxctrl.simulate(scn, ctrl)
    e = np.asarray(traj.error)
    assert np.sqrt(np.mean(e[-500:] ** 2)) < tail  # tracks through the 10 % step at 1 s
    with pytest.raises(ValueError, match="option 'level'"):
        controllers.make(name, scn.plant, level=-1.0)


@pytest.mark.slow
def test_absmc_gradient_through_its_three_models():
    # grad with respect to the level through the three shipped ANFIS models (the generic
    # Scheduled test above covers jit, vmap and grad in the default suite)
    short = jaxctrl.scenarios.make("single_link_ch2", t1=0.05)
    ctrl = controllers.make("absmc", short.plant)
    obj = tune.objective(short, ctrl, {"level": lambda c: c.level}, bounds={"level": (0.0, 50.0)})
    assert np.all(np.isfinite(jax.grad(lambda t: obj(t))(jnp.array([4.0]))))


_SHARDED_LEVELS = """
import jax, numpy as np, jaxctrl
from jaxctrl import schedule, tune
assert len(jax.devices()) == 2
scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.1)
args = dict(tuner=tune.PSO(n_particles=4), n_iters=2, seed=1, bounds={"K_w": (1e3, 1e5), "phi": (0.5, 10.0)},
            progress=False)
two = schedule.dataset(scn, "pidsmcb", ["K_w", "phi"], [1.0, 4.0, 8.0], devices=2, **args)  # 3 levels: one padded
one = schedule.dataset(scn, "pidsmcb", ["K_w", "phi"], [1.0, 4.0, 8.0], devices=1, **args)
np.testing.assert_allclose(two.gains, one.gains, rtol=1e-9)
np.testing.assert_allclose(two.cost, one.cost, rtol=1e-6)
print("OK")
"""


@pytest.mark.slow
def test_levels_sharded_over_two_devices_match_one_device():
    import os
    import subprocess
    import sys

    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    out = subprocess.run([sys.executable, "-c", _SHARDED_LEVELS], capture_output=True, text=True,
                         env=env, timeout=600)
    assert out.returncode == 0 and "OK" in out.stdout, out.stderr[-3000:]
