"""Dependable at the edges: the PNG files of rpl plot, rpl report, sweeps and
identification are written atomically (rendered in memory, a temporary file
in the same folder, fsync, rename): a render or a write that fails midway
leaves the earlier PNG whole and no temporary file, and is one line with the
README's exit status (a read-only folder 2, a full disk 5)."""

import errno
import os

import matplotlib.figure
import pytest

from nsklab.host.cli import main
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab.pc import run_in_workdir
from nsklab.traj.atomic import check_writable, write_figure
from tests.host.cli_helpers import one_line, read_only

EXIT_REFUSED, EXIT_IO = 2, 5


@pytest.fixture
def plotted(tmp_path):
    """An upload and its figures in fig/, from a first rpl plot."""
    run_in_workdir(tmp_path, ExperimentSpec(controller="ACD", amp=0.3, freq=1.0, cycles=1, save_mode=5))
    assert main(["plot", str(tmp_path / "aaact.c"), "--out", str(tmp_path / "fig")]) == 0
    figures = {p.name: p.read_bytes() for p in (tmp_path / "fig").iterdir()}
    assert figures and all(name.endswith(".png") for name in figures)
    return tmp_path, figures


def test_a_render_failing_midway_leaves_the_earlier_pngs_whole(plotted, monkeypatch, capsys):
    folder, figures = plotted
    real = matplotlib.figure.Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        real(self, fname, *args, **kwargs)  # half of what it writes, then the failure
        if hasattr(fname, "truncate"):
            fname.truncate(fname.tell() // 2)
        else:  # written in place: a half file where the PNG was
            os.truncate(fname, os.path.getsize(fname) // 2)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    capsys.readouterr()
    assert main(["plot", str(folder / "aaact.c"), "--out", str(folder / "fig")]) == EXIT_IO
    assert "could not write or read a file" in one_line(capsys.readouterr().err)
    assert {p.name: p.read_bytes() for p in (folder / "fig").iterdir()} == figures  # whole, and no temporary file


def test_a_full_disk_at_the_write_leaves_the_earlier_png_and_no_temporary_file(plotted, monkeypatch, capsys):
    folder, figures = plotted
    fig_folder = os.fspath(folder / "fig")
    real = os.fsync

    def fsync(fd):
        if os.readlink(f"/proc/self/fd/{fd}").startswith(fig_folder):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    capsys.readouterr()
    assert main(["plot", str(folder / "aaact.c"), "--out", fig_folder]) == EXIT_IO
    line = one_line(capsys.readouterr().err)
    assert ".png: cannot be written: the disk is full" in line
    assert {p.name: p.read_bytes() for p in (folder / "fig").iterdir()} == figures


def test_plot_into_a_read_only_folder_is_one_line_exit_2_and_keeps_the_pngs(plotted, monkeypatch, capsys):
    folder, figures = plotted
    read_only(monkeypatch, folder / "fig")
    capsys.readouterr()
    assert main(["plot", str(folder / "aaact.c"), "--out", str(folder / "fig")]) == EXIT_REFUSED
    assert "cannot be written: the folder is read-only" in one_line(capsys.readouterr().err)
    assert {p.name: p.read_bytes() for p in (folder / "fig").iterdir()} == figures


def test_report_refuses_a_read_only_folder_before_its_runs(tmp_path, monkeypatch, capsys):
    from nsklab.host.analysis import report

    (tmp_path / "report").mkdir()
    read_only(monkeypatch, tmp_path / "report")
    ran = []
    monkeypatch.setattr(report, "_runs", lambda *a: ran.append(a) or {})
    assert main(["report", "--out", str(tmp_path / "report"), "--cycles", "1"]) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert f"{tmp_path / 'report'}: cannot be written: the folder is read-only" in line
    assert ran == [] and os.listdir(tmp_path / "report") == []


def test_write_figure_and_check_writable_leave_nothing_behind(tmp_path):
    fig = matplotlib.figure.Figure()
    fig.add_subplot().plot([0, 1], [1, 0])
    write_figure(tmp_path / "a.png", fig, dpi=50)
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    check_writable(tmp_path)
    assert os.listdir(tmp_path) == ["a.png"]
