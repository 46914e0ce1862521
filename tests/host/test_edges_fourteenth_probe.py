"""The thirteenth probe's open cases and the fourteenth probe's findings,
each shown before it was mended."""

import os
import signal

import pytest

from tests.host.test_edges_final_probe import rpl
from tests.host.test_edges_tenth_probe import started_ignoring

SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM, "SIGHUP": signal.SIGHUP}


@pytest.mark.parametrize("name", sorted(SIGNALS))
def test_a_signal_while_the_entry_quiets_its_signals_changes_nothing(monkeypatch, name):
    """Thirteenth probe: a SIGTERM in the instructions after the entry's
    finally had ignored SIGINT, and before it ignored SIGTERM, was answered
    as Ctrl-C -- a KeyboardInterrupt raised out of the finally (Python's
    traceback, exit -2; 2 of 28 tries).  Here the signal lands just after
    the first of the entry's last settings, whichever that is."""
    from nsklab.host import cli, entry

    real_signal = signal.signal
    armed = []

    def setting(signum, handler):
        earlier = real_signal(signum, handler)
        if armed and handler == signal.SIG_IGN and not armed[0]:
            armed[0] = True
            os.kill(os.getpid(), SIGNALS[name])
        return earlier

    def command(argv):
        armed.append(False)
        return 0

    monkeypatch.setattr(signal, "signal", setting)
    monkeypatch.setattr(cli, "main", command)
    assert entry.main(["init", "x"]) == 0
    assert armed == [True]
    for signum in SIGNALS.values():
        assert signal.getsignal(signum) == signal.SIG_IGN, signum


@pytest.mark.parametrize("unit", ["\x1b", "\x1b\x1b[200~", "x\x1b\x1b\x1b"])
def test_a_pasted_run_of_escapes_is_two_escape_keys_and_never_held_whole(unit):
    """Thirteenth probe: a pasted blob of 100 000 lone ESCs held the terminal
    shell deaf for minutes -- the bound held every trailing ESC of a read,
    re-read the run at each read, and gave it to the parser in one block at
    the key flush, each ESC a key.  Now a run is cut to its last two: what
    is held stays small, and the parser gets at most two Escape keys a run."""
    from prompt_toolkit.input.vt100_parser import Vt100Parser

    from nsklab.host.shell import CSI_LONGEST, ESC_RUN_LONGEST, EscapeBound

    keys = []
    parser, bound = Vt100Parser(keys.append), EscapeBound()
    text = unit * 100_000
    for at in range(0, len(text), 1024):  # prompt-toolkit reads a terminal 1024 bytes at a time
        passed = bound.feed(text[at : at + 1024])
        assert "\x1b" * (ESC_RUN_LONGEST + 1) not in passed
        parser.feed(passed)
        assert len(bound._held) <= ESC_RUN_LONGEST + CSI_LONGEST + 3
    parser.feed(bound.flush())
    parser.flush()
    escapes = sum(1 for key in keys if key.data == "\x1b")
    assert escapes <= (2 if unit != "x\x1b\x1b\x1b" else 2 * 100_000)
    assert sum(1 for key in keys if key.data == "x") == (100_000 if unit.startswith("x") else 0)


