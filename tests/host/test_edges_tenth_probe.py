"""The left items of the ninth probe, and the tenth probe's findings: each
case the way a user met it, before its fix."""

from __future__ import annotations

import pytest

from tests.host.test_edges_final_probe import rpl


@pytest.mark.parametrize("key", ["plant_friction", "friction_params"])
@pytest.mark.parametrize(("content", "said"), [(None, "no such file"), ("junk\n", "not valid JSON"),
                                               ("[1, 2]\n", "pf.json")])  # fmt: skip
def test_a_friction_file_a_sweep_spec_names_is_refused_naming_the_spec(tmp_path, key, content, said):
    """Ninth probe (left): a spec's plant_friction file that is not there or
    not LuGre parameters said "rpl: ./pf.json:1: not valid JSON", naming no spec."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    if content is not None:
        (tmp_path / "pf.json").write_text(content)
    (tmp_path / "s.toml").write_text(f'[base]\ncycles = 1\n{key} = "pf.json"\n[grid]\ncontroller = ["PD", "CT"]\n')
    code, out, err = rpl("sweep", "s.toml", "--out", "o", cwd=tmp_path)
    assert code == 2 and err.startswith(f"rpl: s.toml: [base] {key} = ") and said in err, err
    assert "pf.json" in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def test_oneshot_refuses_an_experiment_folder_a_plain_run_uploaded(tmp_path):
    """Ninth probe (left): D/experiment holding an `rpl run` lab folder was
    taken for an earlier oneshot experiment (its aaact.c.json) and its aaa.c,
    addresss.c, traj.tra replaced; oneshot's own folder is known by its
    excitation (traj.tra.json names the oneshot generator)."""
    place = tmp_path / "D" / "experiment"
    place.mkdir(parents=True)
    assert rpl("init", cwd=place)[0] == 0
    assert rpl("run", "--cycles", "1", cwd=place)[0] == 0
    before = {p.name: p.read_bytes() for p in place.iterdir()}
    code, out, err = rpl("identify", "oneshot", "--out", "D", cwd=tmp_path)
    assert code == 2 and err.count("\n") == 1 and "D/experiment: " in err and "oneshot" in err, err
    assert {p.name: p.read_bytes() for p in place.iterdir()} == before


def test_an_earlier_oneshot_experiment_folder_is_taken_again(tmp_path):
    """Its own folder, even one cut before its upload (traj.tra.json is written
    first), is oneshot's to write again."""
    from nsklab.host.identify import oneshot
    from nsklab.host.identify.report import _check_experiment_folder
    from nsklab.traj.tra import write_tra

    place = tmp_path / "experiment"
    oneshot.run_experiment(place)
    _check_experiment_folder(place)
    cut = tmp_path / "cut"
    cut.mkdir()
    write_tra(cut / "traj.tra", oneshot.design())
    _check_experiment_folder(cut)


@pytest.mark.parametrize("lost", ["worker", "cluster"])
def test_a_sweep_lost_before_any_point_finished_says_nothing_is_kept(tmp_path, monkeypatch, lost):
    """Ninth probe (left): a worker killed before any chunk finished said
    "the 0 points finished are kept in o/chunks", a folder the sweep had
    just removed."""
    from concurrent.futures.process import BrokenProcessPool

    from nsklab.host.batch import sweep

    def engine(workers, dask):
        def run_all(payloads):
            raise BrokenProcessPool("gone") if lost == "worker" else sweep.DaskLost("the scheduler went away")
            yield

        return run_all, lambda abandon=False: None

    monkeypatch.setattr(sweep, "_engine", engine)
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\n[grid]\ncontroller = ["PD", "CT"]\n')
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", cwd=tmp_path)
    assert code == 130 and err.count("\n") == 1 and "no point had finished" in err and "kept in" not in err, err
    assert not (tmp_path / "o").exists()


def test_show_prints_a_folder_name_that_is_not_utf8_or_printable_as_a_pasteable_word(tmp_path):
    """Ninth probe (left): --show printed a working folder named b'w\\xff\\x1b[31m'
    as `'.../w\\udcff<ESC>[31m'`: a word no shell reads back as the name, and a
    terminal escape sent to the screen.  Such a word is bash's $'...' now."""
    import os
    import shutil
    import subprocess

    work = tmp_path / os.fsdecode(b"w\xff\x1b[31m")
    work.mkdir()
    assert rpl("init", cwd=work)[0] == 0
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\n[grid]\ncontroller = ["PD", "CT"]\n')
    assert rpl("sweep", "s.toml", "--out", "sw", "--workdir", os.fsdecode(work.name), "--workers", "1",
               cwd=tmp_path)[0] == 0  # fmt: skip
    code, out, err = rpl("sweep", "sw", "--show", "0", cwd=tmp_path)
    assert code == 0 and out.isascii() and out.strip().isprintable(), repr(out)
    if shutil.which("bash"):
        words = subprocess.run(["bash", "-c", 'f() { printf "%s\\0" "$@"; }; f ' + out.strip()], capture_output=True,
                               check=True).stdout.split(b"\0")[:-1]  # fmt: skip
        assert words[-2:] == [b"--workdir", os.fsencode(work)] and words[:2] == [b"rpl", b"run"], words


