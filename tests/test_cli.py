import json
import subprocess
import sys

import numpy as np
import pytest

from jaxctrl.cli import main


def test_list(capsys):
    assert main(["list", "scenarios"]) == 0
    assert "otdirm_ch4" in capsys.readouterr().out.split()
    assert main(["list", "controllers"]) == 0
    assert "pid" in capsys.readouterr().out.split()


def test_simulate_writes_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["simulate", "--scenario", "two_link_lab", "--controller", "pid", "--gain", "Kp=400,300",
               "--t1", "0.5", "--dt", "1e-3", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "ISTE" in printed and "joint 2" in printed
    data = np.load(out / "trajectory.npz")
    assert data["q"].shape == (501, 2) and data["tau"].shape == (501, 2)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["gains"]["Kp"] == [400.0, 300.0]
    assert len(metrics["metrics"]["ISTE"]) == 2 and metrics["status"] == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t,q1,q2,qd1")
    assert (out / "trajectory.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv,needle", [
    (["simulate", "--scenario", "nope"], "invalid choice"),
    (["simulate", "--controller", "lqr"], "invalid choice"),
    (["simulate", "--gain", "Kp"], "NAME=VALUE"),
    (["simulate", "--gain", "Kp=fast"], "not a number"),
    (["simulate", "--gain", "Kq=1"], "valid parameters"),
    (["simulate", "--t1", "-2"], "--t1"),
    (["simulate", "--dt", "abc"], "invalid float"),
    (["simulate", "--save-every", "7", "--t1", "1"], "'save_every'"),
    (["list", "robots"], "invalid choice"),
])
def test_bad_input_is_one_line_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_console_script_entry_point(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "jaxctrl.cli", "simulate", "--scenario", "nope"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "valid" not in proc.stdout and "invalid choice" in proc.stderr


def test_compare_writes_table_beside_thesis(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(["compare", "--scenario", "otdirm_ch4", "--controllers", "bsmc,nnaobsmc",
               "--t1", "0.05", "--dt", "1e-4", "--substeps", "2", "--out", str(out)])
    assert rc == 0
    table = (out / "compare.md").read_text()
    assert "CRLSMC (published)" in table and "4.8.3" in table and "MSE(q_d - q_hat)" in table
    data = json.loads((out / "compare.json").read_text())
    thesis = data["controllers"]["nnaobsmc"]["thesis"]
    assert thesis["tv"]["values"] == [1.775, 3.5407, 5.1339]  # Table 4.8.3
    assert (out / "torque_boxplot.png").stat().st_size > 5000
    assert main(["compare", "--controllers", "bsmc,lqr"]) == 2
    assert main(["compare", "--substeps", "0", "--t1", "0.01"]) == 2


def test_simulate_an_observer_controller_records_its_gains(tmp_path):
    out = tmp_path / "nn"
    assert main(["simulate", "--scenario", "otdirm_ch4", "--controller", "nnaobsmc", "--gain", "K_w=300",
                 "--t1", "0.02", "--out", str(out)]) == 0
    info = json.loads((out / "metrics.json").read_text())
    assert info["gains"]["K_w"] == [300.0] * 3 and info["gains"]["Lambda1"] == [200.0] * 3
    assert "output_q_hat" in np.load(out / "trajectory.npz").files


def test_version_in_one_place(capsys):
    import tomllib
    from pathlib import Path

    import jaxctrl

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"jaxctrl {jaxctrl.__version__}"
    root = Path(__file__).resolve().parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())
    assert project["project"]["dynamic"] == ["version"] and "version" not in project["project"]
    cff = (root / "CITATION.cff").read_text()
    assert f'version: "{jaxctrl.__version__}"' in cff


def test_simulate_reports_step_info_for_a_step_reference(tmp_path, capsys):
    out = tmp_path / "step"
    assert main(["simulate", "--scenario", "single_link_ch2", "--controller", "pd", "--t1", "1",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "step_info" in printed and "SettlingTime" in printed
    info = json.loads((out / "metrics.json").read_text())["step_info"]
    data = np.load(out / "trajectory.npz")
    from jaxctrl import metrics
    from jaxctrl.step_info import KEYS

    again = metrics.step_info(data["ts"], data["q"], y_final=[1.0])  # starts at rest from 0
    assert tuple(info) == KEYS
    for key, values in info.items():
        np.testing.assert_allclose(values, np.asarray(again[key]), rtol=1e-12, err_msg=key)
    assert 0 < info["RiseTime"][0] < info["SettlingTime"][0] < 1
