"""The items the seventh hostile probe of issue 23 left, and what the eighth
found, each as the user meets it: a session script never exits 0 with a
save it was told to upload gone, and a lost upload outranks a failing
expect in its exit status."""

import json
import os
import types

import numpy as np
import pytest

from nsklab.host.cli import main
from nsklab.host.lab.pc import init_workdir
from tests.host.test_edges_probe2 import F12_SCRIPT, full_disk_in

SECOND_SAVE = F12_SCRIPT + "type run 1\nwait 1 s\nkey F12\nwait until idle\n"


def script_status(work, capsys, script):
    (work / "s.rpl").write_text(script)
    status = main(["shell", "--script", str(work / "s.rpl"), "--workdir", str(work)])
    return status, capsys.readouterr().out


@pytest.mark.parametrize("expect", ["", "expect Host_Trigger == 7\n"])
def test_a_scripts_refused_upload_keeps_its_records_and_exits_4(tmp_path, capsys, expect):
    """Seventh probe: a script's `upload` refused (its folder made read-only
    mid-session; here a folder in the name's place) left the run's records
    in the buffer, "gone with the session" at its end, and the script exited
    0.  Now they are kept in a rescue file, said, exit 4 (as rpl run's for a
    rescued upload), with or without a failing expect."""
    work = tmp_path / "w"
    init_workdir(work)
    (work / "adir").mkdir()
    status, out = script_status(work, capsys, SECOND_SAVE + "type upload adir\n" + expect)
    assert status == 4, out
    rescues = list(work.glob("rpl-rescue-*.npz"))
    assert len(rescues) == 1 and "'upload adir' was refused and the script ended: its" in out, out
    assert f"are kept in {rescues[0]} (exit 4)" in out and "gone with the session" not in out, out
    with np.load(rescues[0]) as kept:
        assert int(kept["mode"]) == 5 and len(kept["saved"]) > 0


def test_a_refused_upload_then_one_that_works_is_exit_0_and_no_rescue(tmp_path, capsys):
    work = tmp_path / "w"
    init_workdir(work)
    (work / "adir").mkdir()
    status, out = script_status(work, capsys, SECOND_SAVE + "type upload adir\ntype upload b.c\nwait until idle\n")
    assert status == 0, out
    assert not list(work.glob("rpl-rescue-*.npz")) and (work / "b.c").is_file()


@pytest.mark.parametrize(("full", "status"), [("work", 4), ("everywhere", 6)])
def test_a_lost_upload_outranks_a_failing_expect(tmp_path, monkeypatch, capsys, full, status):
    """Seventh probe (under `ulimit -f`): a script whose upload was lost and
    whose later expect failed exited 1, the expect's status; a lost (6) or
    rescued (4) upload is said first, as rpl run's."""
    import tempfile

    work, temp = tmp_path / "w", tmp_path / "temp"
    init_workdir(work)
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", os.fspath(temp))
    monkeypatch.setattr(os, "fsync", full_disk_in(work, *([temp] if full == "everywhere" else [])))
    code, out = script_status(work, capsys, F12_SCRIPT + "expect Host_Trigger == 7\n")
    assert code == status and "FAILS" in out, out