def _surrogate_escaped(data: bytes) -> str:
    import os

    return os.fsdecode(data)


@pytest.mark.skipif(__import__("shutil").which("bash") is None, reason="reads the line back with bash")
def test_pasteable_words_read_back_as_themselves_in_bash():
    """Any file-name bytes (no NUL), as --show prints them, are the same
    bytes once bash reads the line."""
    import os
    import subprocess

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from nsklab.host.batch.sweep import pasteable

    @settings(max_examples=60, deadline=None)
    @given(st.lists(st.binary(min_size=1, max_size=12).filter(lambda b: b"\0" not in b), min_size=1, max_size=4))
    def round_trip(names):
        words = ["rpl", "run", *map(_surrogate_escaped, names)]
        line = pasteable(words)
        assert "\x1b" not in line and "\n" not in line
        back = subprocess.run(["bash", "-c", 'f() { printf "%s\\0" "$@"; }; f ' + line], capture_output=True,
                              check=True).stdout.split(b"\0")[:-1]  # fmt: skip
        assert back == [os.fsencode(w) for w in words], (line, names)

    round_trip()


def test_a_traj_tra_number_is_read_as_fscanf_reads_it_into_a_float():
    """Ninth probe (left, a decision): traj.tra took 3.4028235e38 and 1e-46,
    which --set refuses; the lab PC's fscanf("%f") reads them as FLT_MAX and
    0, and so does the emulator; 3.5e38, beyond a float, stays refused."""
    import numpy as np

    from nsklab.traj import LabFileError
    from nsklab.traj.tra import parse_tra

    rows = parse_tra("3.4028235e38 1e-46 0 0 0 0\n")
    assert rows[0, 0] == np.finfo(np.float32).max and rows[0, 1] == 0
    with pytest.raises(LabFileError, match="traj.tra:1: 3.5e38 is beyond float32"):
        parse_tra("3.5e38 0 0 0 0 0\n")


def started_ignoring(signum, args, cwd):
    """`rpl ARGS` through the console command, started with `signum`
    ignored, in a process group of its own (a terminal's hang-up goes to the
    group; to signal it alone)."""
    import signal
    import subprocess
    import sys
    from pathlib import Path

    launcher = Path(sys.executable).with_name("rpl")
    return subprocess.Popen([str(launcher), *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signum, signal.SIG_IGN))  # fmt: skip


def _started_ignoring_sighup(args, cwd):
    """`rpl ARGS` started as `nohup rpl ARGS` starts it: SIGHUP ignored."""
    import signal

    return started_ignoring(signal.SIGHUP, args, cwd)


@pytest.mark.parametrize("command", [["run", "--cycles", "3", "--speed", "1", "--no-upload"],
                                     ["sweep", "s.toml", "--out", "sw", "--workers", "2", "--chunk", "1"]])  # fmt: skip
def test_a_command_started_under_nohup_keeps_ignoring_the_hang_up(tmp_path, command):
    """Tenth probe (a loss): `nohup rpl run ... &`, then the terminal closed:
    rpl had replaced nohup's SIG_IGN with its Ctrl-C answer, and the run the
    user protected ended at the hang-up (exit 130).  An inherited ignore of
    SIGHUP (or SIGTERM) is kept, in a sweep's workers too; Ctrl-C still ends
    the command."""
    import os
    import signal
    import time

    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.toml").write_text('[base]\ncycles = 2000\n[grid]\ncontroller = ["PD", "CT", "ACD", "ACS"]\n')
    child = _started_ignoring_sighup(command, tmp_path)
    try:
        time.sleep(4.0)  # past the imports and into the run (a sweep's workers started)
        assert child.poll() is None, child.communicate()
        os.killpg(child.pid, signal.SIGHUP)
        time.sleep(1.5)
        assert child.poll() is None, child.communicate()
        os.killpg(child.pid, signal.SIGINT)
        _, err = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
            child.wait()
    assert child.returncode == 130 and "rpl: interrupted" in err and "ended abruptly" not in err, err


def test_rpl_traj_never_writes_over_the_shells_history(tmp_path):
    """Tenth probe: `rpl traj ... -o .rpl_history` moved the user's history
    to .rpl_history.1 and made a trajectory the next shell's history."""
    from nsklab.host.lab.pc import HISTORY_NAME
    from nsklab.host.shell.history import NAME

    assert HISTORY_NAME == NAME
    (tmp_path / NAME).write_text("set VF_kp1 2040\n")
    code, out, err = rpl("traj", "sin", "0.3", "2", "0.3", "2", "-o", NAME, cwd=tmp_path)
    assert code == 2 and err.startswith(f"rpl: {NAME}: is the shell's typed-line history") and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [NAME] and (tmp_path / NAME).read_text() == "set VF_kp1 2040\n"


