"""`rpl traj ...` from the command line."""

import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nsklab import traj
from nsklab.host.cli import main


def test_rpl_traj_sin(tmp_path, capsys):
    out = tmp_path / "traj.tra"
    assert main(["traj", "sin", "0.8", "0.2", "0.8", "0.2", "-o", str(out)]) == 0
    assert "2499 points" in capsys.readouterr().out
    assert out.read_text() == traj.tra_text(traj.sine(0.8, 0.2, 0.8, 0.2))


def test_rpl_traj_circle(tmp_path):
    out = tmp_path / "c.tra"
    assert main(["traj", "circle", "--r", "0.08", "--xc", "0.45", "--tf", "3", "--elbow", "up", "-o", str(out)]) == 0
    assert traj.read_tra(out).shape == (2501, 6)


def test_rpl_reports_one_line_and_exit_2(tmp_path, capsys):
    assert main(["traj", "circle", "--r", "0.3", "-o", str(tmp_path / "x.tra")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rpl: the circle leaves the workspace at t = ") and err.count("\n") == 1
    assert not (tmp_path / "x.tra").exists()


def test_console_script_help():
    out = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "traj", "circle", "--help"], capture_output=True,
                         text=True)  # fmt: skip
    assert out.returncode == 0 and "--elbow" in out.stdout


@pytest.mark.parametrize("argv", [["traj"], ["traj", "sin", "0.8"], ["bogus"]])
def test_usage_errors(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("rpl: ") and err.count("\n") == 1 and "--help" in err


# -- issue 23, S19: every trajectory argument checked at the boundary, in one line naming it --------

BEYOND = [
    (["sin", "0.8", "1e300", "0.8", "0.2"], "F1 must be 0.01 to 50 Hz, got 1e+300"),
    (["sin", "0.8", "0.2", "0.8", "60"], "F2 must be 0.01 to 50 Hz, got 60.0"),
    (["sin", "1e30", "0.2", "0.8", "0.2"], "A1 must be -3.14159 to 3.14159 rad, got 1e+30"),
    (["sin", "0.8", "20", "3e38", "20"], "A2 must be -3.14159 to 3.14159 rad, got 3e+38"),
    (["circle", "--r", "1e300"], "radius r must be 0 to 10 m, got 1e+300"),
    (["circle", "--xc", "1e300"], "centre xc must be -10 to 10 m, got 1e+300"),
    (["circle", "--tf", "1e300"], "duration tf must be 0 to 3600 s, got 1e+300"),
]


@pytest.mark.parametrize("args, message", BEYOND)
def test_rpl_traj_beyond_the_physical_range_is_one_line_naming_the_argument(tmp_path, args, message):
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "traj", *args, "-o", "x.tra"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr == f"rpl: {message}\n"
    assert list(tmp_path.iterdir()) == []  # nothing written, no internal-error file


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=60, deadline=None)
@given(st.tuples(finite_or_not, finite_or_not, finite_or_not, finite_or_not))
def test_any_sine_arguments_give_finite_rows_or_one_trajectory_error(values):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # an overflow warning is a value that was not checked
            t = traj.sine(*values)
    except traj.TrajectoryError as exc:
        assert "\n" not in str(exc)
        return
    assert np.isfinite(t.q).all() and np.isfinite(t.qd).all() and np.isfinite(t.qdd).all()


@settings(max_examples=60, deadline=None)
@given(st.tuples(finite_or_not, finite_or_not, finite_or_not, finite_or_not))
def test_any_circle_arguments_give_finite_rows_or_one_trajectory_error(values):
    r, xc, yc, tf = values
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            t = traj.circle(r=r, xc=xc, yc=yc, tf=tf)
    except traj.TrajectoryError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 300
        return
    assert np.isfinite(t.q).all() and np.isfinite(t.qd).all() and np.isfinite(t.qdd).all()
