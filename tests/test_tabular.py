"""DataFrames and CSV of trajectories, tuning histories, comparisons and studies."""

import csv

import jax
import numpy as np
import pytest

import jaxctrl
from jaxctrl import tabular, tune

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def trajectory():
    scenario = jaxctrl.scenarios.make("two_link_ch3", t1=0.2)
    return jaxctrl.simulate(scenario, jaxctrl.controllers.make("pid", scenario.plant), save_every=10)


def test_trajectory_to_pandas_is_time_by_signal_and_joint(trajectory):
    frame = trajectory.to_pandas()
    assert frame.index.name == "t" and len(frame) == trajectory.ts.shape[0]
    np.testing.assert_array_equal(frame.index.to_numpy(), np.asarray(trajectory.ts))
    np.testing.assert_array_equal(frame["q"][2].to_numpy(), np.asarray(trajectory.q[:, 1]))
    np.testing.assert_array_equal(frame["e"][1].to_numpy(), np.asarray(trajectory.error[:, 0]))
    assert set(frame.columns.get_level_values("signal")) == {*tabular.SIGNALS, "e"}
    flat = trajectory.to_pandas(flat=True)
    assert list(flat.columns[:3]) == ["q1", "q2", "qd1"]
    batch = jax.tree_util.tree_map(lambda x: np.stack([x, x]), trajectory)
    with pytest.raises(ValueError, match="batch"):
        batch.to_pandas()


def test_tune_result_history_as_a_frame_and_the_cli_csv(tmp_path):
    obj = tune.FunctionObjective(lambda x: (x[0] - 0.3) ** 2 + x[1] ** 2, [(-1, 1)] * 2)
    result = tune.run(tune.PSO(n_particles=6), obj, jax.random.key(0), 5, step_check=False)
    frame = result.to_pandas()
    assert list(frame.index) == [1, 2, 3, 4, 5]
    np.testing.assert_array_equal(frame["best"].to_numpy(), result.history["best"])
    assert frame["n_evals"].iloc[-1] == result.n_evals
    path = tmp_path / "h.csv"
    tabular.write_csv(tabular.history_records(result), path)
    back = pd.read_csv(path, index_col="iteration")
    np.testing.assert_allclose(back["best"].to_numpy(), frame["best"].to_numpy(), rtol=1e-15)


def test_compare_and_study_rows_as_frames_and_csv(tmp_path):
    from jaxctrl.thesis import compare, study

    result = compare.run_comparison("otdirm_ch4", ["bsmc", "nnaobsmc"], t1=0.02, dt=1e-4, substeps=1)
    frame = compare.to_pandas(result)
    row = frame[(frame.controller == "nnaobsmc") & (frame.measure == "tv") & (frame.link == 1)]
    assert row["thesis"].item() == 1.775 and row["thesis_table"].item() == "4.8.3"  # Table 4.8.3
    assert row["jaxctrl"].item() == pytest.approx(result["controllers"]["nnaobsmc"]["tv"][0])
    compare.write(result, tmp_path)
    with open(tmp_path / "compare.csv") as fh:
        assert len(list(csv.DictReader(fh))) == len(frame)
    fake = {"2.7.1": [dict(controller="pd", cost="iste", tuner="pso", percent=None, best_cost=0.5,
                           thesis_j=0.4, thesis_table="2.7.1", best_params={"Kp": 3.0, "Kd": 1.0})],
            "orderings": []}
    rows = study.to_pandas(fake)
    assert rows.loc[0, "gain_Kp"] == 3.0 and rows.loc[0, "disturbance_percent"] == 10.0