@pytest.mark.parametrize(("after", "extra", "said"), [
    (1, [], "nothing had been saved yet: nothing uploaded"),
    (1, ["--no-upload"], "nothing written (--no-upload)"),
    (29, [], "what was saved is kept in aaact.c"),
])  # fmt: skip
def test_an_interrupted_run_says_what_it_kept(tmp_path, monkeypatch, after, extra, said):
    """Tenth probe: a run interrupted in its homing or warm-up said "what was
    saved is kept" with nothing saved, and nothing written."""
    from nsklab.host.lab import pc

    real = pc.run
    asked = {"n": 0}

    def ctrl_c_after(n):
        asked["n"] += 1
        return asked["n"] > n

    monkeypatch.setattr(pc, "run", lambda spec, workdir, progress=None, interrupted=None: real(
        spec, workdir, progress=progress, interrupted=lambda: ctrl_c_after(after)))  # fmt: skip
    assert rpl("init", cwd=tmp_path)[0] == 0
    code, out, err = rpl("run", "--cycles", "2", "--warmup", "1", *extra, cwd=tmp_path)
    assert code == 130 and said in err and err.count("\n") == 1, err
    assert (tmp_path / "aaact.c").exists() == (after > 1)


@pytest.mark.parametrize("value", ["1e-400", "-1e-4000", "0.0000001e-320"])
@pytest.mark.parametrize("where", ["--set", "addresss.c", "shell"])
def test_a_number_below_a_doubles_smallest_is_refused_not_stored_as_0(tmp_path, value, where):
    """Tenth probe: `--set VF_kp1=1e-46` was refused ("would be stored as 0")
    but 1e-400, which a double cannot hold either, was taken as 0 unsaid (on
    the command line, in addresss.c and typed in the shell)."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    if where == "shell":
        from tests.host.test_edges_eighth_probe import piped_shell

        code, out, err = piped_shell(tmp_path, f"set VF_kp1 {value}\nget VF_kp1\nquit\n".encode())
        assert code == 0 and "below a double's smallest" in out + err and "VF_kp1 = 2040" in out, out + err
        return
    if where == "addresss.c":
        params = tmp_path / "addresss.c"
        params.write_text(params.read_text().replace("0x0003002C; 2040", f"0x0003002C; {value}"))
        args = ["run", "--dry-run"]
    else:
        args = ["run", "--dry-run", "--set", f"VF_kp1={value}"]
    code, out, err = rpl(*args, cwd=tmp_path)
    assert code == 2 and "below a double's smallest" in err and err.count("\n") == 1, err
    assert (where != "addresss.c") or "addresss.c:45" in err, err


def test_underflows_is_exactly_a_nonzero_decimal_read_as_0():
    from fractions import Fraction

    from hypothesis import given
    from hypothesis import strategies as st

    from nsklab.traj.cformat import underflows

    @given(st.from_regex(r"[+-]?(?:[0-9]{1,4}\.?[0-9]{0,4}|\.[0-9]{1,4})(?:[eE][+-]?[0-9]{1,4})?", fullmatch=True))
    def check(text):
        mantissa, _, exponent = text.lower().partition("e")
        exact = Fraction(mantissa) != 0  # the decimal's own value is nonzero
        assert underflows(text, float(text)) == (exact and float(text) == 0.0), text

    check()


@pytest.mark.parametrize("kind", ["sweep", "faults"])
def test_a_toml_number_below_a_doubles_smallest_is_refused(tmp_path, kind):
    """Tenth probe: `[base] set = {VF_kp1 = 1e-400}` ran with the gain 0,
    where 1e-46 was refused."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    if kind == "sweep":
        (tmp_path / "s.toml").write_text('[base]\ncycles = 1\nset = {VF_kp1 = 1e-400}\n[grid]\ncontroller = ["PD"]\n')
        args = ["sweep", "s.toml", "--out", "o"]
    else:
        (tmp_path / "s.toml").write_text('[[fault]]\ntarget = "dac1"\nkind = "bias"\nvalue = 1e-400\nat = 1.0\n')
        args = ["run", "--dry-run", "--faults", "s.toml"]
    code, out, err = rpl(*args, cwd=tmp_path)
    assert code == 2 and err.startswith("rpl: s.toml: 1e-400 is below a double's smallest"), err
    assert err.count("\n") == 1 and not (tmp_path / "o").exists(), err


@pytest.mark.parametrize("fault", ["dac1:bias=+5@1", "dac1:bias=5@+1", "dac1:bias=5,+1@1"])
def test_a_plus_signed_fault_value_says_why_it_is_refused(tmp_path, fault):
    """Tenth probe: `--fault dac1:bias=+5@1` got the generic "write
    TARGET:KIND[=VALUE]..." line; a '+' there is FOR's mark."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    code, out, err = rpl("run", "--dry-run", "--fault", fault, cwd=tmp_path)
    assert code == 2 and "a '+' begins FOR" in err and err.count("\n") == 1, err
    assert rpl("run", "--dry-run", "--fault", "dac1:bias=5@1", cwd=tmp_path)[0] == 0


@pytest.mark.parametrize("link", ["loop", "dangling"])
def test_diff_says_a_link_that_leads_nowhere_is_one(tmp_path, link):
    """Tenth probe: `rpl diff up.c loop1` said "loop1: no such file"."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0
    (tmp_path / "l").symlink_to("l" if link == "loop" else "nosuch")
    code, out, err = rpl("diff", "aaact.c", "l", cwd=tmp_path)
    assert code == 2 and err == "rpl: l: a symlink that leads nowhere (a loop, or a missing target)\n", err