def test_ctrl_c_while_identify_writes_its_figures_leaves_the_whole_set(tmp_path, monkeypatch, capsys):
    """Seventh probe: Ctrl-C while `identify oneshot` drew its figures left
    identified.json (written first) without them.  The results are written
    whole under a hold, identified.json last: the Ctrl-C lands after them,
    exit 130."""
    import signal

    from nsklab.host.identify import oneshot, report

    log = oneshot.run_experiment(tmp_path / "exp", None, 0.0)
    real = report.write_figure

    def interrupted_write(path, fig, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C as the first figure is written
        return real(path, fig, **kwargs)

    monkeypatch.setattr(report, "write_figure", interrupted_write)
    assert main(["identify", "oneshot", "--from-log", str(log), "--out", str(tmp_path / "id")]) == 130
    assert "interrupted" in capsys.readouterr().err
    names = {p.name for p in (tmp_path / "id").iterdir()}
    assert names == {"identified.json", "identified.md", "oneshot_link1.png", "oneshot_link2.png"}, names


def test_the_launcher_with_few_file_descriptors_left_keeps_standard_error(tmp_path):
    """Seventh probe (`ulimit -n 12`, a descriptor inherited at 11): the
    launcher's `env --block-signal=INT true 2>/dev/null` made sh save fd 2
    above 10, which failed, and the entry then ran with standard error
    closed: `rpl --help` printed its help and exited 5, unsaid.  The check
    runs in a command substitution (a child: nothing to save)."""
    import subprocess
    import sys
    from pathlib import Path

    launcher = Path(sys.executable).with_name("rpl")
    few = 'exec 11</dev/null; ulimit -n 12; exec "$0" run --no-such-option'  # 11 open, 12 the limit
    done = subprocess.run(["bash", "-c", few, str(launcher)], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 2 and "--no-such-option" in done.stderr, (done.returncode, done.stderr)


def test_a_record_swapped_once_replay_has_opened_it_is_not_read(tmp_path, monkeypatch):
    """Seventh probe: a record replaced (another upload's, renamed over it)
    between replay's sha256 check and its read was replayed as the
    sidecar's: DIFFERS, a firmware difference that was not one.  The record
    is hashed and read through one open file: the swap changes nothing
    (rpl diff reads its records so too: logdiff._record_of)."""
    from nsklab.traj import safefile
    from tests.host.test_edges_final_probe import rpl

    assert rpl("init", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "1", "--amp", "0.2", "--out", "other.c", cwd=tmp_path)[0] == 0
    record, other = tmp_path / "aaact.c.rec.npz", tmp_path / "other.c.rec.npz"
    real, swapped = safefile.open_regular, []

    def open_then_swap(path, folder=None):
        fd = real(path, folder)
        if os.path.abspath(path) == str(record) and not swapped:  # the first open of the record: then replaced
            os.replace(other, record)
            swapped.append(path)
        return fd

    monkeypatch.setattr(safefile, "open_regular", open_then_swap)
    code, out, err = rpl("replay", "aaact.c", cwd=tmp_path)
    assert swapped and code == 0 and "DIFFERS" not in out and "mixed" not in out + err, (code, out, err)


@pytest.mark.parametrize(
    ("args", "name"),
    [(["report", "--out", "rep"], "rep/report.md"), (["report", "--out", "rep"], "rep/norms_sin.png"),
     (["identify", "oneshot", "--out", "id"], "id/identified.json"),
     (["identify", "thesis", "--out", "id"], "id/identified.md"),
     (["identify", "oneshot", "--link", "1", "--out", "id"], "id/oneshot_link1.png"),
     (["plot", "aaact.c", "--out", "pl"], "pl/aaact.c.tracking.png")],
)  # fmt: skip
def test_a_users_own_file_of_an_outputs_name_is_never_replaced(tmp_path, args, name):
    """Seventh probe: `rpl report`, `identify` and `rpl plot` replaced a
    user's own report.md, identified.json or PNG of their names in a folder
    no rpl command had written.  Refused now, before anything runs, the file
    untouched."""
    from tests.host.test_edges_final_probe import rpl

    if args[0] == "plot":
        assert rpl("init", cwd=tmp_path)[0] == 0
        assert rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0
    mine = tmp_path / name
    mine.parent.mkdir()
    mine.write_bytes(b"\x89PNG my own figure" if name.endswith(".png") else b"my notes\n")
    code, out, err = rpl(*args, cwd=tmp_path)
    assert code == 2 and err.count("\n") == 1, (code, err)
    assert f"{name}: exists and is not a file rpl {args[0]} wrote (yours?); it is never replaced" in err, err
    assert mine.read_bytes() in (b"\x89PNG my own figure", b"my notes\n")
    assert sorted(p.name for p in mine.parent.iterdir()) == [mine.name]


def test_an_earlier_plot_of_rpls_own_is_replaced(tmp_path):
    from tests.host.test_edges_final_probe import rpl

    assert rpl("init", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0
    assert rpl("plot", "aaact.c", "--out", "pl", cwd=tmp_path)[0] == 0
    assert rpl("plot", "aaact.c", "--out", "pl", cwd=tmp_path)[0] == 0


@pytest.mark.parametrize(("traj", "said"), [('"nosuch.tra"', "nosuch.tra: no such file"),
                                            ('["."]', ".: is a folder, not a regular file"),
                                            ('"bad.tra"', "bad.tra")])  # fmt: skip
def test_a_trajectory_a_sweep_spec_names_is_refused_naming_the_spec(tmp_path, traj, said):
    """Seventh probe: a spec's missing or folder traj said "rpl: nosuch.tra:
    no such file", naming no spec."""
    from tests.host.test_edges_final_probe import rpl

    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "bad.tra").write_text("not a trajectory\n")
    section = '[grid]\ncontroller = ["PD", "CT"]\n' if traj.startswith('"') else ""
    where = "[base]\ncycles = 1\ntraj = " + traj + "\n" + section if traj.startswith('"') else (
        "[base]\ncycles = 1\n[grid]\ntraj = " + traj + "\n")  # fmt: skip
    (tmp_path / "s.toml").write_text(where)
    code, out, err = rpl("sweep", "s.toml", "--out", "o", cwd=tmp_path)
    assert code == 2 and err.startswith("rpl: s.toml: traj ") and said in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def piped_shell(work, text: bytes, *extra):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "shell", "--workdir", str(work), "--speed", "max",
                           *extra], input=text, capture_output=True, timeout=120)  # fmt: skip
    return done.returncode, done.stdout.decode("utf-8", "replace"), done.stderr.decode("utf-8", "replace")


