"""Bad input on every subcommand: one line and exit code 2 before anything compiles, never a
traceback. The rollouts, tunings and reports themselves are replaced by a sentinel (reaching
it means the command line was accepted), so thousands of command lines cost seconds."""

import contextlib
import io
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxctrl import cli


class _Accepted(Exception):
    """Raised where a command would start its work: every check has passed."""


def _accept(*args, **kwargs):
    raise _Accepted


@contextlib.contextmanager
def _dry_commands(tmp_path):
    from jaxctrl.thesis import compare, reproduce, study

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli, "_enable_compilation_cache", lambda: None)
        mp.setattr(sys.modules["jaxctrl.simulate"], "_simulate", _accept)
        mp.setattr(sys.modules["jaxctrl.tune.run"], "_start", _accept)
        mp.setattr(compare, "_schedule", _accept)
        mp.setattr(study, "_rows", _accept)
        mp.setattr(sys.modules["jaxctrl.schedule.dataset"], "tune_many", _accept)
        mp.setattr(reproduce, "reproduce", _accept)
        mp.chdir(tmp_path)
        yield


def _run(argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(argv)
        except _Accepted:
            code = 0
    return code, err.getvalue().strip()


BAD = [
    "simulate --dt 10 --t1 1", "simulate --t1 nan", "simulate --t1 inf", "simulate --dt -1",
    "simulate --save-every 0", "simulate --out /dev/null/x", "simulate --out FILE",
    "simulate --gain Kp=nan", "simulate --gain Kp=-5", "simulate --gain Kp=1,2,3,4",
    "simulate --scenario single_link_ch2 --dt 6",
    "tune --budget 0", "tune --population 1", "tune --t1 0", "tune --dt nan", "tune --dt 1 --t1 0.5",
    "tune --bounds Kp=0:10", "tune --bounds Kz=1:10", "tune --bounds junk", "tune --seed -1",
    "tune --checkpoint-every 0", "tune --out /dev/null/x", "tune --out FILE",
    "tune --checkpoint /dev/null/x/ck", "tune --resume", "tune --resume --checkpoint NONE",
    "compare --t1 nan", "compare --dt 0", "compare --dt 100", "compare --substeps 0",
    "compare --controllers ,", "compare --out /dev/null/x",
    "study --budget 14", "study --t1 0", "study --t1 nan", "study --tables foo", "study --out FILE",
    "study --seed -3",
    "schedule --levels 5:1:1", "schedule --levels nan", "schedule --test-levels -1",
    "schedule --population 1", "schedule --n-mfs 1", "schedule --dt 10", "schedule --block-size 0",
    "schedule --resume --out NONE", "schedule --mf foo", "schedule --controller pid",
    "reproduce chapter9", "reproduce --out FILE", "reproduce --update-reproduction /dev/null/x/R.md",
    "--devices 0", "list robots",
]


@pytest.mark.parametrize("line", BAD)
def test_each_malformed_command_line_is_one_line_and_exit_2(line, tmp_path):
    (tmp_path / "FILE").write_text("not a folder")
    argv = [a.replace("FILE", str(tmp_path / "FILE")).replace("NONE", str(tmp_path / "none"))
            for a in line.split()]
    with _dry_commands(tmp_path):
        code, err = _run(argv)
    assert code == 2, (line, err)
    assert len(err.splitlines()) == 1 and err.startswith("jaxctrl: error:"), err


NUMBERS = ["0", "-1", "1", "2", "0.5", "1e-3", "1e-9", "5", "100", "nan", "inf", "-inf", "x", "", "1e400"]
FLAGS = {
    "simulate": {"--scenario": ["two_link_ch3", "single_link_ch2", "nope"],
                 "--controller": ["pid", "pd", "bsmc", "lqr"], "--gain": ["Kp=400", "Kp=nan", "Kq=1", "Kp"],
                 "--gains": ["default", "thesis", "nope"], "--t1": NUMBERS, "--dt": NUMBERS,
                 "--solver": ["rk4", "tsit5", "foo"], "--save-every": NUMBERS},
    "tune": {"--controller": ["pid", "pd", "nope"], "--params": ["Kp,Kd", "Kp", "Kz", ",", ""],
             "--cost": ["iste", "ise", "foo"], "--tuner": ["pso", "ga,gradient", "sa", ""],
             "--budget": NUMBERS, "--population": NUMBERS, "--seed": NUMBERS, "--t1": NUMBERS,
             "--dt": NUMBERS, "--bounds": ["Kp=1:10", "Kp=10:1", "Kp=0:1", "Kp=1", "Kp=1:nan"],
             "--checkpoint-every": NUMBERS, "--checkpoint": ["CK", "/dev/null/x/ck"], "--resume": None},
    "compare": {"--scenario": ["otdirm_ch4", "nope"], "--controllers": ["bsmc", "bsmc,nnbsmc", "lqr", ","],
                "--t1": NUMBERS, "--dt": NUMBERS, "--substeps": NUMBERS},
    "study": {"--tables": ["single_pd_pid", "foo", ""], "--budget": NUMBERS, "--t1": NUMBERS,
              "--seed": NUMBERS},
    "schedule": {"--levels": ["0:11:0.1", "5:1:1", "1,2", "nan", ""], "--test-levels": ["1.75", "-1", "x"],
                 "--models": ["anfis", "mlp", "svm"], "--mf": ["gauss2mf", "all", "foo"],
                 "--budget": NUMBERS, "--population": NUMBERS, "--epochs": NUMBERS, "--n-mfs": NUMBERS,
                 "--t1": NUMBERS, "--dt": NUMBERS, "--block-size": NUMBERS, "--seed": NUMBERS,
                 "--resume": None},
    "reproduce": {"--quick": None, "--update-reproduction": ["R.md", "/dev/null/x/R.md"]},
}
OUTS = ["OUT"] * 6 + ["/dev/null/x", "FILE", "/proc/none/out"]  # mostly good: reach the deep checks


@st.composite
def command_lines(draw):
    command = draw(st.sampled_from(sorted(FLAGS)))
    argv = [command]
    if command == "reproduce":
        argv += draw(st.lists(st.sampled_from(["chapter2", "2.7.1", "nothing", "all"]), max_size=2))
    for flag in draw(st.lists(st.sampled_from(sorted(FLAGS[command])), max_size=4, unique=True)):
        values = FLAGS[command][flag]
        argv += [flag] if values is None else [flag, draw(st.sampled_from(values))]
    argv += ["--out", draw(st.sampled_from(OUTS))]
    return argv


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=command_lines())
def test_any_command_line_exits_0_or_2_with_one_line(argv, tmp_path):
    (tmp_path / "FILE").write_text("not a folder")
    subs = {"OUT": str(tmp_path / "out"), "FILE": str(tmp_path / "FILE"), "CK": str(tmp_path / "ck"),
            "R.md": str(tmp_path / "R.md")}
    argv = [subs.get(a, a) for a in argv]
    with _dry_commands(tmp_path):
        code, err = _run(argv)
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        assert len(err.splitlines()) == 1 and "Traceback" not in err, (argv, err)