@pytest.mark.slow
def test_a_lone_escape_then_a_typed_command_is_no_alt_key(tmp_path):
    """Tenth probe: Esc pressed alone (a "cancel" reflex), then `status`
    typed a second later, was Alt-S ("stay": the run in progress ended) and
    the command `tatus`.  A lone Esc is a key on its own after about 0.8 s
    (prompt-toolkit's 0.5 s flush, then 0.3 s for its key), not 1.5 s."""
    import time

    from tests.host.test_shell import expect_drawn, spawn_shell

    child = spawn_shell("--workdir", str(tmp_path), timeout=30)
    try:
        child.expect("press F12 before", timeout=60)
        child.send("\x1b")
        time.sleep(1.3)
        child.send("status\r")
        assert expect_drawn(child, "s, controller"), child.drawn[0][-2000:]
        assert "stay" not in child.drawn[0] and "unknown command" not in child.drawn[0], child.drawn[0][-2000:]
        child.send("\x1bs")  # Alt-S as a terminal sends it: still the key
        assert expect_drawn(child, "stay: zero torque"), child.drawn[0][-2000:]
        child.send("quit\r")
        child.expect("bye")
    finally:
        child.close(force=True)


def test_a_ctrl_c_held_over_a_sweeps_outputs_says_they_were_written(tmp_path, monkeypatch):
    """Tenth probe: a SIGTERM while `rpl report` drew its figures was
    answered once the report was written whole, then said only "rpl:
    interrupted": now it says what was written (the sweep's and
    identify's outputs are held the same way)."""
    import os
    import signal

    from nsklab.host.batch import sweep

    real = sweep.write_text

    def write_text(path, text):
        if str(path).endswith("results.csv"):
            os.kill(os.getpid(), signal.SIGINT)  # a Ctrl-C as the outputs are written
        return real(path, text)

    monkeypatch.setattr(sweep, "write_text", write_text)
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\n[grid]\ncontroller = ["PD", "CT"]\n')
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", cwd=tmp_path)
    assert code == 130 and err == "rpl: interrupted after the sweep was done: o/results.csv and sweep.json written " \
        "whole\n", err  # fmt: skip
    assert (tmp_path / "o" / "results.csv").exists() and (tmp_path / "o" / "sweep.json").exists()


def test_a_hold_cut_by_an_error_says_nothing_was_written_whole():
    """held_sigint(done): `done` is said only when its block ran to its end."""
    import os
    import signal

    from nsklab.host.interrupts import InterruptedAfter, held_sigint

    with pytest.raises(InterruptedAfter, match="all written"):
        with held_sigint("all written"):
            os.kill(os.getpid(), signal.SIGINT)
    with pytest.raises(KeyboardInterrupt) as caught:
        with held_sigint("all written"):
            os.kill(os.getpid(), signal.SIGINT)
            raise OSError("disk full")
    assert not isinstance(caught.value, InterruptedAfter)


@pytest.mark.slow
def test_a_very_long_escape_sequence_typed_in_the_terminal_holds_nothing(tmp_path):
    """Tenth probe (a hang): `ESC [` + 5000 digits + `~` typed or pasted (a
    garbled paste, a stuck key) held the terminal shell for minutes, the
    DSP's ticks starved (prompt-toolkit's parser is cubic in a sequence's
    length).  A CSI longer than any a terminal sends is dropped."""
    from tests.host.test_shell import expect_drawn, spawn_shell

    child = spawn_shell("--workdir", str(tmp_path), timeout=30)
    try:
        child.expect("press F12 before", timeout=60)
        for garbled in (
            "\x1b[" + "1" * 5000 + "~",
            "\x1b[\x1b[200~" + "9" * 5000 + "~",
            "\x1b[\x1b[201~" + "9" * 4000 + "~",
            "\x1b[" + "\uff19" * 4000 + "~",  # fullwidth digits: prompt-toolkit's \d takes them
            "\x1b\x1b[" + "4" * 40 + "m[" + "9" * 5000 + "~",  # the twelfth: an ESC before a dropped CSI
        ):
            child.send(garbled + "\r")  # the eleventh probe: a paste mark inside rejoined the halves into one
            child.send("status\r")
            assert expect_drawn(child, "s, controller", timeout=15), child.drawn[0][-2000:]
        child.send("quit\r")
        child.expect("bye", timeout=30)
    finally:
        child.close(force=True)


