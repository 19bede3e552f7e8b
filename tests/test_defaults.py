"""Defaults that work: every registered controller tracks, with its default gains, on the thesis
scenarios it is used in (the printed 10 % disturbance included); the printed gains stay one
option away (`gains="thesis"`, `--gains thesis`) and the tuned ones say how they were found."""

import json

import numpy as np
import pytest

import jaxctrl
from jaxctrl import controllers
from jaxctrl.cli import main
from jaxctrl.controllers import _tuned
from jaxctrl.thesis import defaults as thesis_defaults

TRACKS = thesis_defaults.TRACKS  # rad: tail RMS error per joint over the last 20 % of 5 s
# the scheduled PIDSMCB laws keep Table 3.4.5 / 3.5.4's printed PID gains (their data sets'):
# only K_w and phi are scheduled, and they leave a few centiradians
SCHEDULED_TRACKS = 5e-2


def _tail_rms(scenario_name, name, **kwargs):
    scn = jaxctrl.scenarios.make(scenario_name)
    traj = jaxctrl.simulate(scn, controllers.make(name, scn.plant, **kwargs), save_every=10)
    assert int(traj.status) == 0, (name, scenario_name)
    e = np.asarray(traj.error)
    return float(np.sqrt(np.mean(e[int(0.8 * len(e)):] ** 2, axis=0)).max())


def _bound(name):
    return SCHEDULED_TRACKS if name.endswith("apidsmcb") else TRACKS


def _used_in(scenario_name):
    return [c for c in controllers.names() if scenario_name in controllers.thesis_scenarios(c)]


# the OTDIRM scenarios (1e-4 s steps) are covered at 3 s by test_smc_family and
# test_neural_observer, and at the full 5 s by the slow test below
@pytest.mark.parametrize("scenario_name", ["single_link_ch2", "two_link_ch3", "three_link_ch3",
                                           "two_link_lab"])
def test_defaults_track_on_thesis_scenarios(scenario_name):
    names = _used_in(scenario_name)
    assert names
    failing = {n: tail for n in names if (tail := _tail_rms(scenario_name, n)) >= _bound(n)}
    assert not failing, failing


@pytest.mark.slow
@pytest.mark.parametrize("scenario_name", ["otdirm_ch4_smc", "otdirm_ch4", "otdirm_ch5"])
def test_defaults_track_on_otdirm_scenarios(scenario_name):
    failing = {n: tail for n in _used_in(scenario_name)
               if (tail := _tail_rms(scenario_name, n)) >= _bound(n)}
    assert not failing, failing


def test_every_controller_has_thesis_scenarios_that_exist():
    for name in controllers.names():
        for scn in controllers.thesis_scenarios(name):
            assert scn in jaxctrl.scenarios.names()
    assert controllers.thesis_scenarios("zero") == ()


def test_printed_gains_one_option_away_and_tuned_ones_documented():
    arm = jaxctrl.plants.make("two_link")
    printed = controllers.defaults("pidsmcb", arm, "thesis")
    assert printed["K_w"] == 992.9 and printed["Kp"] == [734.5, 747.2]  # Table 3.4.5, 10 %
    assert float(controllers.make("pidsmcb", arm, gains="thesis").K_w[0]) == 992.9
    record = controllers.tuned_gains("pidsmcb", arm)
    assert record["scenario"] == "two_link_ch3"
    assert record["command"].startswith("jaxctrl tune ") and "--gains thesis" in record["command"]
    assert controllers.defaults("pidsmcb", arm) == {**printed, **record["gains"]}
    # every shipped record: the printed gains do not track there, the tuned ones do
    for name, by_plant in _tuned.load().items():
        for plant, rec in by_plant.items():
            assert max(rec["printed_tail_rms"]) >= TRACKS > max(rec["tail_rms"]), (name, plant)
            assert rec["tracks"] and rec["resolved"]  # the same loop at dt / 10
            assert rec["peak_torque"] <= thesis_defaults.RESOLVED * rec["peak_torque_dt_over_10"]
    # where the printed gains track, they are the default
    otdirm = jaxctrl.plants.make("otdirm")
    assert controllers.tuned_gains("bsmc", otdirm) is None
    assert controllers.defaults("bsmc", otdirm) == controllers.defaults("bsmc", otdirm, "thesis")
    assert controllers.defaults("pid", arm, "generic") == dict(Kp=300.0, Ki=1000.0, Kd=30.0)