def test_a_typed_line_that_is_not_utf8_is_refused_and_the_recording_is_written(tmp_path):
    """Eighth probe: `rpl shell --record rec.rpl` with a typed line holding
    bytes that are not UTF-8 ended as an internal error (exit 70) at the
    recording's write, the recording lost.  The line is refused at the
    boundary, recorded as a comment, and the recording replays."""
    work = tmp_path / "w"
    work.mkdir()
    code, out, err = piped_shell(work, b"status\nget VF_kp1 \xe9t\xe9\nquit\n", "--record", str(tmp_path / "r.rpl"))
    assert code == 0 and "bye:" in out and "internal error" not in out + err, (code, out, err)
    assert "a typed line is UTF-8 text, and byte 0xe9 is not: the line was not run" in out, out
    recording = (tmp_path / "r.rpl").read_text(encoding="utf-8")
    assert "# typed, refused (not UTF-8 text): get VF_kp1 \\xe9t\\xe9" in recording, recording
    again = tmp_path / "again"
    again.mkdir()
    assert run_script(again, tmp_path / "r.rpl")[0] == 0


def run_script(work, script):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "shell", "--workdir", str(work), "--script",
                           str(script)], capture_output=True, text=True, timeout=120)  # fmt: skip
    return done.returncode, done.stdout, done.stderr


def test_a_comment_in_a_typed_line_is_one_rule_live_and_in_its_recording(tmp_path):
    """Eighth probe: live, `set VF_kp1 5 # tuned` was refused (usage) and
    `get VF_kp1 #x` named '#x'; the recording's reader took `# tuned` as a
    comment and set the gain: the replay ran another experiment.  A typed
    `# a note` was recorded as `type # a note`, which the reader refused.
    Now '#' after a blank begins a comment in the shell too."""
    work = tmp_path / "w"
    work.mkdir()
    typed = b"set VF_kp1 5 # tuned\nget VF_kp1 #x\n# just a note\nquit\n"
    code, out, err = piped_shell(work, typed, "--record", str(tmp_path / "r.rpl"))
    assert code == 0 and "VF_kp1 = 5" in out and "usage" not in out and "'#x'" not in out, out
    recording = (tmp_path / "r.rpl").read_text()
    assert "\n# just a note\n" in recording and "type # just a note" not in recording, recording
    again = tmp_path / "again"
    again.mkdir()
    code, replayed, err = run_script(again, tmp_path / "r.rpl")
    assert code == 0 and "VF_kp1 = 5" in replayed, (replayed, err)