def test_the_escape_bound_drops_only_overlong_sequences_however_the_reads_split():
    """What a terminal sends (keys, a mouse report, a cursor-position report,
    plain text) reaches the parser as it came, whatever the reads' split; the
    paste marks are dropped, a run of ESCs cut to two (the thirteenth probe),
    and then every overlong CSI, its final byte too (the eleventh probe: a
    mark inside one rejoined its halves)."""
    import re

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from nsklab.host.shell import PASTE_MARKS, EscapeBound

    pieces = st.sampled_from(["a", "status\r", "\x1b[A", "\x1b[1;5C", "\x1b[<0;123;45M", "\x1b[12;80R", "\x1b",
                              "\x1bs", "\x1b[" + "9" * 40 + "~", "\x1b[" + "1;" * 30 + "m", "[", "~", "9" * 20, "2",
                              "0~", "[" + "9" * 40, "\x1b\x1b", *PASTE_MARKS])  # fmt: skip
    body, final = r"[\x30-\x3f\x20-\x2f]", r"[\x40-\x7e]"
    dropped = re.compile(
        rf"\x1b*\x1b\[{body}{{33,}}{final}?|\x1b*\x1b\[{body}{{0,32}}(?=[^\x20-\x7e])"
    )  # overlong or cut,
    # with the ESCs just before it

    def fed(text, cuts):
        bound, got, at = EscapeBound(), [], 0
        for cut in sorted(c % (len(text) + 1) for c in cuts) + [len(text)]:
            got.append(bound.feed(text[at:cut]))
            at = max(at, cut)
        return "".join(got) + bound.flush()

    @settings(max_examples=600, deadline=None)
    @given(st.lists(pieces, max_size=12), st.lists(st.integers(0, 400), max_size=6))
    def check(parts, cuts):
        text = "".join(parts)
        got = fed(text, cuts)
        assert not any(mark in got for mark in PASTE_MARKS), (parts, cuts)  # the parser never pastes
        assert not re.search(rf"\x1b\[{body}{{33,}}", got), (parts, cuts)  # nor meets an overlong CSI
        if not any(mark in text for mark in PASTE_MARKS) or not cuts:  # marks split by reads: dropped as they come
            unmarked = text
            while any(mark in unmarked for mark in PASTE_MARKS):
                for mark in PASTE_MARKS:
                    unmarked = unmarked.replace(mark, "")
            assert got == dropped.sub("", re.sub("\x1b{3,}", "\x1b\x1b", unmarked)), (parts, cuts)

    check()


def test_a_stop_signal_after_the_command_is_done_is_ignored_as_ctrl_c_is(tmp_path, monkeypatch):
    """Tenth probe: SIGTERM or SIGHUP in the interpreter's exit, after a
    complete command's last line, ended it by the signal (exit 143, 129).
    Eleventh: a Python handler there is no answer (the interpreter's
    finalisation puts the system's back first): they are ignored, as SIGINT."""
    import signal

    from nsklab.host import entry

    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    monkeypatch.chdir(tmp_path)
    try:
        assert entry.main(["traj", "sin", "0.3", "2", "0.3", "2", "-o", "t.tra"]) == 0
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            assert signal.getsignal(signum) == signal.SIG_IGN, signum
        assert (tmp_path / "t.tra").exists()
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)


def test_an_integer_variables_huge_float_is_said_as_given(tmp_path):
    """Tenth probe: `--set iSave=1e39` said "999999999999999939709166371603178586112 is out of range"."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    code, out, err = rpl("run", "--dry-run", "--set", "VI_PTS=1e39", cwd=tmp_path)
    assert code == 2 and "VI_PTS is a 32-bit int: 1e+39 is out of range (-2147483648 to 2147483647)" in err, err


@pytest.mark.parametrize("name", ["x.c/", "sub/"])
def test_an_upload_named_with_a_trailing_slash_needs_a_file_name(tmp_path, name):
    """Tenth probe: `upload x.c/` said "x.c/.aaaref.c: the folder x.c does
    not exist", a file the user never named."""
    from tests.host.test_edges_eighth_probe import piped_shell

    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "sub").mkdir()
    code, out, err = rpl("run", "--cycles", "1", "--out", name, cwd=tmp_path)
    assert code == 2 and err.count("\n") == 1 and "file name" in err and "aaaref" not in err, err
    code, out, err = piped_shell(tmp_path, f"upload {name}\nquit\n".encode())
    said = [line for line in out.splitlines() if line.startswith(name)]
    assert code == 0 and len(said) == 1 and "the upload needs a file name" in said[0] and "aaaref" not in out, out


def test_a_piped_shell_never_recalls_an_earlier_sessions_line(tmp_path):
    """Tenth probe: Up (ESC [ A) in piped input recalled the last line of an
    earlier session's .rpl_history -- `quit` -- and every later piped line
    was dropped.  A piped session recalls its own lines only (they are still
    added to the file)."""
    from tests.host.test_edges_eighth_probe import piped_shell

    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / ".rpl_history").write_text("\n# 2026-12-24 07:00:00\n+quit\n")
    code, out, err = piped_shell(tmp_path, b"\x1b[A\nget VF_kp1\nstatus\nquit\n")
    assert code == 0 and "VF_kp1 = 2040" in out, out + err
    assert "+get VF_kp1" in (tmp_path / ".rpl_history").read_text()