def test_gain_set_errors_name_the_parameter():
    arm = jaxctrl.plants.make("two_link")
    with pytest.raises(ValueError, match="'gains' must be one of"):
        controllers.make("pid", arm, gains="printed")
    with pytest.raises(ValueError, match="prints no gains for plant 'two_link'"):
        controllers.make("pd", arm, gains="thesis")


def test_recorded_command_reproduces_the_shipped_gains(tmp_path):
    """The shipped PD gains on the single link come back from their recorded command."""
    rec = controllers.tuned_gains("pd", jaxctrl.plants.make("single_link_flexible"))
    argv = rec["command"].split()[1:]
    argv[-1] = str(tmp_path)
    assert main(argv) == 0
    result = json.loads((tmp_path / "result.json").read_text())["pso"]
    np.testing.assert_allclose(result["best_cost"], rec["best_cost"], rtol=1e-6)
    for k, v in rec["gains"].items():
        np.testing.assert_allclose(result["best_params"][k], v, rtol=1e-6)


def test_cli_gains_thesis(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", "two_link_ch3", "--controller", "pidsmcb", "--t1", "0.5",
                 "--gains", "thesis", "--out", str(out)]) == 0
    info = json.loads((out / "metrics.json").read_text())
    assert info["gains"]["K_w"] == [992.9, 992.9]
    assert main(["simulate", "--controller", "pd", "--gains", "thesis", "--out", str(out)]) == 2
    assert "prints no gains" in capsys.readouterr().err


def test_shipped_records_hold_their_stated_torque_limit_and_name_their_box_corners():
    for name, by_plant in _tuned.load().items():
        for plant, rec in by_plant.items():
            argv = rec["command"].split()
            bounds = argv[argv.index("--bounds") + 1]
            assert rec["box_corners"] == thesis_defaults.box_corners(rec["gains"], bounds), (name, plant)
            limit = thesis_defaults.TORQUE_LIMITS.get(rec["scenario"])
            assert rec["torque_limit"] == (None if limit is None else list(limit))
            if limit is None:
                continue
            within = all(p <= lim for p, lim in zip(rec["peak_torque_per_joint"], limit))
            assert rec["within_torque_limit"] == within, (name, plant)
            # the set-up's torque limit holds, or the record says why no law of its box does
            assert within or "does not track" in rec.get("torque_limit_note", ""), (name, plant)
            # and how the law does with its actuators saturating at the limit
            assert within == ("when_saturated" not in rec), (name, plant)


def test_the_3dof_sliding_defaults_track_with_their_actuators_saturated():
    """Their peak exceeds the limit only in the first 0.19 s (the reference starts moving, the
    arm at rest): clipped at the limit, they still track, as the records say."""
    rec = _tuned.load()["smc"]["three_link_planar"]
    again = thesis_defaults.saturated_tracking("three_link_ch3", "smc", **rec["gains"])
    np.testing.assert_allclose(again["tail_rms"], rec["when_saturated"]["tail_rms"], rtol=1e-6)
    assert again["tracks"] and 0.0 < again["last_at_limit_s"] < 0.5
    assert rec["when_saturated"] == _tuned.load()["smcb"]["three_link_planar"]["when_saturated"]


def test_box_corners_name_the_gains_on_a_bound():
    corners = thesis_defaults.box_corners({"Kp": 1e5, "Ki": 0.0, "Kd": 50.0}, "Kp=1:1e5,Ki=0:1e5,Kd=1:1e4")
    assert corners == ["Kp=hi", "Ki=lo"]
    assert thesis_defaults.box_corners({"lam": 990.0}, "lam=0.1:1000") == []


def test_the_implied_torque_limits_follow_from_the_reference_torque():
    # twice the torque of exact tracking plus the disturbance, rounded up (defaults docstring)
    for scenario, extra, step in (("three_link_ch3", 800.0, 1000.0), ("otdirm_ch5", np.array([5.0, 0.5, 0.5]), 10.0)):
        need = 2.0 * thesis_defaults.reference_torque(scenario) + extra
        limit = np.asarray(thesis_defaults.TORQUE_LIMITS[scenario])
        assert np.all(limit >= need) and np.all(limit < need + step), (scenario, need, limit)
    assert thesis_defaults.TORQUE_LIMITS["two_link_ch3"] == (8000.0, 8000.0)  # §3.4, as stated