def test_a_history_entry_longer_than_a_typed_line_is_not_offered(tmp_path):
    """Eighth probe: a 300 000-character entry in an edited .rpl_history,
    recalled with Up, held the terminal shell for good (no key, no
    SIGTERM).  An entry longer than the shell's longest line is not offered."""
    from nsklab.host.shell.history import MAX_ENTRY, FolderHistory

    path = tmp_path / ".rpl_history"
    path.write_text(f"\n# 2026\n+status\n\n# 2026\n+{'a' * 300_000}\n\n# 2026\n+{'b' * MAX_ENTRY}\n")
    assert FolderHistory(path, print).load_history_strings() == ["b" * MAX_ENTRY, "status"]


def test_a_lone_bracketed_paste_start_swallows_no_line(tmp_path):
    """Eighth probe: `\\x1b[200~` with no end mark, piped or typed, held
    every later line (quit and Ctrl-C too) in prompt-toolkit's paste mode:
    the session could not be ended by what it read.  Now the lines after it
    run, and a pasted block runs line by line."""
    work = tmp_path / "w"
    work.mkdir()
    code, out, err = piped_shell(work, b"\x1b[200~status\nget VF_kp1\x1b[201~\nquit\n")
    assert code == 0 and "t = " in out and "VF_kp1 = 2040" in out and "bye:" in out, (code, out, err)


def test_a_paste_mark_split_across_reads_ends_at_the_next_pause():
    from prompt_toolkit.input.vt100_parser import Vt100Parser
    from prompt_toolkit.keys import Keys

    from nsklab.host.shell import _paste_as_typed

    keys = []
    parser = Vt100Parser(keys.append)
    _paste_as_typed(types.SimpleNamespace(vt100_parser=parser))
    parser.feed("\x1b[20")
    parser.feed("0~ok\n")  # the start mark split: the parser is in its paste mode
    parser.flush()  # prompt-toolkit's flush after a pause: what was held is typed
    typed = [(k.key, k.data) for k in keys]  # a read's run of characters is one key, its text inserted
    assert typed == [(Keys.BracketedPaste, "ok"), (Keys.ControlJ, "\n")]
    parser.feed("go\n")
    assert [(k.key, k.data) for k in keys][2:] == [(Keys.BracketedPaste, "go"), (Keys.ControlJ, "\n")]


def test_an_upload_that_fails_as_the_terminal_shell_ends_is_said_after_its_screen(tmp_path):
    """Eighth probe: in the terminal shell an upload typed just before quit
    that failed (its folder removed) went to a rescue file that nothing
    named: its line was added to the screen's log after the screen had
    gone.  The lines never drawn are printed before bye."""
    import shutil
    import sys

    import pexpect

    from tests.host.test_shell import F2, F12, expect_drawn

    work, temp = tmp_path / "w", tmp_path / "t"
    work.mkdir()
    temp.mkdir()
    child = pexpect.spawn(sys.executable, ["-m", "nsklab.host.cli", "shell", "--workdir", str(work), "--speed", "5"],
                          dimensions=(40, 140), encoding="utf-8", timeout=60,
                          env={**os.environ, "TMPDIR": str(temp)})  # fmt: skip
    try:
        child.expect("press F12 before", timeout=60)
        child.send("speed max\r")
        child.expect("nothing was saved")
        child.send(F2)
        child.send(F12)
        child.send("run 1\r")
        assert expect_drawn(child, "done at t = ", timeout=60)
        shutil.rmtree(work)
        child.send("upload up.c\r")
        child.send("quit\r")
        child.expect(pexpect.EOF, timeout=60)
        rescues = list(temp.glob("rpl-rescue-*.npz"))
        assert len(rescues) == 1, list(temp.iterdir())
        tail = child.before[child.before.rfind("bye:") - 600 :]
        assert f"the run's data is kept in {rescues[0]}" in child.before.replace("\r\n", ""), tail
    finally:
        child.close(force=True)


@pytest.mark.parametrize("args", [["traj", "sin", "0.5", "1", "0.5", "1", "-o", "out"],
                                  ["run", "--cycles", "1", "--out", "out"]])  # fmt: skip