@pytest.mark.parametrize("kind", ["sweep", "faults"])
@pytest.mark.parametrize(("body", "said"), [
    ("x = " + "[" * 1000 + "]" * 1000 + "\n", "nested too deep"),
    ("x = " + "{a=" * 3000 + "1" + "}" * 3000 + "\n", "nested too deep"),
    ("[base]\ncycles = 1\n" + "a." * 100000 + "b = 1\n", "a key of more than 8 dotted parts"),
    ('x = {"' + '"."'.join(["k"] * 5000) + '" = 1}\n', "a key of more than 8 dotted parts"),
    ('"\\"".' * 40000 + "b = 1\n", "a key of more than 8 dotted parts"),  # quoted parts holding an escaped quote
    ("[base]\ncycles = 1\n[" + ".".join(["h"] * 63) + "]\n" + "".join(".".join(["a"] * 62) + f".k{i} = 1\n"
                                                              for i in range(7000)), "a key of more than 8 dotted"),
])  # fmt: skip
def test_a_toml_file_tomllib_answers_badly_is_one_line_at_once(tmp_path, kind, body, said):
    """Tenth probe: a fault plan nested 1000 deep was an internal error
    (RecursionError, exit 70; the sweep reader had the guard), and a spec or
    plan with one dotted key of 100 000 parts (200 kB) ran for minutes in
    tomllib.  Eleventh probe: quoted parts holding an escaped quote passed the
    tenth's check, and 7 000 keys under a 63-part header took 35 s."""
    import time

    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.toml").write_text(body)
    args = ["sweep", "s.toml", "--out", "o"] if kind == "sweep" else ["run", "--dry-run", "--faults", "s.toml"]
    started = time.monotonic()
    code, out, err = rpl(*args, cwd=tmp_path)
    assert code == 2 and err.startswith(f"rpl: s.toml: not a TOML {'spec' if kind == 'sweep' else 'fault plan'} (")
    assert said in err and err.count("\n") == 1, err
    assert time.monotonic() - started < 30  # a bound on the case, not a speed figure: it ran for minutes


def test_a_spec_setting_sixty_thousand_unknown_names_is_refused_at_once(tmp_path):
    """Tenth probe: `[base] set = {a0 = 1, ..., a59999 = 1}` took 57 s before
    "no parameter 'a0'": each name's type check built the close-matches hint."""
    import time

    assert rpl("init", cwd=tmp_path)[0] == 0
    names = ", ".join(f"a{i} = 1" for i in range(60000))
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\nset = {" + names + "}\n")
    started = time.monotonic()
    code, out, err = rpl("sweep", "s.toml", "--out", "o", cwd=tmp_path)
    assert code == 2 and "no parameter 'a0'" in err and err.count("\n") == 1, err
    assert time.monotonic() - started < 30  # a bound on the case (it took a minute), not a speed figure


@pytest.mark.parametrize(("member", "line", "column", "value"), [("aaaref.c", 5, 1, "1e39"),
                                                                  ("aaact.c", 5, 1, "3.4e38"),
                                                                  ("aaact.c", 5, 2, "-3.4028235e38")])  # fmt: skip
