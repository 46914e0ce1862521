"""The third hostile probe of issue 23 (notes/probe3.md): its lesser
findings, each as the user meets it (the CLI in process or through a
subprocess, the shell's procedures on a LabPC)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from nsklab.host.cli import main
from nsklab.host.core.runner import RPLError
from nsklab.host.lab.pc import LabPC, init_workdir
from tests.host.cli_helpers import one_line

EXIT_REFUSED = 2


def cut_traj(folder, rows: int, keep_note: bool = True):
    lines = (folder / "traj.tra").read_text().splitlines()
    (folder / "traj.tra").write_text("\n".join(lines[:rows]) + "\n")
    if not keep_note:
        (folder / "traj.tra.json").unlink()


# -- L1, L12: a traj.tra of fewer rows than the cycle's points ---------------------------------------


@pytest.mark.parametrize("keep_note, source", [(True, "traj.tra.json"), (False, "nPts + nStayPts")])
def test_a_run_of_a_traj_tra_shorter_than_its_cycle_is_refused(tmp_path, capsys, keep_note, source):
    init_workdir(tmp_path)
    cut_traj(tmp_path, 10, keep_note)
    argv = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--traj", "traj.tra", "--no-upload"]
    assert main(argv) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert "traj.tra: 10 rows" in line and source in line and "--points" in line


def test_a_short_traj_tra_runs_with_the_points_it_holds(tmp_path, capsys):
    init_workdir(tmp_path)
    cut_traj(tmp_path, 10)
    argv = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--traj", "traj.tra", "--points", "10", "--no-upload"]
    assert main(argv) == 0
    assert main([*argv[:-2], "11", "--no-upload"]) == EXIT_REFUSED
    assert "10 rows, but a cycle is 11 points (--points)" in one_line(capsys.readouterr().err)


def test_the_shell_refuses_to_load_a_traj_tra_shorter_than_its_cycle(tmp_path):
    init_workdir(tmp_path)
    cut_traj(tmp_path, 10)
    session = LabPC(tmp_path, speed=None)
    with pytest.raises(RPLError, match="traj.tra: 10 rows, but a cycle is 2499 points"):
        session.runner.run(session.read_traj_from_file("traj.tra"), "load")
    session.runner.run(session.read_traj_from_file("traj.tra", points=10), "load")
    assert session.points == 10


# -- L8, L10: aaa.c's save mode, controller and saveto, checked when test() reads it -------------------


@pytest.mark.parametrize("line, said", [
    ("0.8 0.2 0.8 0.2 2 20 aaact.c", "aaa.c:1: save = 20 is no save mode of the firmware (0-19)"),
    ("0.8 0.2 0.8 0.2 2 5.5 aaact.c", "aaa.c:1: save = 5.5 is no save mode"),
    ("0.8 0.2 0.8 0.2 42 5 aaact.c", "aaa.c:1: ctr = 42 is no control law of the firmware (PD 10,"),
    ("0.8 0.2 0.8 0.2\n2.5 5 aaact.c", "aaa.c:2: ctr = 2.5 is no control law"),
    ("0.8 0.2 0.8 0.2 2 5 c:\\robot\\zhu\\", "aaa.c:1: saveto c:\\robot\\zhu\\ names a folder, not a file"),
])  # fmt: skip
def test_aaa_c_gives_a_save_mode_a_law_and_a_file(tmp_path, line, said):
    from nsklab.host.lab import files as labfiles

    with pytest.raises(labfiles.LabFileError, match="^" + re.escape(said)):
        labfiles.parse_experiment(line + "\n")
    init_workdir(tmp_path)
    (tmp_path / "aaa.c").write_text(line + "\n")
    session = LabPC(tmp_path, speed=None)
    with pytest.raises(RPLError, match=re.escape(said)):
        session.runner.run(session.read_data_from_file(), "exp")
    assert session.fw["VF_csaveflag1"] != 20.0


# -- L13, L15: every output of identify and report checked before the work ------------------------


def never(*args, **kwargs):
    raise AssertionError("the work ran before its outputs were checked")


@pytest.mark.parametrize("argv, taken, said", [
    (["identify", "thesis", "--link", "1"], "out", "out: exists and is not a folder"),
    (["identify", "thesis", "--link", "2"], "out/identify_link2.png", "identify_link2.png: is a folder"),
    (["identify", "oneshot", "--link", "1"], "out/oneshot_link1.png", "oneshot_link1.png: is a FIFO"),
    (["report", "--cycles", "1"], "out/norms_sin.png", "norms_sin.png: is a FIFO"),
    (["report", "--cycles", "1"], "out/payload_circle.png", "payload_circle.png: is a folder"),
])  # fmt: skip
def test_identify_and_report_refuse_a_taken_output_before_the_work(tmp_path, capsys, monkeypatch, argv, taken, said):
    import os

    from nsklab.host.analysis import report
    from nsklab.host.identify import report as identify_report

    monkeypatch.setattr(report, "_runs", never)
    monkeypatch.setattr(identify_report, "identify", never)
    monkeypatch.setattr(identify_report, "identify_oneshot", never)
    monkeypatch.chdir(tmp_path)
    path = tmp_path / taken
    if taken == "out":
        path.write_text("a file, not a folder\n")
    else:
        path.parent.mkdir()
        path.mkdir() if said.endswith("a folder") else os.mkfifo(path)
    assert main([*argv, "--out", "out"]) == EXIT_REFUSED
    assert said in one_line(capsys.readouterr().err)


# -- L17: Ctrl-C during a recorded script keeps the recording so far, and says so ------------------------


def test_ctrl_c_in_a_recorded_script_keeps_the_recording(tmp_path, capsys, monkeypatch):
    from nsklab.firmware import Firmware
    from nsklab.host.shell import headless
    from nsklab.host.shell.script import read_script

    def ctrl_c(session, name, say):
        raise KeyboardInterrupt

    init_workdir(tmp_path)
    (tmp_path / "long.rpl").write_text("type home\nwait 5 s\nkey F12\nwait 100000000 ticks\n")
    monkeypatch.setattr(headless, "press_key", ctrl_c)  # the Ctrl-C comes at F12
    argv = ["shell", "--workdir", str(tmp_path), "--script", str(tmp_path / "long.rpl"), "--record",
            str(tmp_path / "r.rpl")]  # fmt: skip
    assert main(argv) == 130
    captured = capsys.readouterr()
    assert "interrupted" in one_line(captured.err)
    assert "the session up to it is recorded in" in captured.out
    text = (tmp_path / "r.rpl").read_text()
    assert "# interrupted (Ctrl-C) at tick" in text and "type home\nwait 2500 ticks\nkey F12\n" in text
    assert len(read_script(tmp_path / "r.rpl", Firmware())) == 3


# -- L18: a value that starts with '-' is the option's value, refused in its own words -------------------


@pytest.mark.parametrize("argv, said", [
    (["run", "--amp", "-inf", "--no-upload"], "amp takes a finite number, got -inf"),
    (["run", "--speed", "-max"], "speed must be a number (times real time) or 'max': '-max'"),
    (["run", "--cycles", "-1E5"], "cycles must be 1 to 16777216, got -100000"),
    (["traj", "sin", "-0.5", "1", "-1e400", "1", "-o", "x.tra"], "argument A2: -1e400 is beyond a double's range"),
])  # fmt: skip
def test_a_value_starting_with_a_minus_is_the_options_value(tmp_path, capsys, monkeypatch, argv, said):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert said in line and "expected one argument" not in line and "required" not in line


def test_a_negative_number_in_exponent_form_is_taken(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["traj", "sin", "-0.5", "1", "-1e-1", "1", "-o", "x.tra"]) == 0
    assert (tmp_path / "x.tra").read_text().splitlines()[1].split()[1].startswith("-")


# -- L2, L9, L11, L14, L16: replay, plot and diff of an upload set, each file judged by its own name -----


@pytest.fixture(scope="module")
def upload_set(tmp_path_factory):
    folder = tmp_path_factory.mktemp("upload")
    init_workdir(folder)
    assert main(["run", "--workdir", str(folder), "--cycles", "1", "--freq", "1", "--amp", "0.3"]) == 0
    return folder


def copy_of(upload_set, tmp_path):
    import shutil

    for name in ("aaact.c", "aaact.c.json", "aaact.c.rec.npz", "aaaref.c"):
        shutil.copy(upload_set / name, tmp_path / name)
    return tmp_path / "aaact.c"


@pytest.mark.parametrize("kind, said", [("folder", "is a folder"), ("fifo", "is a FIFO"),
                                        ("device", "is a character device")])  # fmt: skip
@pytest.mark.parametrize("extra", [[], ["--play"], ["--lab"]])
def test_replay_names_the_log_itself_when_it_is_no_file(tmp_path, capsys, kind, said, extra):
    import os

    log = tmp_path / "x.c"
    if kind == "folder":
        log.mkdir()
    elif kind == "fifo":
        os.mkfifo(log)
    else:
        log.symlink_to("/dev/zero")
    assert main(["replay", str(log), *extra]) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert f"x.c: {said}" in line and "sidecar" not in line


def test_a_record_whose_member_is_no_array_is_said_so(upload_set, tmp_path, capsys):
    import hashlib
    import json
    import zipfile

    log = copy_of(upload_set, tmp_path)
    with zipfile.ZipFile(tmp_path / "aaact.c.rec.npz", "w") as z:
        z.writestr("snapshot.npy", b"x")
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    sidecar["record_sha256"] = hashlib.sha256((tmp_path / "aaact.c.rec.npz").read_bytes()).hexdigest()
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    assert main(["replay", str(log)]) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert "'snapshot' is no array" in line and "EOF" not in line and "magic" not in line


def test_plot_names_a_sidecar_it_cannot_read(upload_set, tmp_path, capsys):
    log = copy_of(upload_set, tmp_path)
    (tmp_path / "aaact.c.json").unlink()
    (tmp_path / "aaact.c.json").symlink_to(upload_set / "aaact.c.json")
    assert main(["plot", str(log)]) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert "aaact.c.json: leads outside" in line and "no sidecar" not in line


@pytest.mark.parametrize("mode, said", [("99", "--save-mode 99: no such save mode (0-19)"),
                                        ("5", "--save-mode belongs to logs without a record")])  # fmt: skip
def test_diff_of_two_uploads_refuses_a_save_mode_it_would_ignore(upload_set, capsys, mode, said):
    log = str(upload_set / "aaact.c")
    assert main(["diff", log, log, "--save-mode", mode]) == EXIT_REFUSED
    assert said in one_line(capsys.readouterr().err)


def test_a_sidecar_that_lists_no_sha256_of_its_table_is_a_mixed_set(upload_set, tmp_path, capsys):
    import json

    log = copy_of(upload_set, tmp_path)
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    del sidecar["sha256"]["aaaref.c"]
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    assert main(["replay", str(log)]) == 1
    assert "lists no sha256 of aaaref.c" in capsys.readouterr().out


# -- probe 4, D1: an empty upload (test() without F12) over an emulator set keeps that set whole -----------


def test_an_empty_upload_over_an_earlier_set_moves_the_whole_set(tmp_path, capsys):
    init_workdir(tmp_path)
    assert main(["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--amp", "0.3"]) == 0
    first = {n: (tmp_path / n).read_bytes() for n in ("aaact.c", "aaact.c.json", "aaact.c.rec.npz", "aaaref.c")}
    (tmp_path / "s.rpl").write_text("wait until idle\n")
    assert main(["shell", "--workdir", str(tmp_path), "--script", str(tmp_path / "s.rpl")]) == 0
    assert "nothing was saved (no F12)" in capsys.readouterr().out
    kept = {n: (tmp_path / n.replace("aaact.c", "aaact.c.1").replace("aaaref.c", "aaaref.c.1")).read_bytes()
            for n in first}  # fmt: skip
    assert kept == first
    assert (tmp_path / "aaact.c").read_text() == "" and not (tmp_path / "aaact.c.json").exists()
    assert not (tmp_path / "aaact.c.rec.npz").exists()
    assert main(["replay", str(tmp_path / "aaact.c.1")]) == 0


# -- probe 4, T1: a record of a long session is replayed a block of ticks at a time ------------------------


def test_a_long_record_is_replayed_without_one_python_list_of_it(monkeypatch):
    """A shell upload's record covers the session from its start (10^7
    ticks after minutes at --speed max): made one list of Python ints, it
    was 3 GB (MemoryError). A block at a time, the same ticks, bounded."""
    import tracemalloc

    import numpy as np

    from nsklab.firmware import Firmware
    from nsklab.host.core import recording

    ticks = 3 * recording.REPLAY_CHUNK + 5
    positions = np.zeros((ticks, 2), np.int32)
    positions[:, 0] = np.arange(ticks) % 7
    schedule = recording.InputSchedule([(ticks - 1, "VF_kp1", 5.0, "host")], [])
    tracemalloc.start()
    fw = recording.replay_inputs(Firmware(), positions, schedule)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    whole_list = ticks * (56 + 2 * 8)  # a list a tick (its two small ints cached): what one tolist() holds
    assert peak < whole_list / 2, peak
    assert fw["VF_kp1"] == 5.0  # the input of the last tick was applied: every tick ran


# -- probe 4, T2: a sidecar's save mode and points are checked where it is read, for every reader ----------


@pytest.mark.parametrize("key, value, said", [("save_mode", 99, "save mode 99 is unknown (0-19)"),
                                              ("save_mode", -1, "save mode -1 is unknown"),
                                              ("points", 10**9, "points 1000000000 is beyond")])  # fmt: skip
@pytest.mark.parametrize("command", [["replay"], ["diff"], ["plot"], ["replay", "--play"]])
def test_a_sidecar_with_an_unknown_save_mode_is_one_line_everywhere(upload_set, tmp_path, capsys, key, value,
                                                                     said, command):  # fmt: skip
    import json

    log = copy_of(upload_set, tmp_path)
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    sidecar[key] = value
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    argv = [*command, str(log), *([str(log)] if command == ["diff"] else [])]
    assert main(argv) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert f"aaact.c.json: the sidecar's {said}" in line or f"aaact.c.json: {said}" in line


# -- probe 4, H1: rpl diff of two records ticks their firmwares only up to the first tick their data differ --


def test_diff_of_records_with_the_same_data_compares_no_tick_word_by_word(upload_set, tmp_path, monkeypatch):
    """One firmware from one snapshot on the same inputs and counts is in one
    state: a diff of 1.5e7 identical ticks took minutes word by word."""
    from nsklab.host.analysis import logdiff

    calls = {"words": 0}
    real = logdiff._first_word

    def counted(wa, wb):
        calls["words"] += 1
        return real(wa, wb)

    monkeypatch.setattr(logdiff, "_first_word", counted)
    log = copy_of(upload_set, tmp_path)
    report = logdiff.diff_logs(log, upload_set / "aaact.c")
    assert not report.differs and report.first is None
    assert calls["words"] == 1  # the initial state only


def test_diff_of_records_finds_the_same_first_tick_from_where_their_data_differ(tmp_path):
    from nsklab.host.analysis import logdiff

    init_workdir(tmp_path)
    base = ["run", "--workdir", str(tmp_path), "--cycles", "2", "--freq", "1", "--amp", "0.3"]
    assert main([*base, "--out", "a.c"]) == 0
    assert main([*base, "--out", "b.c", "--fault", "resolver1:bias=20@1.2"]) == 0
    first = logdiff.diff_logs(tmp_path / "a.c", tmp_path / "b.c").first
    slow = logdiff._tick_divergence  # the word-by-word path, as when the implementations differ
    ra, rb = (logdiff._record_of(tmp_path / n, [], n)[1] for n in ("a.c", "b.c"))
    assert first is not None and (first.column, first.stage) == ("pos1", "sensor stage")
    assert slow(ra, rb, "c", "reference")[0].tick == first.tick


# -- probe 4, T3: Ctrl-C while rpl imports its modules or builds its parser is one line, exit 130 ----------


def test_ctrl_c_during_the_imports_is_one_line(monkeypatch, capsys):
    import sys

    from nsklab.host import entry

    class Interrupting:
        def find_spec(self, name, path=None, target=None):
            if name == "nsklab.host.cli":
                raise KeyboardInterrupt
            return None

    monkeypatch.delitem(sys.modules, "nsklab.host.cli")
    monkeypatch.setattr(sys, "meta_path", [Interrupting(), *sys.meta_path])
    assert entry.main(["init", "x"]) == 130
    assert capsys.readouterr().err == "rpl: interrupted\n"


def test_ctrl_c_while_the_parser_is_built_is_one_line(monkeypatch, capsys):
    from nsklab.host import cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["init", "x"]) == 130
    assert capsys.readouterr().err == "rpl: interrupted\n"


def test_the_console_script_is_the_guarded_entry():
    from importlib import metadata

    (script,) = [e for e in metadata.entry_points(group="console_scripts") if e.name == "nsklab-rpl"]
    assert script.value == "nsklab.host.entry:main"
    launcher = Path(sys.executable).with_name("rpl")  # host/launcher/rpl, installed beside it
    assert launcher.read_text().startswith("#!/bin/sh") and "nsklab-rpl" in launcher.read_text()


@pytest.mark.skipif(subprocess.run(["env", "--block-signal=INT", "true"], capture_output=True).returncode != 0,
                    reason="needs GNU env --block-signal (coreutils 8.31)")  # fmt: skip
def test_ctrl_c_in_the_interpreters_own_start_is_one_line(tmp_path):
    """Before the launcher, a SIGINT 0.015-0.09 s after the start landed in
    Python's site module or the console script's import line: "Fatal Python
    error: init_import_site" or a traceback, exit 1.  Now it waits, blocked,
    for the entry's guard (or, in the launcher's first millisecond, ends the
    shell script, which had run nothing).  Final probe: a SIGINT the
    launcher trapped while in its exec was lost and the whole run went on
    (exit 0, its upload written); the launcher traps nothing now."""
    import signal
    import time

    launcher = Path(sys.executable).with_name("rpl")
    outcomes = []
    for delay_ms in [*range(0, 100, 4), *[d / 2 for d in range(12)] * 2]:  # and the launcher's first 6 ms
        child = subprocess.Popen([str(launcher), "run", "--cycles", "1"], cwd=tmp_path, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)  # fmt: skip
        time.sleep(delay_ms / 1000)
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=120)
        outcomes.append((delay_ms, child.returncode, err))
    for delay_ms, status, err in outcomes:
        assert "Traceback" not in err and "Fatal Python error" not in err, (delay_ms, err)
        assert (status, err) in ((130, "rpl: interrupted\n"), (-signal.SIGINT, "")), (delay_ms, status, err)
    assert not (tmp_path / "aaact.c").exists()


# -- probe 4, D2: rpl traj -o never writes over a lab input or a member of an upload set ---------------------


@pytest.mark.parametrize("name, said", [
    ("aaact.c", "is the log of an upload set"),
    ("aaaref.c", "is the name of a reference table of an upload set"),
    ("aaact.c.json", "is the sidecar of an upload set"),
    ("aaact.c.rec.npz", "is the name of a record of an upload set (aaact.c's)"),
    ("aaa.c", "is an input of the lab session"),
])  # fmt: skip
def test_rpl_traj_refuses_a_name_of_an_upload_set(upload_set, tmp_path, capsys, monkeypatch, name, said):
    copy_of(upload_set, tmp_path)
    (tmp_path / "aaa.c").write_text("0.8 0.2 0.8 0.2 2 5 aaact.c\n")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    monkeypatch.chdir(tmp_path)
    assert main(["traj", "circle", "-o", name]) == EXIT_REFUSED
    assert f"{name}: {said}" in one_line(capsys.readouterr().err)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_rpl_traj_over_its_own_trajectory_keeps_the_earlier_pair(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["traj", "circle", "-o", "c.tra"]) == 0
    assert main(["traj", "sin", "0.5", "1", "0.5", "1", "-o", "c.tra"]) == 0
    assert (tmp_path / "c.tra.1").exists() and (tmp_path / "c.tra.1.json").exists()


# -- probe 4, F1: --play goes on live past the record's end (the fast C loop is for an NSKArm only) ---------


def test_play_goes_on_live_past_the_records_end(upload_set):
    from nsklab.host.shell.play import playback_session

    session, program = playback_session(upload_set / "aaact.c", None)
    said = []
    session.runner.on_message = lambda text, style="": said.append(text)
    session.runner.start_program(program, "playback")
    total = session.playback.total
    while session.ex.tick_count < total + 3000:
        session.runner.step(most=1000)  # past the end the runner is idle: many ticks a step, as the shell's
    assert any(text.startswith("end of aaact.c: played") for text in said)
    assert session.playback.played == total and session.playback.live >= 2999
    assert not any("internal error" in text for text in said)


# -- probe 4, M3: a lab log saved from F12 on the circle (which starts at rest) is replayed from its own row --


def test_a_lab_log_of_the_circle_saved_from_f12_replays_from_the_right_row(tmp_path):
    from nsklab import traj
    from nsklab.host.analysis.lab_replay import check_lab
    from nsklab.host.core.controllers import KEY_F12

    init_workdir(tmp_path)
    circle = traj.circle()
    traj.write_tra(tmp_path / "traj.tra", circle)
    session = LabPC(tmp_path, speed=None)
    pressed = []

    def keyboard(tick):
        if not pressed and session.fw["Host_Trigger"] == 1.0 and session.fw["i"] == circle.points // 3:
            pressed.append(session.press(KEY_F12))

    session.runner.after_tick.append(keyboard)
    session.runner.run(session.test(), "test")
    (tmp_path / "aaact.c.json").unlink()  # as the lab wrote it: no sidecar, no record
    (tmp_path / "aaact.c.rec.npz").unlink()
    result = check_lab(tmp_path / "aaact.c")
    assert result.ok, result.describe(tmp_path / "aaact.c")
    assert "replayed from table row 1999" in result.describe(tmp_path / "aaact.c")


# -- probe 4, M13: an array header with a negative size is said in the project's words ---------------------


def test_a_record_header_with_a_negative_size_is_one_line(upload_set, tmp_path, capsys):
    import hashlib
    import json
    import zipfile

    log = copy_of(upload_set, tmp_path)
    header = "{'descr': '<i4', 'fortran_order': False, 'shape': (-1, 2), }"
    header += " " * (63 - (10 + len(header)) % 64) + "\n"
    member = b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + b"\0" * 8
    with zipfile.ZipFile(upload_set / "aaact.c.rec.npz") as old, zipfile.ZipFile(tmp_path / "aaact.c.rec.npz",
                                                                                   "w") as new:  # fmt: skip
        for info in old.infolist():
            new.writestr(info.filename, member if info.filename == "positions.npy" else old.read(info))
    digest = hashlib.sha256((tmp_path / "aaact.c.rec.npz").read_bytes()).hexdigest()
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    sidecar["record_sha256"] = sidecar["sha256"]["aaact.c.rec.npz"] = digest
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    assert main(["replay", str(log)]) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert "'positions' claims shape (-1, 2)" in line and "negative dimensions" not in line


# -- probe 4, M14, M15: an OSError is said in the project's words, naming its file ---------------------------


def test_a_name_too_long_is_said_in_the_projects_words(tmp_path, capsys):
    init_workdir(tmp_path)
    argv = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--out", "b" * 300 + ".c"]
    assert main(argv) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert "bbb.c (" in line and "characters): the name is too long for the file system" in line and "Errno" not in line


def test_a_folder_that_takes_no_files_is_not_said_to_be_missing(capsys):
    import os

    if not os.path.isdir("/proc/self"):
        pytest.skip("no /proc here")
    assert main(["run", "--workdir", "/proc", "--cycles", "1", "--amp", "0.3", "--freq", "1"]) in (EXIT_REFUSED, 5)
    line = one_line(capsys.readouterr().err)
    assert "/proc/" in line and "does not exist" not in line


# -- probe 4, M7: --play without a terminal is one line, exit 2 (prompt-toolkit warned, then played one tick) --


def test_play_without_a_terminal_is_one_line(upload_set, capsys):
    assert main(["replay", "--play", str(upload_set / "aaact.c")]) == EXIT_REFUSED  # pytest's stdin: no terminal
    assert "--play shows the session live in a terminal" in one_line(capsys.readouterr().err)


# -- probe 4, M16: a number on the command line is read as C reads it; one beyond a double is said so -------


@pytest.mark.parametrize("argv, said", [
    (["run", "--set", "VF_kp1=" + "9" * 5000], "VF_kp1: 99999999999999999999...99999999 (5000 characters) is beyond "
                                                "a double's range"),
    (["run", "--set", "VF_kp1=1_000"], "VF_kp1: '1_000' is not a number (C's decimal form"),
    (["run", "--amp", "\u0663"], "argument --amp: '\u0663' is not a number"),
    (["run", "--cycles", "\uff15"], "argument --cycles: '\uff15' is not a number"),
    (["traj", "sin", "0.5", "1", "0.5", "1_0"], "argument F2: '1_0' is not a number"),
])  # fmt: skip
def test_a_command_line_number_is_read_as_c_reads_it(tmp_path, capsys, monkeypatch, argv, said):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == EXIT_REFUSED
    assert said in one_line(capsys.readouterr().err)


# -- probe 4, M4, M11, M17: a friction file and a fault's seed, each refused in its own words ---------------


@pytest.mark.parametrize("text, said", [
    ("{}", "p.json: gives neither link1 nor link2"),
    ('{"link1": {"beta0": 1e300}}', "p.json: link1.beta0: plant.lugre.link1.beta0 must be 0 to 1e+07 N m/rad"),
])  # fmt: skip
@pytest.mark.parametrize("option", ["--plant-friction", "--friction-params"])
def test_a_friction_file_is_judged_by_file_and_key(tmp_path, capsys, text, said, option):
    init_workdir(tmp_path)
    (tmp_path / "p.json").write_text(text)
    assert main(["run", "--workdir", str(tmp_path), "--cycles", "1", option, "p.json", "--no-upload"]) == EXIT_REFUSED
    assert said in one_line(capsys.readouterr().err)


@pytest.mark.parametrize("seed", ["-1", "1e30", "", "99999999999999999999"])
def test_a_faults_seed_out_of_range_is_said_so(seed):
    from nsklab.firmware import InputError
    from nsklab.host.core.faults import parse_fault

    with pytest.raises(InputError, match=re.escape(f"SEED must be a whole number from 0 to 2^63 - 1, got {seed!r}")):
        parse_fault(f"dac1:noise=1#{seed}")
    assert parse_fault("dac1:noise=1#7").seed == 7


# -- probe 4, M6: an upload of another emulator's version is replayed and said so ------------------------------


def test_an_upload_of_another_emulator_version_is_said_so(upload_set, tmp_path, capsys):
    import json

    log = copy_of(upload_set, tmp_path)
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    sidecar["emulator_version"] = "0.0.0-other"
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    assert main(["replay", str(log)]) == 0
    out = capsys.readouterr().out
    assert "bit-identical" in out and "uploaded by emulator 0.0.0-other, replayed by" in out
    assert main(["replay", str(upload_set / "aaact.c")]) == 0
    assert "uploaded by emulator" not in capsys.readouterr().out


# -- probe 4, M20: a command that fails leaves no empty folder it made -----------------------------------------


@pytest.mark.parametrize("argv", [["report", "--cycles", "1"], ["identify", "thesis", "--link", "1"]])
def test_a_failed_command_leaves_no_empty_output_folder(tmp_path, capsys, monkeypatch, argv):
    from nsklab.host.analysis import report
    from nsklab.host.identify import report as identify_report

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report, "_runs", disk_full)
    monkeypatch.setattr(identify_report, "identify", disk_full)
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--out", "deep/out"]) == 5
    assert not (tmp_path / "deep").exists()
    (tmp_path / "kept").mkdir()
    assert main([*argv, "--out", "kept"]) == 5
    assert (tmp_path / "kept").is_dir()  # a folder that was there stays


# -- probe 5, T2': a sidecar whose real save mode is not its record's is refused by rpl diff in one line ---------


@pytest.mark.parametrize("mode", [0, 2, 6, 19])
def test_diff_refuses_a_sidecar_whose_save_mode_is_not_its_records(upload_set, tmp_path, capsys, mode):
    import json

    log = copy_of(upload_set, tmp_path)
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    sidecar["save_mode"] = mode
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    assert main(["diff", str(log), str(log)]) == EXIT_REFUSED
    assert f"aaact.c.json: save mode {mode}" in one_line(capsys.readouterr().err)  # the record keeps its own


# -- probe 5, D2': a generation's table (aaaref.c.N, NAME.aaaref.c.N) is protected as the others are ------------


@pytest.mark.parametrize("name", ["aaaref.c.1", "first.c.aaaref.c.2", "AAAREF.C.3"])
def test_a_generations_table_is_no_name_for_a_trajectory_or_an_upload(tmp_path, capsys, monkeypatch, name):
    init_workdir(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["traj", "circle", "-o", name]) == EXIT_REFUSED
    assert f"{name}: is the name of a reference table of an upload set" in one_line(capsys.readouterr().err)
    assert main(["run", "--cycles", "1", "--freq", "1", "--out", name]) == EXIT_REFUSED
    assert f"{name}: is the name of a reference table of an upload set" in one_line(capsys.readouterr().err)
    assert not (tmp_path / name).exists()


def test_ctrl_c_while_numpy_loads_is_one_line(monkeypatch, capsys):
    """numpy's C extension can swallow a KeyboardInterrupt into an ImportError
    with no trace of it ('PyCapsule_Import could not import module
    "datetime"', found once the launcher closed the interpreter's window):
    the entry now imports with SIGINT held, and says the Ctrl-C after."""
    import os
    import signal
    import sys

    from nsklab.host import entry

    class NumpyInterrupted:
        def find_spec(self, name, path=None, target=None):
            if name == "nsklab.host.cli":
                swallowed = False
                try:  # the extension's C code under way, and a Ctrl-C lands in it
                    os.kill(os.getpid(), signal.SIGINT)
                    sum(range(200_000))
                except KeyboardInterrupt:
                    swallowed = True  # as C code clears the error, leaving no cause or context
                if swallowed:
                    raise ImportError('PyCapsule_Import could not import module "datetime"')
            return None

    monkeypatch.delitem(sys.modules, "nsklab.host.cli")
    monkeypatch.setattr(sys, "meta_path", [NumpyInterrupted(), *sys.meta_path])
    assert entry.main(["init", "x"]) == 130
    assert capsys.readouterr().err == "rpl: interrupted\n"
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, set())  # released after


def test_a_ctrl_c_swallowed_by_dasks_import_is_an_interrupt_not_no_dask(monkeypatch):
    """Every import of C extensions after the start (matplotlib, scipy, Dask) is
    held too: a swallowed Ctrl-C in Dask's read as '--dask needs Dask'."""
    import os
    import signal
    import sys

    from nsklab.host.batch import sweep

    class DaskInterrupted:
        def find_spec(self, name, path=None, target=None):
            if name == "distributed":
                swallowed = False
                try:
                    os.kill(os.getpid(), signal.SIGINT)
                    sum(range(200_000))
                except KeyboardInterrupt:
                    swallowed = True
                if swallowed:
                    raise ImportError("an extension module failed to load")
            return None

    monkeypatch.delitem(sys.modules, "distributed", raising=False)
    monkeypatch.setattr(sys, "meta_path", [DaskInterrupted(), *sys.meta_path])
    with pytest.raises(KeyboardInterrupt):
        sweep._engine(1, "local")