def test_a_link_to_a_standard_stream_is_no_output(tmp_path, args):
    """Eighth probe: with standard output a file, `-o /dev/stdout` (a link
    to /proc/self/fd/1, which leads to a regular file) moved the link as an
    earlier generation and wrote a regular file in its place -- in /dev, for
    every program after.  Tried on a link of the test's own: refused before
    anything runs, the link kept."""
    import subprocess
    import sys

    assert run_script_cli(tmp_path, "init") == 0
    (tmp_path / "out").symlink_to("/proc/self/fd/1")
    with open(tmp_path / "captured.txt", "w") as captured:
        done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", *args], cwd=tmp_path, stdout=captured,
                              stderr=subprocess.PIPE, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and "out: is a process's open file (/proc/" in done.stderr, done.stderr
    assert os.readlink(tmp_path / "out") == "/proc/self/fd/1"
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith("out.")]


def run_script_cli(work, *args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "nsklab.host.cli", *args], cwd=work, capture_output=True,
                          timeout=120).returncode  # fmt: skip


def test_update_of_a_script_reached_through_a_link_rewrites_the_script(tmp_path):
    """Eighth probe: `--update` of a symlinked script replaced the link by
    an updated copy, the script itself as it was, unsaid; of /dev/stdin (a
    process's open file) it replaced the system's link."""
    import subprocess
    import sys

    (tmp_path / "real.rpl").write_text("wait 1 s\nexpect VF_kp1 == 5\n")
    (tmp_path / "link.rpl").symlink_to("real.rpl")
    assert run_script_cli(tmp_path, "shell", "--script", "link.rpl", "--update") == 0
    assert "expect VF_kp1 == 2040" in (tmp_path / "real.rpl").read_text() and (tmp_path / "link.rpl").is_symlink()
    (tmp_path / "stdin.rpl").symlink_to("/proc/self/fd/0")
    with open(tmp_path / "real.rpl") as script:
        done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "shell", "--script", "stdin.rpl", "--update"],
                              cwd=tmp_path, stdin=script, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and "is a process's open file" in done.stderr, done.stderr
    assert os.readlink(tmp_path / "stdin.rpl") == "/proc/self/fd/0"


def test_two_text_logs_of_different_lengths_are_a_difference(tmp_path):
    """Eighth probe: `rpl diff` of two texts whose common records agree and
    one of which goes on (a 1-cycle log against a 2-cycle one, a cut log,
    test()'s empty aaact.c) said "no divergence", exit 0: the length only in
    a note.  The first record one log lacks is the first divergence, exit 1."""
    from tests.host.test_edges_final_probe import rpl

    assert rpl("init", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "1", "--out", "c1.c", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "2", "--out", "c2.c", cwd=tmp_path)[0] == 0
    texts = tmp_path / "T"
    texts.mkdir()
    for name in ("c1.c", "c2.c"):
        (texts / name).write_bytes((tmp_path / name).read_bytes())  # the texts alone: no sidecar, no record
    (texts / "empty.c").write_text("")
    for a, b, at in (("c1.c", "c2.c", 2499), ("c2.c", "c1.c", 2499), ("empty.c", "c2.c", 0), ("c1.c", "c1.c", None)):
        code, out, err = rpl("diff", f"T/{a}", f"T/{b}", "--save-mode", "5", cwd=tmp_path)
        if at is None:
            assert code == 0 and "no divergence" in out, out
        else:
            assert code == 1 and f"first divergence: tick {at}, record {at}" in out and "one log ends" in out, out