def test_a_lab_value_near_or_beyond_float32_is_one_line_in_the_projects_words(tmp_path, member, line, column, value):
    """Tenth probe: an aaaref.c value of 1e39 (finite, beyond float32) gave
    numpy's RuntimeWarnings and then "no row of aaaref.c makes err + q_d
    whole ..."; an aaact.c err near FLT_MAX gave numpy's cast warning."""
    from tests.host.cli_helpers import rpl as rpl_process

    assert rpl("init", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0
    path = tmp_path / member
    rows = path.read_text().splitlines()
    fields = rows[line - 1].split()
    fields[column] = value
    rows[line - 1] = " ".join(fields)
    path.write_text("\n".join(rows) + "\n")
    for args in (["replay", "--lab", "aaact.c"], ["diff", "aaact.c", "aaact.c", "--save-mode", "5"]):
        code, out, err = rpl_process(*args, cwd=tmp_path)
        assert "Warning" not in err and "Traceback" not in err and code in (1, 2), (args, code, out, err)
        if code == 2:
            assert err.count("\n") == 1 and err.startswith("rpl: "), err
        if member == "aaaref.c" and args[0] == "replay":
            assert code == 2 and f"aaaref.c:{line}: " in err and "beyond float32" in err, err


@pytest.mark.parametrize("kind", ["sweep", "faults"])
def test_a_long_comment_or_string_in_a_toml_file_costs_nothing(tmp_path, kind):
    """Eleventh probe (a hang): the tenth's dotted-key check, a regular
    expression, backtracked for minutes on a comment of 100 000 letters."""
    import time

    assert rpl("init", cwd=tmp_path)[0] == 0
    long = "a" * 300000
    if kind == "sweep":
        body = f'[base]\ncycles = 1\nnote = "{long}"\n# {long}\n[grid]\ncontroller = ["PD"]\n'
        args = ["sweep", "s.toml", "--out", "o"]
    else:
        body = f'# {long}\n[[fault]]\ntarget = "dac1"\nkind = "bias"\nvalue = 5\nat = 1.0\n'
        args = ["run", "--dry-run", "--faults", "s.toml"]
    (tmp_path / "s.toml").write_text(body)
    started = time.monotonic()
    code, out, err = rpl(*args, cwd=tmp_path)
    assert code in (0, 2) and "dotted parts" not in err, err
    assert time.monotonic() - started < 30  # a bound on the case (it ran for minutes), not a speed figure


def test_the_key_path_scan_reads_toml_as_tomllib_does():
    """longest_key_path on TOML made of headers, dotted and quoted keys,
    strings holding dots, quotes, '#' and '=', numbers, arrays over lines
    and inline tables: the parts of the longest path, header included (an
    inline table's keys on their own)."""
    import tomllib

    from hypothesis import given
    from hypothesis import strategies as st

    from nsklab.host.tomlinput import longest_key_path

    part = st.sampled_from(["a", "b1", "x_y", '"q.r"', "'s.t'", '"a\\"b"', "'#'"])
    key = st.lists(part, min_size=1, max_size=5)
    scalar = st.sampled_from(["1", "1.5", "-2e-3", '"a.b = c # d"', "'x.y'", '"""m.\n.n"""', "'''p.\nq'''",
                              "1979-05-27T07:32:00.5", "true", "[1.5, 2.5,\n 3.5]"])  # fmt: skip

    @given(st.lists(st.tuples(key, st.lists(st.tuples(key, scalar), max_size=3), st.booleans()), max_size=4))
    def check(tables):
        lines, want = [], 0
        for header, pairs, inline in tables:
            lines.append("[" + ".".join(header) + "]")
            want = max(want, len(header))
            flat = [(k, v) for k, v in pairs if "\n" not in v]
            if inline and flat:
                lines.append("z = {" + ", ".join(".".join(k) + f" = {v}" for k, v in flat) + "}")
                want = max(want, len(header) + 1, *(len(k) for k, _ in flat))
            else:
                lines += [".".join(k) + f" = {v}  # a.b.c" for k, v in pairs]
                want = max(want, *(len(header) + len(k) for k, _ in pairs)) if pairs else want
        text = "\n".join(lines) + "\n"
        try:
            tomllib.loads(text)
        except tomllib.TOMLDecodeError:
            return  # a key given twice, a table redefined: tomllib's refusal, whatever the scan says
        assert longest_key_path(text) == want, text

    check()


def test_a_true_value_of_0_is_an_error_column_not_an_internal_error(tmp_path):
    """Eleventh probe: `identify oneshot --true` with beta2 = 0 (taken by the
    file's checks) was a ZeroDivisionError, exit 70."""
    from nsklab.host.identify.report import error_text

    assert error_text(1.5, 0.0) == "+1.5 (true 0)" and error_text(1.1, 1.0) == "  +10.0%"
    assert error_text(1.0, 1e-300) == "+1.00e+302%"
    (tmp_path / "tb0.json").write_text('{"link1": {"beta2": 0}}')
    code, out, err = rpl("identify", "oneshot", "--true", "tb0.json", "--out", "idf", "--link", "1", cwd=tmp_path)
    assert code == 0 and "(true 0)" in out, out + err
    assert not list(tmp_path.glob("rpl-internal-error-*"))


@pytest.mark.parametrize("where", ["aaa.c", "friction json", "true json"])
def test_a_number_below_a_doubles_smallest_is_refused_in_every_lab_and_json_file(tmp_path, where):
    """Eleventh probe: the tenth's fix missed aaa.c (a save mode of 1e-400
    was taken as mode 0 and another save recorded) and the JSON readers
    (a friction file's beta2 = 1e-400 ran as 0)."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    if where == "aaa.c":
        (tmp_path / "aaa.c").write_text("0.8 0.2 0.8 0.2 2 1e-400 s.c\n")
        (tmp_path / "s.rpl").write_text("wait until idle\n")  # test() reads aaa.c once homed
        code, out, err = rpl("shell", "--script", "s.rpl", cwd=tmp_path)
        assert "aaa.c:1: save = 1e-400 is below a double's smallest" in out + err, out + err
        return
    elif where == "friction json":
        (tmp_path / "f.json").write_text('{"link1": {"beta2": 1e-400}}')
        args = ["run", "--dry-run", "--plant-friction", "f.json"]
    else:
        (tmp_path / "f.json").write_text('{"link1": {"beta2": 1e-400}}')
        args = ["identify", "oneshot", "--true", "f.json", "--out", "idf"]
    code, out, err = rpl(*args, cwd=tmp_path)
    assert code == 2 and "1e-400 is below a double's smallest" in err and err.count("\n") == 1, err


def test_a_json_file_saved_with_a_byte_order_mark_is_read(tmp_path):
    """Eleventh probe: a friction file with a UTF-8 BOM (as some editors
    save) said json's "decode using utf-8-sig"."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "f.json").write_bytes(b'\xef\xbb\xbf{"link1": {"beta2": 2.0}}')
    code, out, err = rpl("run", "--dry-run", "--plant-friction", "f.json", cwd=tmp_path)
    assert code == 0, err


@pytest.mark.parametrize("name", ["x.c/.", "sub/.", ".", "sub/.."])
def test_an_upload_named_as_a_folder_needs_a_file_name(tmp_path, name):
    """Eleventh probe: `upload x.c/.` said "x.c/..aaaref.c: the folder x.c does not exist"."""
    from tests.host.test_edges_eighth_probe import piped_shell

    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "sub").mkdir()
    code, out, err = piped_shell(tmp_path, f"upload {name}\nquit\n".encode())
    said = [line for line in out.splitlines() if line.startswith(name + ":")]
    assert code == 0 and len(said) == 1 and "the upload needs a file name" in said[0] and "aaaref" not in out, out


