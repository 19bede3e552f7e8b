"""`jaxctrl tune`'s engineer-facing results: constraints, the step check, the front, robustness."""

import csv
import json

import numpy as np
import pytest

from jaxctrl import cli

BASE = ["tune", "--controller", "pid", "--params", "Kp,Kd", "--t1", "1.5", "--no-progress"]


def _main(argv, monkeypatch):
    monkeypatch.setattr(cli, "_enable_compilation_cache", lambda: None)
    return cli.main(argv)


@pytest.mark.parametrize("args, message", [
    (["--max-torque", "300"], "300 N m on joint 0 is below the 800 N m step disturbance"),
    (["--max-torque", "-5"], "--max-torque must be positive"),
    (["--max-torque-rate", "0"], "--max-torque-rate must be positive"),
    (["--saturate"], "--saturate needs --max-torque"),
    (["--saturate", "--max-torque", "900,900,900"], "expected 1 or 2 values"),
    (["--constraint", "max_force=3"], "--constraint expects max_error=E[@T]"),
    (["--cost", "iste,iste"], "names a cost twice"),
    (["--cost", "iste,jerk"], "valid costs are"),
    (["--aggregate", "cvar:2"], "cvar:A with 0 < A < 1"),
    (["--uncertainty", "1.5"], "--uncertainty must be in [0, 1)"),
    (["--disturbance-levels", "5,x"], "--disturbance-levels expects"),
    (["--step-tolerance", "0"], "--step-tolerance must be > 0"),
])
def test_bad_limits_and_costs_are_one_line_errors_before_the_run(args, message, tmp_path,
                                                                 monkeypatch, capsys):
    assert _main([*BASE, *args, "--out", str(tmp_path / "o")], monkeypatch) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "o").exists()


def test_a_constrained_robust_tuning_writes_its_checks(tmp_path, monkeypatch, capsys):
    out = tmp_path / "o"
    argv = [*BASE, "--tuner", "pso", "--budget", "40", "--population", "8", "--max-torque",
            "1200", "--uncertainty", "0.1", "--n-uncertain", "2", "--out", str(out)]
    assert _main(argv, monkeypatch) == 0
    result = json.loads((out / "result.json").read_text())["pso"]
    check = result["step_check"]
    assert check["dt"] == [1e-3, 5e-4, 1e-4] and isinstance(check["resolved"], bool)
    assert set(check["relative_change"]) == {"cost", "peak_torque", "tail_error"}
    assert result["constraints"]["max_torque"]["holds"]
    assert max(result["constraints"]["max_torque"]["value"]) <= 1200.0
    assert max(result["peak_torque"]) <= 1200.0 and result["tracks"]
    robust = json.loads((out / "robustness.json").read_text())
    held = robust["tuners"]["pso"]["held_out_costs"]
    assert len(held) == 2 and all(np.isfinite(held)) and robust["held_out_seed"] == 10_000
    assert (out / "robustness.png").stat().st_size > 5_000
    assert "resolved" in capsys.readouterr().out


def test_a_front_command_writes_the_non_dominated_points(tmp_path, monkeypatch):
    out = tmp_path / "f"
    argv = [*BASE, "--cost", "iste,tv", "--budget", "24", "--population", "8", "--weights", "4",
            "--no-resolve-steps", "--bounds", "Kp=100:1e5,Kd=10:1e3", "--out", str(out)]
    assert _main(argv, monkeypatch) == 0
    front = json.loads((out / "front.json").read_text())
    with open(out / "front.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["iste", "tv", "Kp", "Kd"]
    assert len(rows) == len(front["points"]) >= 2
    costs = np.array([[float(r["iste"]), float(r["tv"])] for r in rows])
    for i, c in enumerate(costs):
        others = np.delete(costs, i, axis=0)
        assert not np.any(np.all(others <= c, axis=1) & np.any(others < c, axis=1))
    assert {"default", "thesis (printed)"} <= set(front["marked"])
    assert (out / "front.png").stat().st_size > 10_000