def test_not_enough_memory_is_one_line_not_an_internal_error(tmp_path, monkeypatch):
    """Eighth probe: a 3 MB record that unpacks to 3 GiB (within the 4 GiB
    bound), under `ulimit -v 4000000`: numpy's MemoryError was an internal
    error, exit 70, a traceback file left.  One line, exit 5."""
    from nsklab.host.analysis import replay
    from tests.host.test_edges_final_probe import rpl

    assert rpl("init", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0

    def no_memory(*args, **kwargs):
        raise MemoryError("Unable to allocate 2.98 GiB for an array with shape (400000000, 2) and data type int32")

    monkeypatch.setattr(replay, "read_hashed_record", no_memory)
    code, out, err = rpl("replay", "aaact.c", cwd=tmp_path)
    assert code == 5 and err.startswith("rpl: not enough memory for this command (Unable to allocate") and (
        err.count("\n") == 1), err  # fmt: skip
    assert not list(tmp_path.glob("rpl-internal-error-*"))


def test_a_shell_command_on_a_name_too_long_says_so_in_the_projects_words(tmp_path):
    """Eighth probe: `load`, `params`, `exp`, `upload` of a name over 255
    bytes said Python's "[Errno 36] File name too long"."""
    work = tmp_path / "w"
    work.mkdir()
    long = "a" * 300
    code, out, err = piped_shell(work, f"load {long}.tra\nparams {long}.c\nexp {long}.c\nquit\n".encode())
    assert code == 0 and "[Errno" not in out and out.count("the name is too long for the file system") == 3, out


@pytest.mark.parametrize("args", [["run", "--cycles", "1", "--no-upload", "--set", "VF_kp1=3.4028235e38"]])
def test_a_float_that_rounds_to_flt_max_is_refused_naming_its_variable(tmp_path, args):
    """Eighth probe: 3.4028235e38 rounds to FLT_MAX, passed the boundary
    check, and the firmware's PutFloat (which judges the double) refused it
    as "value not representable (status -2) at 0x0003002C", naming no
    source.  One rule now: |x| <= FLT_MAX, as the firmware judges it."""
    from nsklab.firmware import Firmware
    from nsklab.firmware.batch import FirmwareBatch
    from tests.host.test_edges_final_probe import rpl

    code, out, err = rpl(*args, cwd=tmp_path)
    assert code == 2 and err.startswith("rpl: VF_kp1 is a float32: 3.4028235e+38 is out of its range"), err
    fw = Firmware()
    fw["VF_kp1"] = 3.4028234663852886e38  # FLT_MAX itself: stored
    with pytest.raises(ValueError, match="out of its range"):
        fw["VF_kp1"] = 3.4028235e38
    with pytest.raises(ValueError, match="out of its range"):
        FirmwareBatch(2).set("VF_kp1", 3.4028235e38)


@pytest.mark.parametrize("kind", ["users files", "link"])
def test_oneshot_never_replaces_a_users_experiment_folder(tmp_path, kind):
    """Eighth probe (open since the fourteenth): `identify oneshot --out D`
    replaced a user's own aaa.c and addresss.c in D/experiment without a
    copy, and followed D/experiment when it was a link out of D."""
    from tests.host.test_edges_final_probe import rpl

    (tmp_path / "D").mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    if kind == "link":
        (tmp_path / "D" / "experiment").symlink_to(elsewhere)
    else:
        (tmp_path / "D" / "experiment").mkdir()
        (tmp_path / "D" / "experiment" / "aaa.c").write_text("my experiment\n")
    code, out, err = rpl("identify", "oneshot", "--out", "D", cwd=tmp_path)
    assert code == 2 and err.count("\n") == 1 and "D/experiment: " in err, err
    assert not list(elsewhere.iterdir())
    if kind != "link":
        assert (tmp_path / "D" / "experiment" / "aaa.c").read_text() == "my experiment\n"


@pytest.mark.parametrize("kind", ["link", "folder"])
def test_a_history_kept_in_memory_only_is_said_again_at_bye(tmp_path, kind):
    """Eighth probe: with .rpl_history a symlink, FIFO or folder, the
    terminal shell kept its typed lines in memory only and the one line that
    said so scrolled away at once: the bye line says it again."""
    work = tmp_path / "w"
    work.mkdir()
    if kind == "link":
        (work / ".rpl_history").symlink_to(tmp_path / "nowhere")
    else:
        (work / ".rpl_history").mkdir()
    code, out, err = piped_shell(work, b"status\nquit\n")
    bye = [line for line in out.splitlines() if line.startswith("bye:")]
    assert code == 0 and len(bye) == 1 and "history: .rpl_history is not a regular file" in bye[0], out


@pytest.mark.parametrize("after", [0.1, 0.6])
def test_a_closed_terminal_ends_the_shell_with_130_and_no_traceback_file(tmp_path, after):
    """Eighth probe: the terminal closed under `rpl shell` (SIGHUP, then EIO
    on every read and write) gave exit 5, not SIGHUP's 130, and at times an
    rpl-internal-error file of prompt-toolkit's redraw EIO."""
    import sys
    import time

    import pexpect

    child = pexpect.spawn(sys.executable, ["-m", "nsklab.host.cli", "shell", "--workdir", str(tmp_path), "--speed",
                                           "5"], dimensions=(40, 140), encoding="utf-8", timeout=60)  # fmt: skip
    try:
        child.expect("press F12 before", timeout=60)
        time.sleep(after)
    except BaseException:
        child.close(force=True)
        raise
    os.close(child.child_fd)  # the terminal closed: the kernel hangs up the session
    child.child_fd = -1
    _, status = os.waitpid(child.pid, 0)
    assert os.waitstatus_to_exitcode(status) == 130
    assert not list(tmp_path.glob("rpl-internal-error-*"))


@pytest.mark.skipif(os.system("env --block-signal=INT,TERM,HUP true 2>/dev/null") != 0,
                    reason="needs GNU env --block-signal (coreutils 8.31)")  # fmt: skip
@pytest.mark.parametrize("signum", [15, 1])
def test_sigterm_and_sighup_in_the_interpreters_start_are_ctrl_cs(tmp_path, signum):
    """Eighth probe: SIGTERM or SIGHUP in a command's first ~0.5 s (the
    interpreter's start and imports; the launcher blocked SIGINT only) ended
    it by the signal itself, no line, no 130.  They wait, blocked, for the
    entry's guard as Ctrl-C does."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    launcher = Path(sys.executable).with_name("rpl")
    outcomes = []
    for delay_ms in (5, 20, 50, 100, 200, 350):
        child = subprocess.Popen([str(launcher), "traj", "sin", "0.3", "2", "0.3", "2", "-o", "t.tra"], cwd=tmp_path,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
        time.sleep(delay_ms / 1000)
        child.send_signal(signum)
        _, err = child.communicate(timeout=120)
        outcomes.append((delay_ms, child.returncode, err))
    for delay_ms, status, err in outcomes:  # before the exec (the launcher's first ms) the shell script itself ends
        assert (status, err) in ((130, "rpl: interrupted\n"), (-signum, ""), (0, "")), (delay_ms, status, err)
    assert sum(status == 130 for _, status, _ in outcomes) >= 4, outcomes


@pytest.mark.parametrize("mine", [b"my notes\n", b'{"mine": 1}', b"\xff\xfe" * 10])
def test_resume_never_replaces_a_users_file_under_a_chunks_name(tmp_path, mine):
    """Eighth probe: a user's file under a chunk's name (SW/chunks/00001.json)
    was recomputed over by --resume as "unreadable or truncated" (a plain
    sweep refuses it).  Refused now; a chunk cut short (it begins as every
    chunk does, or is empty) is still recomputed."""
    from tests.host.test_edges_final_probe import rpl

    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\nfreq = 1\n[grid]\namp = [0.1, 0.2]\n")
    args = ["sweep", "s.toml", "--out", "SW", "--workers", "1", "--chunk", "1"]
    assert rpl(*args, cwd=tmp_path)[0] == 0
    chunk = tmp_path / "SW" / "chunks" / "00001.json"
    whole = chunk.read_bytes()
    chunk.write_bytes(mine)
    code, out, err = rpl(*args, "--resume", cwd=tmp_path)
    assert code == 2 and "00001.json: is no chunk of a sweep" in err and err.count("\n") == 1, err
    assert chunk.read_bytes() == mine
    chunk.write_bytes(whole[: len(whole) // 2])  # cut short: recomputed
    code, out, err = rpl(*args, "--resume", cwd=tmp_path)
    rows = json.loads(chunk.read_text())["rows"]  # the same rows (the timing in it is the new run's)
    assert code == 0 and "recomputes 1 chunk(s)" in err and rows == json.loads(whole)["rows"], err


def test_a_recording_that_cannot_be_written_keeps_the_bye_line(tmp_path):
    """Eighth probe: a --record whose folder went away mid-session: the
    failure's line was the session's last, in place of its bye (what was
    uploaded, what records are gone).  The bye first, then the failure."""
    import shutil
    import subprocess
    import sys

    work, sub = tmp_path / "w", tmp_path / "sub"
    work.mkdir()
    sub.mkdir()
    child = subprocess.Popen([sys.executable, "-m", "nsklab.host.cli", "shell", "--workdir", str(work), "--speed",
                              "max", "--record", str(sub / "rec.rpl")], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)  # fmt: skip
    child.stdin.write("status\n")
    child.stdin.flush()
    while "t = " not in child.stdout.readline():
        pass
    shutil.rmtree(sub)
    out, err = child.communicate("quit\n", timeout=120)
    assert child.returncode == 2 and "rec.rpl: cannot be written" in err, (out, err)
    bye = [line for line in out.splitlines() if line.startswith("bye:")]
    assert len(bye) == 1 and "the session is NOT recorded" in bye[0], out


def test_a_refusal_quoting_a_huge_input_is_bounded(tmp_path):
    """Eighth probe: a script of one 900 000-character line was refused with
    the whole line in the message (900 086 bytes on standard error)."""
    from tests.host.test_edges_final_probe import rpl

    (tmp_path / "big.rpl").write_text("x" * 900_000 + "\n")
    code, out, err = rpl("shell", "--script", "big.rpl", cwd=tmp_path)
    assert code == 2 and err.count("\n") == 1 and len(err) < 2100 and "characters left out" in err, err[:300]


def test_a_link_to_a_standard_stream_through_a_folder_link_is_no_output(tmp_path):
    """Ninth probe: the eighth's fix followed a link's target as text, so a
    target through a folder link (x1 -> /dev/fd/1, /dev/fd a link to
    /proc/self/fd; p -> /proc) passed, and the link was replaced."""
    import subprocess
    import sys

    (tmp_path / "lk").mkdir()
    (tmp_path / "lk" / "p").symlink_to("/proc")
    (tmp_path / "x1").symlink_to("lk/p/self/fd/1")
    (tmp_path / "fd").symlink_to("/proc/self/fd")
    (tmp_path / "x2").symlink_to("fd/1")  # a relative target, as a /dev/stdout -> fd/1 of some systems
    for name in ("x1", "x2"):
        with open(tmp_path / "captured.txt", "w") as captured:
            done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "traj", "sin", "0.5", "1", "0.5", "1", "-o",
                                   name], cwd=tmp_path, stdout=captured, stderr=subprocess.PIPE, text=True,
                                  timeout=120)  # fmt: skip
        assert done.returncode == 2 and f"{name}: is a process's open file" in done.stderr, done.stderr
        assert (tmp_path / name).is_symlink() and not (tmp_path / f"{name}.1").exists()


@pytest.mark.parametrize("kind", ["script", "recording"])
def test_record_replaces_only_an_earlier_recording(tmp_path, kind):
    """Ninth probe: `--record mywork.rpl` replaced a user's own script (or
    notes, a CSV) of that name, no copy, unsaid.  Only a new file or an
    earlier recording of rpl shell is written over."""
    work = tmp_path / "w"
    work.mkdir()
    mine = tmp_path / "mywork.rpl"
    text = "type payload 1\nwait 1 s\n" if kind == "script" else "# rpl shell session recorded 2026-12-24\nwait 1 s\n"
    mine.write_text(text)
    code, out, err = piped_shell(work, b"quit\n", "--record", str(mine))
    if kind == "script":
        assert code == 2 and "exists and is no recording of rpl shell" in err and mine.read_text() == text, err
    else:
        assert code == 0 and mine.read_text().startswith("# rpl shell session recorded ") and mine.read_text() != text


def test_a_piped_last_line_without_newline_runs_and_quit_with_a_comment_quits(tmp_path):
    """Ninth probe: the piped shell dropped a last line without its newline
    unsaid (`printf 'status\\nset VF_kp1 5'`), and `quit # done` was ignored
    (the lines after it ran on)."""
    work = tmp_path / "w"
    work.mkdir()
    code, out, err = piped_shell(work, b"status\nget VF_kp1")
    assert code == 0 and "rpl> get VF_kp1" in out and "VF_kp1 = " in out.split("rpl> get VF_kp1")[-1], out
    code, out, err = piped_shell(work, b"quit # done\nset VF_kp1 7\nget VF_kp1\n")
    assert code == 0 and "rpl> set VF_kp1 7" not in out and "bye:" in out, out