@pytest.mark.parametrize("command", ["replay", "plot"])
def test_replay_and_plot_say_a_link_that_leads_nowhere_is_one(tmp_path, command):
    """Eleventh probe: the tenth's fix was rpl diff's only; replay and plot
    still said "no such file" of a dangling link."""
    (tmp_path / "l").symlink_to("nosuch")
    code, out, err = rpl(command, "l", cwd=tmp_path)
    assert code == 2 and "l: a symlink that leads nowhere" in err and err.count("\n") == 1, err


def test_a_sweep_interrupted_with_chunks_done_says_they_are_kept(tmp_path, monkeypatch):
    """Eleventh probe: a Ctrl-C after some chunks said only "rpl:
    interrupted": the points kept and --resume unsaid."""
    from nsklab.host.batch import sweep

    real = sweep._Chunks.write
    written = []

    def write(self, n, rows, timing):
        if len(written) == 2:
            raise KeyboardInterrupt  # a Ctrl-C once two chunks are on disk, as the third finishes
        real(self, n, rows, timing)
        written.append(n)

    monkeypatch.setattr(sweep._Chunks, "write", write)
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\n[grid]\ncontroller = ["PD", "CT", "ACD", "ACS"]\n')
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", "--chunk", "1", cwd=tmp_path)
    assert code == 130 and err.startswith("rpl: interrupted after 2 of 4 points; the 2 points finished are kept in ")
    assert "--resume" in err and err.count("\n") == 1, err


def test_a_ctrl_c_in_a_sweeps_set_up_is_one_line(tmp_path, monkeypatch):
    """Twelfth probe: a Ctrl-C before the first chunk (in the chunk store's
    set-up) was an internal error, UnboundLocalError 'finished', exit 70."""
    from nsklab.host.batch import sweep

    def ctrl_c(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "_Chunks", ctrl_c)
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\n[grid]\ncontroller = ["PD", "CT"]\n')
    code, out, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", cwd=tmp_path)
    assert code == 130 and err == "rpl: interrupted\n", err
    assert not list(tmp_path.glob("rpl-internal-error-*"))


@pytest.mark.parametrize(("args", "said"), [
    (["--stage", "DacGain(link=2, gain=1e-400)"], "below a double's smallest"),
    (["--stage", "ResolverNoise(sigma=1e-400)"], "below a double's smallest"),
    (["--stage", "ResolverOffset(link=1, counts=1000.7)"], "counts takes a whole number"),
    (["--raw", "--controller", "1e-400"], "below a double's smallest"),
])  # fmt: skip
def test_a_stage_or_raw_controller_value_is_taken_as_given_or_refused(tmp_path, args, said):
    """Twelfth probe: a stage's gain or sigma of 1e-400 ran as 0, counts=1000.7
    as 1000, and --raw --controller 1e-400 as flag 0, unsaid."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    code, out, err = rpl("run", "--dry-run", *args, cwd=tmp_path)
    assert code == 2 and said in err and err.count("\n") == 1, err


def test_a_script_stopped_at_its_wait_says_its_recording_was_not_written(tmp_path):
    """CI's hypothesis example: F7 (home) during test(), then `wait until
    idle`, stopped the script at the wait's bound and its --record was not
    written, unsaid (a failing expect says it)."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.rpl").write_text("wait 2500 ticks\nkey F7\nwait until idle\n")
    code, out, err = rpl("shell", "--script", "s.rpl", "--record", "r.rpl", cwd=tmp_path)
    assert code == 1 and "--record r.rpl not written: the script stopped at its wait" in out + err, out + err
    assert not (tmp_path / "r.rpl").exists()


def test_a_ctrl_c_as_the_command_ends_keeps_its_status(tmp_path, monkeypatch):
    """Twelfth probe: SIGINT just after a command's last line, as cli.main
    put its handlers back, was Python's traceback and a death by SIGINT."""
    from nsklab.host import cli, interrupts

    real = interrupts.forward_stop_signals

    def forward(*args, **kwargs):
        restore = real(*args, **kwargs)

        def restore_then_ctrl_c():
            restore()
            raise KeyboardInterrupt  # the Ctrl-C lands as the handlers are put back

        return restore_then_ctrl_c

    monkeypatch.setattr(interrupts, "forward_stop_signals", forward)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["traj", "sin", "0.3", "2", "0.3", "2", "-o", "t.tra"]) == 0
    assert (tmp_path / "t.tra").exists()