def test_held_sigint_delivers_the_ctrl_c_as_the_hold_ends_and_nests():
    import os
    import signal

    from nsklab.host.interrupts import held_sigint

    reached = []
    with pytest.raises(KeyboardInterrupt):
        with held_sigint():
            with held_sigint():
                os.kill(os.getpid(), signal.SIGINT)
                sum(range(200_000))
            reached.append("inner hold ended, still held")
            sum(range(200_000))
            reached.append("outer block's end")
    assert reached == ["inner hold ended, still held", "outer block's end"]
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, set())


# -- probe 5, N1-N3, N5-N7: the lesser ones -----------------------------------------------------------------------


def test_replay_of_an_empty_upload_says_it_is_empty(tmp_path, capsys):
    (tmp_path / "aaact.c").write_text("")
    assert main(["replay", str(tmp_path / "aaact.c")]) == EXIT_REFUSED
    assert "aaact.c: empty: nothing was saved" in one_line(capsys.readouterr().err)


def test_rpl_traj_refuses_a_lab_sets_log_and_a_sweeps_files(upload_set, tmp_path, capsys, monkeypatch):
    (tmp_path / "aaact.c").write_text("0 1 2\n")
    (tmp_path / "aaaref.c").write_text("0 0 0 0 0 0 0\n")
    (tmp_path / "sw" / "chunks").mkdir(parents=True)
    (tmp_path / "sw" / "sweep.json").write_text("{}")
    monkeypatch.chdir(tmp_path)
    for name, said in (("aaact.c", "is the log of a lab upload set (its table aaaref.c is beside it)"),
                       ("sw/results.csv", "is the name of a sweep's file"),
                       ("sw/chunks/00000.json", "a sweep's folder (sweep.json)")):  # fmt: skip
        assert main(["traj", "circle", "-o", name]) == EXIT_REFUSED
        assert said in one_line(capsys.readouterr().err)
    assert main(["traj", "circle", "-o", "c.tra"]) == 0  # a name of no set: written, and again over itself
    assert main(["traj", "circle", "-o", "c.tra"]) == 0