def test_a_ctrl_c_raised_in_a_weakref_callback_still_ends_the_command(tmp_path):
    """Thirteenth probe: a Ctrl-C early in a sweep landed in an import's
    weakref callback, where Python cannot raise it: "Exception ignored in
    ...: KeyboardInterrupt", and the sweep ran to its end, exit 0.  The
    entry gives such a Ctrl-C again to the main thread: one line, 130."""
    import subprocess
    import sys

    program = """
import sys, weakref
import nsklab.host.cli as cli

class Module:
    pass

def command(argv):
    def callback(ref):
        raise KeyboardInterrupt  # the Ctrl-C's handler, run inside the callback
    module = Module()
    kept = weakref.ref(module, callback)
    del module
    for _ in range(10_000_000):  # the sweep going on
        pass
    print("ran to its end")
    return 0

cli.main = command
from nsklab.host import entry
sys.exit(entry.main(["sweep"]))
"""
    done = subprocess.run([sys.executable, "-c", program], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 130, (done.stdout, done.stderr)
    assert done.stderr == "rpl: interrupted\n" and "ran to its end" not in done.stdout


def test_other_exceptions_python_cannot_raise_are_still_said_by_python(tmp_path):
    import subprocess
    import sys

    program = """
import gc, sys
from nsklab.host.interrupts import keep_ctrl_c_raised_in_callbacks
keep_ctrl_c_raised_in_callbacks()

class Leaky:
    def __del__(self):
        raise ValueError("in a __del__")

Leaky()
gc.collect()
print("went on")
"""
    done = subprocess.run([sys.executable, "-c", program], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout == "went on\n"
    assert "Exception ignored" in done.stderr and "ValueError: in a __del__" in done.stderr


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A working folder with one upload (a.c, a.c.aaaref.c) and a trajectory t.tra."""
    folder = tmp_path_factory.mktemp("lab")
    assert rpl("init", cwd=folder)[0] == 0
    assert rpl("traj", "sin", "0.3", "2", "0.3", "2", "-o", "t.tra", cwd=folder)[0] == 0
    assert rpl("run", "--cycles", "1", "--out", "a.c", cwd=folder)[0] == 0
    return folder


@pytest.mark.parametrize(
    "args",
    [
        ["plot", "a.c/."],
        ["replay", "a.c/."],
        ["diff", "a.c/.", "a.c"],
        ["diff", "a.c", "a.c/"],
        ["identify", "oneshot", "--from-log", "a.c/."],
        ["run", "--cycles", "1", "--traj", "t.tra/."],
        ["run", "--cycles", "1", "--out", "b.c/."],
        ["run", "--cycles", "1", "--out", "b.c/.."],
        ["traj", "sin", "0.3", "2", "0.3", "2", "-o", "u.tra/."],
    ],
)
def test_a_file_named_with_a_trailing_dot_names_a_folder(lab, args):
    """Thirteenth probe (left in the README): --traj, plot, diff, replay and
    --from-log read "x.c/." as x.c, and `run --out x.c/.` wrote x.c --
    pathlib drops the trailing "/.".  Refused as a folder's name, nothing
    written."""
    before = sorted(p.name for p in lab.iterdir())
    code, out, err = rpl(*args, cwd=lab)
    assert code == 2, (code, err)
    said = ("names a folder, not a file", "give a file name for the upload", "is no file name; give the output a file")
    assert any(words in err for words in said), err
    assert sorted(p.name for p in lab.iterdir()) == before


@pytest.mark.parametrize("args", [["run", "--traj", ""], ["replay", " "], ["diff", "a.c", ""]])
def test_an_empty_file_name_is_no_file_name(lab, args):
    code, out, err = rpl(*args, cwd=lab)
    assert code == 2 and "is no file name; name a file" in err, err


def test_a_toml_spec_with_a_byte_order_mark_is_read(tmp_path):
    """Thirteenth probe (left): a spec saved by Notepad, a byte-order mark
    at its start, was "Invalid statement" (tomllib); one is skipped, as in
    JSON."""
    from nsklab.host.tomlinput import loads

    class Refused(Exception):
        pass

    assert loads("\ufeff[base]\ncycles = 2\n", "s.toml", "spec", Refused) == {"base": {"cycles": 2}}
    with pytest.raises(Refused, match="s.toml: starts with two byte-order marks"):
        loads("\ufeff\ufeff[base]\n", "s.toml", "spec", Refused)


@pytest.mark.parametrize(
    "args",
    [
        ["plot", "a\x1b[31mred\x07.c"],
        ["run", "--cycles", "1", "--traj", "q\x1b]0;title\x07.tra"],
        ["sweep", "s.toml", "--out", "o", "--dask", "h\x1b[2J:1"],
        ["traj", "circle", "-o", "missing/\x9bq"],
    ],
)
def test_a_control_character_in_a_name_is_shown_not_sent_to_the_terminal(lab, args):
    """Thirteenth probe (left): a file name or --dask address holding ESC or
    BEL was echoed raw in the refusal, and drove the terminal."""
    (lab / "s.toml").write_text("[base]\ncycles = 1\n")
    code, out, err = rpl(*args, cwd=lab)
    assert code == 2, err
    assert not any(c in err for c in "\x1b\x07\x9b") and ("\\x1b" in err or "\\x9b" in err), err


@pytest.mark.parametrize("option", ["--workers", "--chunk"])
def test_a_count_below_a_doubles_smallest_is_not_a_whole_number(lab, option):
    """Thirteenth probe (left): `--workers 1e-400` said "give 0 or a larger value", and 0 is no count of workers."""
    (lab / "s.toml").write_text("[base]\ncycles = 1\n")
    code, out, err = rpl("sweep", "s.toml", "--out", "o", option, "1e-400", cwd=lab)
    assert code == 2 and "'1e-400' is not a whole number" in err, err


def test_a_true_value_too_small_for_a_percentage_gives_the_difference():
    """Thirteenth probe (left): --true with 5e-324 (a double's smallest) put +inf% in the table."""
    from hypothesis import given
    from hypothesis import strategies as st

    from nsklab.host.identify.report import error_text

    assert error_text(1.0, 5e-324) == "+1 (true 4.94e-324)"
    assert error_text(1.1, 1.0) == "  +10.0%"

    @given(st.floats(-1e300, 1e300), st.floats(-1e300, 1e300))
    def finite(value, true):
        text = error_text(value, true)
        assert "inf" not in text and "nan" not in text, (value, true, text)

    finite()


@pytest.mark.parametrize("command", [["run", "--cycles", "4", "--speed", "2"],
                                     ["sweep", "s.toml", "--out", "sw", "--workers", "1", "--chunk", "1"]])  # fmt: skip
def test_a_command_started_ignoring_ctrl_c_keeps_ignoring_it_and_ends_on_sigterm(tmp_path, command):
    """Thirteenth probe (left): `rpl run &` in a script, which the shell
    starts with SIGINT ignored so that a Ctrl-C stops the script and not
    the job, was stopped by `kill -INT` (rpl's own handlers replaced the
    ignore).  It keeps ignoring Ctrl-C; SIGTERM still ends it as Ctrl-C
    would, a run between two ticks with what was saved kept."""
    import time

    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.toml").write_text('[base]\ncycles = 4000\n[grid]\ncontroller = ["PD", "CT", "ACD"]\n')
    child = started_ignoring(signal.SIGINT, command, tmp_path)  # as `rpl ARGS &` in a shell script
    try:
        time.sleep(3.0)  # past the imports and into the run
        os.killpg(child.pid, signal.SIGINT)
        time.sleep(1.5)
        assert child.poll() is None, child.communicate()
        os.killpg(child.pid, signal.SIGTERM)
        _, err = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
            child.wait()
    assert child.returncode == 130 and "Traceback" not in err, err
    if command[0] == "run":
        assert "interrupted" in err and (tmp_path / "aaact.c").exists(), err


def test_a_ctrl_c_as_the_entry_enters_its_last_step_changes_nothing(monkeypatch, capsys):
    """Fourteenth probe: a SIGTERM just after `rpl replay`'s verdict was
    answered as Ctrl-C as quiet_for_the_exit was entered, before its own
    try: Python's traceback, exit -2.  The entry's own loop catches it."""
    from nsklab.host import cli, entry, interrupts

    calls = []

    def quiet_entered_under_a_signal():
        calls.append(1)
        if len(calls) == 1:
            raise KeyboardInterrupt  # the handler, run at the function's first instruction
        interrupts.quiet_for_the_exit()

    monkeypatch.setattr(entry, "quiet_for_the_exit", quiet_entered_under_a_signal)
    monkeypatch.setattr(cli, "main", lambda argv: 0)
    assert entry.main(["replay", "aaact.c"]) == 0
    assert len(calls) == 2 and capsys.readouterr().err == ""
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN


def test_a_stop_signal_once_the_command_is_done_is_answered_by_nothing(monkeypatch):
    """Fourteenth probe: a SIGTERM answered as Ctrl-C while the entry ignored
    its signals raised KeyboardInterrupt outside every guard.  Once the
    entry marks the command done, SIGTERM and SIGHUP do nothing, whatever
    SIGINT's handler is then."""
    from nsklab.host import interrupts

    restore = interrupts.forward_stop_signals()
    try:
        interrupts.COMMAND_DONE = True
        os.kill(os.getpid(), signal.SIGTERM)
        sum(range(100_000))  # the handler runs here: nothing is raised
        interrupts.COMMAND_DONE = False
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            sum(range(100_000))
    finally:
        restore()


def test_a_reads_run_of_characters_is_one_key_and_an_alt_key_stays_one():
    """Fourteenth probe: a pasted 20 kB (prompt-toolkit's work is per key)
    held the terminal shell for seconds, the DSP's ticks seconds late; a
    pasted blob of 50 000 Alt-keys for 90 s.  A read's run of plain
    characters is now one key; the key after an Escape stays its own; past
    16 Escapes in a read they are dropped."""
    import types

    from prompt_toolkit.input.vt100_parser import Vt100Parser
    from prompt_toolkit.keys import Keys

    from nsklab.host.shell import ESCAPES_PER_READ, _paste_as_typed

    keys = []
    parser = Vt100Parser(keys.append)
    _paste_as_typed(types.SimpleNamespace(vt100_parser=parser))

    def typed(text):
        keys.clear()
        parser.feed(text)
        parser.flush()
        return [(k.key, k.data) for k in keys]

    assert typed("status\r") == [(Keys.BracketedPaste, "status"), (Keys.ControlM, "\r")]
    assert typed("s") == [("s", "s")]  # typed by hand: a key a read
    assert typed("\x1bsx") == [(Keys.Escape, "\x1b"), ("s", "s"), ("x", "x")]  # Alt-S, then x
    assert typed("ab\x1b[Acd") == [(Keys.BracketedPaste, "ab"), (Keys.Up, "\x1b[A"), (Keys.BracketedPaste, "cd")]
    flood = typed("\x1bx" * 1000)
    assert sum(1 for key, _ in flood if key == Keys.Escape) == ESCAPES_PER_READ
    assert "".join(data for key, data in flood if key != Keys.Escape) == "x" * 1000
    assert len(flood) < 3 * ESCAPES_PER_READ


@pytest.mark.slow
def test_a_long_paste_cleared_with_ctrl_u_leaves_the_next_command_and_the_ticks(tmp_path):
    """Fourteenth probe: 20 000 pasted characters, then Ctrl-U and a command:
    the command was dropped with the overlong line; and such a paste held
    the DSP's ticks for seconds.  Now the cleared line is a new line, and
    the paste is a few keys."""
    from tests.host.test_shell import expect_drawn, spawn_shell

    child = spawn_shell("--workdir", str(tmp_path), "--speed", "1", timeout=30)
    try:
        child.expect("press F12 before", timeout=60)
        for paste, name in (("x" * 20_000, "VF_kp1 = 2040"), ("\x1bx" * 10_000, "VF_kp2 = ")):
            child.send(paste + "\x15" + f"get {name.split()[0]}\r")
            assert expect_drawn(child, name, timeout=20), child.drawn[0][-2000:]
        child.send("quit\r")
        child.expect(r"bye: .*ticks late by more than a tick \(worst ([0-9.]+) ms\)", timeout=30)
        assert float(child.match.group(1)) < 1000, child.match.group(0)
    finally:
        child.close(force=True)


def test_a_json_file_with_two_byte_order_marks_is_said_in_our_words(tmp_path):
    """Fourteenth probe: two BOMs gave json's "decode using utf-8-sig"."""
    from nsklab.traj import LabFileError
    from nsklab.traj.safefile import read_json

    (tmp_path / "bb.json").write_text("\ufeff\ufeff{}", encoding="utf-8")
    with pytest.raises(LabFileError, match="bb.json: starts with two byte-order marks; save it as UTF-8"):
        read_json(tmp_path / "bb.json", 1000, 8)
    (tmp_path / "b.json").write_text("\ufeff{}", encoding="utf-8")
    assert read_json(tmp_path / "b.json", 1000, 8) == {}


@pytest.mark.parametrize("fault", ["resolver1:quantise=1e-310@0", "dac1:quantise=5e-324", "motor1:quantise=1e-7"])
def test_a_quantise_step_too_small_to_round_by_is_refused(lab, fault):
    """Fourteenth probe: a subnormal quantise step passed the check (> 0) and
    stopped the run with Python's "cannot convert float infinity to integer"."""
    code, out, err = rpl("run", "--cycles", "1", "--no-upload", "--fault", fault, cwd=lab)
    assert code == 2 and "takes a step from 1e-6 to 1e9" in err, err


def test_a_refused_init_force_writes_none_of_the_set(tmp_path):
    """Fourteenth probe: `rpl init --force` with traj.tra a FIFO refused it,
    having rewritten address.c and addresss.c first (an edited gain lost)."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    edited = (tmp_path / "addresss.c").read_text().replace("2040", "1234")
    (tmp_path / "addresss.c").write_text(edited)
    (tmp_path / "traj.tra").unlink()
    os.mkfifo(tmp_path / "traj.tra")
    code, out, err = rpl("init", "--force", ".", cwd=tmp_path)
    assert code == 2 and "traj.tra: is a FIFO" in err, err
    assert (tmp_path / "addresss.c").read_text() == edited


def test_a_refused_oneshot_leaves_no_lab_files_in_its_experiment_folder(tmp_path):
    """Fourteenth probe: a FIFO as DIR/experiment/aaact.c was refused after
    the experiment's aaa.c, addresss.c and traj.tra were written beside it."""
    (tmp_path / "io" / "experiment").mkdir(parents=True)
    os.mkfifo(tmp_path / "io" / "experiment" / "aaact.c")
    code, out, err = rpl("identify", "oneshot", "--link", "1", "--out", "io", cwd=tmp_path)
    assert code == 2 and "aaact.c: is a FIFO" in err, err
    assert sorted(p.name for p in (tmp_path / "io" / "experiment").iterdir()) == ["aaact.c"]


@pytest.mark.parametrize(
    "args, said",
    [
        (["run", "--cycles", "1", "--plant-friction", ""], "'' is no file name"),
        (["run", "--cycles", "1", "--friction-params", ""], "'' is no file name"),
        (["identify", "oneshot", "--link", "1", "--true", ""], "'' is no file name"),
        (["run", "--cycles", "1", "--workdir", ""], "'' is no folder name"),
        (["sweep", "s.toml", "--out", "o", "--workdir", " "], "' ' is no folder name"),
    ],
)
def test_an_empty_name_is_refused_not_taken_as_not_given(lab, args, said):
    """Fifteenth probe: `--plant-friction ''`, `--friction-params ''` and
    `--true ''` ran as if not given, `--workdir ''` in the current folder,
    while `--traj ''` was refused: a script's empty variable went unsaid."""
    before = sorted(p.name for p in lab.iterdir())
    code, out, err = rpl(*args, cwd=lab)
    assert code == 2 and said in err, err
    assert sorted(p.name for p in lab.iterdir()) == before


def test_a_path_too_deep_for_makedirs_is_refused_in_one_line(tmp_path):
    """Fifteenth probe: `rpl init` (run --workdir, sweep --out, identify
    --out, plot --out) with a path of 1100 folders, 2.2 kB and legal, was
    os.makedirs' RecursionError, exit 70."""
    deep = "k/" * 1100 + "o"
    code, out, err = rpl("init", deep, cwd=tmp_path)
    assert code == 2 and "a path of 1101 folders, too deep to make; give a shorter one" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_text_quoting_a_name_that_is_not_utf8_is_written_with_its_bytes(tmp_path):
    """Fifteenth probe: identified.md naming an --out folder `id\\xff` (a
    Latin-1 name, decoded by Python as a surrogate) was a UnicodeEncodeError,
    exit 70, the fit lost.  The name is written as its own bytes."""
    from nsklab.traj.atomic import write_text

    name = os.fsdecode(b"id\xff")
    write_text(tmp_path / "identified.md", f"# results in {name}\n")
    assert (tmp_path / "identified.md").read_bytes() == b"# results in id\xff\n"


def test_ctrl_u_after_an_overlong_line_reset_to_empty_takes_the_next_command(tmp_path):
    """Fifteenth probe: a pasted line that passed MAX_LINE exactly at a read's
    end left the line empty; Ctrl-U then changed nothing and the command
    typed after it was dropped with the overlong line."""
    from nsklab.host.lab.pc import LabPC, init_workdir
    from nsklab.host.shell import MAX_LINE
    from tests.host.test_shell import run_app

    init_workdir(tmp_path)
    log, code = run_app(LabPC(tmp_path, speed=50.0), ["x" * (MAX_LINE + 1), "\x15get VF_kp1\r"])
    assert code == "bye" and any(line.startswith("VF_kp1 = 2040") for line in log), log[-10:]


def test_a_ctrl_c_as_the_runs_table_is_written_is_said_as_after_its_last_tick(lab, monkeypatch):
    """Fifteenth probe: a SIGTERM just after `rpl run`'s table (21 of 40
    tries) was a bare "rpl: interrupted": the run's handler was put back
    before its report.  It stays till the report is out."""
    from nsklab.host import cli

    real = cli._run_text

    def written_under_a_ctrl_c(result, args):
        os.kill(os.getpid(), signal.SIGINT)
        sum(range(100_000))  # the handler runs here
        return real(result, args)

    monkeypatch.setattr(cli, "_run_text", written_under_a_ctrl_c)
    code, out, err = rpl("run", "--cycles", "1", "--no-upload", cwd=lab)
    assert code == 130 and "interrupted after the run's last tick: the run is complete" in err, err
    assert "2-norm" in out
