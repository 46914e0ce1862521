"""`rpl traj ...` from the command line."""

import subprocess
import sys

import pytest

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