def test_a_sidecar_of_a_wrong_type_is_said_in_words(upload_set, tmp_path, capsys):
    import json

    log = copy_of(upload_set, tmp_path)
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    sidecar["save_mode"] = "5"
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    assert main(["replay", str(log)]) == EXIT_REFUSED
    assert "the sidecar's 'save_mode' is not a whole number (it is \"5\")" in one_line(capsys.readouterr().err)


def test_a_word_that_starts_with_minus_and_a_digit_is_a_value(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["traj", "sin", "-1e", "0.2", "0.5", "0.2"]) == EXIT_REFUSED
    assert "argument A1: '-1e' is not a number" in one_line(capsys.readouterr().err)


def test_sweep_show_reads_the_out_folder_when_given(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    init_workdir(tmp_path)
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\nfreq = 1\n[grid]\namp = [0.1]\n")
    assert main(["sweep", "s.toml", "--out", "o", "--workers", "1"]) == 0
    capsys.readouterr()
    assert main(["sweep", "s.toml", "--out", "o", "--show", "0"]) == 0
    assert capsys.readouterr().out.startswith("rpl run ")
    assert main(["sweep", "o", "--show", "0"]) == 0


# -- probe 5, D3: a full temporary folder loses the replay record, never the session or its save -----------------


def test_a_record_that_cannot_spill_loses_only_the_record(tmp_path, monkeypatch, capsys):
    from nsklab import traj
    from nsklab.host.core import recording
    from nsklab.host.core.controllers import KEY_F12

    def full(self):
        raise OSError(28, "No space left on device")

    init_workdir(tmp_path)
    quick = traj.sine(0.5, 0.5, 0.5, 0.5)
    traj.write_tra(tmp_path / "traj.tra", quick)
    monkeypatch.setattr(recording.PairLog, "_spill", full)
    session = LabPC(tmp_path, speed=None)
    session.recorder.positions.chunk = 64  # the spill comes at once, as past 2^18 ticks in a session
    said, pressed = [], []
    session.runner.on_message = lambda text, style="": said.append(text)

    def keyboard(tick):
        if not pressed and session.fw["Host_Trigger"] == 1.0 and session.fw["i"] == quick.points // 3:
            pressed.append(session.press(KEY_F12))

    session.runner.after_tick.append(keyboard)
    session.runner.run(session.test(), "test")
    assert session.ex.tick_count > 10 * quick.points  # the session ticked on to its end
    assert any("the session's record could not grow in the temporary folder" in m for m in said)
    assert (tmp_path / "aaact.c").stat().st_size > 0 and not (tmp_path / "aaact.c.rec.npz").exists()
    assert main(["replay", str(tmp_path / "aaact.c")]) == EXIT_REFUSED
    assert "this upload has no record" in one_line(capsys.readouterr().err)
    assert main(["replay", "--lab", str(tmp_path / "aaact.c")]) == 0
    assert main(["plot", str(tmp_path / "aaact.c"), "--out", str(tmp_path / "fig")]) == 0  # the lab files are whole
    assert main(["diff", str(tmp_path / "aaact.c"), str(tmp_path / "aaact.c")]) == 0


def test_an_upload_into_a_sweeps_folder_is_refused(tmp_path, capsys):
    init_workdir(tmp_path)
    (tmp_path / "sw").mkdir()
    (tmp_path / "sw" / "sweep.json").write_text("{}")
    argv = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--out", "sw/results.csv"]
    assert main(argv) == EXIT_REFUSED
    assert "a sweep's folder (sweep.json)" in one_line(capsys.readouterr().err)
    assert sorted(p.name for p in (tmp_path / "sw").iterdir()) == ["sweep.json"]


# -- probe 5, N4: a sidecar edited to another save mode of the same width is caught by the record's own --------


def test_a_sidecar_edited_to_another_mode_of_the_same_width_is_refused(upload_set, tmp_path, capsys):
    import json

    log = copy_of(upload_set, tmp_path)
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    assert sidecar["save_mode"] == 5
    sidecar["save_mode"] = 1  # three columns as well
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    for argv in (["replay", str(log)], ["diff", str(log), str(upload_set / "aaact.c")]):
        assert main(argv) == EXIT_REFUSED
        assert "save mode 1, but the record was saved in mode 5" in one_line(capsys.readouterr().err)


# -- the review of this change: a generation's log, exact whole numbers, --speed and --before as C reads them -----


def test_an_earlier_generations_log_is_no_name_for_an_upload_or_a_trajectory(tmp_path, capsys, monkeypatch):
    init_workdir(tmp_path)
    monkeypatch.chdir(tmp_path)
    run = ["run", "--cycles", "1", "--freq", "1", "--amp", "0.2", "--out", "a.c"]
    assert main(run) == 0 and main(run) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert main([*run[:-1], "a.c.1"]) == EXIT_REFUSED
    assert "a.c.1: is an earlier generation of the upload set a.c" in one_line(capsys.readouterr().err)
    assert main(["traj", "circle", "-o", "a.c.1"]) == EXIT_REFUSED
    assert "a.c.1: is an earlier generation of the upload set a.c" in one_line(capsys.readouterr().err)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before


@pytest.mark.parametrize("argv, said", [
    (["run", "--speed", "1_0"], "speed must be a number (times real time) or 'max': '1_0'"),
    (["run", "--speed", "\u0663"], "speed must be a number"),
    (["replay", "x.c", "--diff", "--before", "1_000"], "--before takes a number of ticks, got '1_000'"),
    (["run", "--cycles", "9" * 5000], "a whole number of 5000 digits is beyond any count or seed"),
])  # fmt: skip
def test_speed_before_and_long_whole_numbers_are_read_as_c_reads_them(argv, said, capsys):
    assert main(argv) == EXIT_REFUSED
    assert said in one_line(capsys.readouterr().err)


def test_a_seed_is_read_exactly_up_to_its_range():
    from nsklab.host.core.parameters import checked

    assert checked("seed", 2**63 - 1) == 2**63 - 1 and checked("seed", 9007199254740993) == 9007199254740993
    with pytest.raises(ValueError, match="seed must be 0 to 9223372036854775807, got 9223372036854775808"):
        checked("seed", 2**63)


# -- probe 5, T4: a name standard output cannot encode is escaped, not a traceback ------------------------------


def test_a_name_the_output_cannot_encode_is_escaped(tmp_path):
    import os

    from tests.host.cli_helpers import rpl

    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    code, out, err = rpl("traj", "circle", "-o", "\u00fcn\u00ef.tra", cwd=tmp_path, env=env, timeout=60)
    assert code == 0, err
    assert "wrote \\xfcn\\xef.tra" in out and "Traceback" not in err


def test_a_current_folder_removed_is_said_so(tmp_path):
    import subprocess
    import sys

    gone = tmp_path / "gone"
    gone.mkdir()
    script = ("import os, sys; os.chdir(sys.argv[1]); os.rmdir(sys.argv[1]); from nsklab.host.cli import main; "
              "sys.exit(main(['run', '--cycles', '1']))")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", script, str(gone)], capture_output=True, text=True, timeout=120)
    assert done.returncode == EXIT_REFUSED
    assert "the current folder no longer exists" in one_line(done.stderr)


# -- probe 6: plot judges an edited sidecar mode by the record; a trajectory's note is no name for another -------


def test_plot_refuses_a_sidecar_edited_to_another_mode(upload_set, tmp_path, capsys):
    import json

    log = copy_of(upload_set, tmp_path)
    sidecar = json.loads((tmp_path / "aaact.c.json").read_text())
    sidecar["save_mode"] = 1
    (tmp_path / "aaact.c.json").write_text(json.dumps(sidecar))
    assert main(["plot", str(log)]) == EXIT_REFUSED
    assert "save mode 1, but the record was saved in mode 5" in one_line(capsys.readouterr().err)


def test_a_trajectorys_note_is_no_name_for_a_trajectory(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["traj", "circle", "-o", "c.tra"]) == 0
    note = (tmp_path / "c.tra.json").read_bytes()
    assert main(["traj", "circle", "-o", "c.tra.json"]) == EXIT_REFUSED
    assert "c.tra.json: is the note (or sidecar) of c.tra" in one_line(capsys.readouterr().err)
    assert (tmp_path / "c.tra.json").read_bytes() == note


def test_diff_says_which_side_has_no_record_and_an_upload_is_never_named_as_a_sweeps_file(upload_set, tmp_path,
                                                                                          capsys):  # fmt: skip
    from nsklab.host.analysis.logdiff import diff_logs

    (tmp_path / "text.c").write_bytes((upload_set / "aaact.c").read_bytes())
    (tmp_path / "aaa.c").write_text("0.3 1 0.3 1 2 5 aaact.c\n")
    report = diff_logs(upload_set / "aaact.c", tmp_path / "text.c")
    assert "(B has no record)" in report.notes[0]
    init_workdir(tmp_path / "w")
    assert main(["run", "--workdir", str(tmp_path / "w"), "--cycles", "1", "--out", "sweep.json"]) == EXIT_REFUSED
    assert "sweep.json: is the name of a sweep's file" in one_line(capsys.readouterr().err)
