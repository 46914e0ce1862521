"""Bad input, full disks and stopped runs (issue: dependable at the edges).

Every case ends in one clear line with the documented exit status, loses
nothing and writes nothing outside the working folder.  The CLI is driven
through a subprocess, as a user runs it; the shell through its command
layer on a live, ticking session (and once in a pseudo-terminal).
"""

import hashlib
import json
import os
import sys
import time

import numpy as np
import pytest

from nsklab import traj
from nsklab.firmware import SAVE_LAYOUTS
from nsklab.host.analysis import replay
from nsklab.host.core.experiment import run
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab import pc
from nsklab.host.lab.pc import LabPC, init_workdir, run_in_workdir
from nsklab.host.shell.commands import CommandError, execute
from tests.host.cli_helpers import one_line, rpl

SHORT = ["--cycles", "1", "--freq", "1", "--amp", "0.3"]
EXIT_REFUSED, EXIT_DIFFERS, EXIT_SAFETY, EXIT_RESCUED = 2, 1, 3, 4


def snapshot(folder) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


# -- rpl run: every value checked before anything runs -------------------------------------


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controller", "inf"], "controller number must be a whole number"),
        (["--controller", "nan"], "controller number must be a whole number"),
        (["--freq", "1e-46"], "freq"),
        (["--amp", "1e39"], "amp must be"),
        (["--speed", "1e-300"], "speed"),
        (["--speed", "inf"], "speed"),
        (["--set", "VF_kp1=1e39"], "VF_kp1"),
        (["--set", "VF_kp1=inf"], "VF_kp1"),
        (["--set", "k=-1"], "k"),
        (["--save", "40"], f"save must be 0 to {max(SAVE_LAYOUTS)}"),
        (["--set", "VF_kp1=nan"], "VF_kp1"),
        (["--payload", "1e300"], "payload must be 0 to 100 kg"),
        (["--set", "plant.lugre.link1.ws=1e-200"], "plant.lugre.link1.ws must be"),
        (["--stage", "Nope(x=1)"], "no stage 'Nope'"),
        (["--controller", "42"], "no control law"),
        (["--payload", "-1"], "payload"),
        (["--out", "aaaref.c"], "aaaref.c"),
        (["--out", "traj.tra"], "traj.tra"),
        (["--out", "addresss.c"], "addresss.c"),
        (["--out", "aaa.c"], "aaa.c"),
        (["--out", "nosuchdir/a.c"], "nosuchdir"),
        (["--out", "sub"], "is a folder"),
        (["--cycles", "0"], "cycles"),
        (["--cycles", "100000000000"], "cycles"),
    ],
)
def test_rpl_run_refuses_bad_values_before_running(tmp_path, args, message):
    init_workdir(tmp_path)
    (tmp_path / "sub").mkdir()
    before = snapshot(tmp_path)
    code, out, err = rpl("run", "--workdir", str(tmp_path), *SHORT, *args, cwd=tmp_path)
    assert code == EXIT_REFUSED, (out, err)
    assert message in one_line(err)
    assert snapshot(tmp_path) == before  # nothing written, nothing moved


def edited_traj(folder, row: int, text: str) -> None:
    """A working folder (rpl init's) with bad.tra: its traj.tra with row `row` replaced by `text`."""
    init_workdir(folder)
    rows = (folder / "traj.tra").read_text().splitlines(keepends=True)
    rows[row] = text
    (folder / "bad.tra").write_text("".join(rows))


def test_traj_file_value_out_of_float32_is_refused_with_its_line(tmp_path):
    edited_traj(tmp_path, 6, "1e39 0 0 0 0 0 \n")
    code, _, err = rpl("run", "--workdir", str(tmp_path), "--traj", "bad.tra", "--cycles", "1", cwd=tmp_path)
    assert code == EXIT_REFUSED and "bad.tra:7" in one_line(err) and "float32" in err


def test_safety_stop_exits_non_zero_and_keeps_only_what_was_saved(tmp_path):
    edited_traj(tmp_path, 300, "1e30 1e30 0 0 0 0 \n")
    code, out, err = rpl("run", "--workdir", str(tmp_path), "--traj", "bad.tra", "--cycles", "1", cwd=tmp_path)
    assert code == EXIT_SAFETY, (out, err)
    line = one_line(err)
    assert "stopped for safety" in line and "tick" in line
    assert "inf" not in out and "e+30" not in out and "e+305" not in out
    records = (tmp_path / "aaact.c").read_text().splitlines()
    assert 250 <= len(records) <= 301  # the records saved before the stop, none after
    values = np.array([[float(x) for x in r.split()] for r in records])
    assert np.all(np.isfinite(values)) and np.all(np.abs(values[:-1, 1:]) < 1.0)  # the last: the tick that tripped


def test_stopped_run_statistics_cover_only_the_saved_ticks(tmp_path):
    init_workdir(tmp_path)
    rows = traj.read_tra(tmp_path / "traj.tra")
    rows[300] = 1e30
    (tmp_path / "bad.tra").write_text("".join(" ".join(f"{v:g}" for v in r) + " \n" for r in rows))
    result = run(ExperimentSpec(controller="PD", traj="bad.tra", cycles=1), tmp_path)
    assert result.stopped and result.stop_tick is not None
    assert len(result.errors) < 2499 and np.all(np.isfinite(result.errors))
    assert np.all(np.isfinite(result.norm2)) and np.all(result.max_abs < 1.0)


# -- uploads --------------------------------------------------------------------------------


def test_upload_that_cannot_be_written_is_rescued(tmp_path, monkeypatch, capsys):
    init_workdir(tmp_path)

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pc, "write_upload_set", full_disk)
    from nsklab.host.cli import main

    code = main(["run", "--workdir", str(tmp_path), *SHORT])
    assert code == EXIT_RESCUED
    line = one_line(capsys.readouterr().err)
    assert "No space left on device" in line and "rescue" in line
    rescue = line.split("kept in ")[1].split()[0]
    with np.load(rescue) as z:
        assert z["saved"].shape == (500, 2) and z["mode"] == 5


def test_second_upload_backs_up_the_whole_set_as_one_generation(tmp_path):
    spec = ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1)
    run_in_workdir(tmp_path, spec)
    first = snapshot(tmp_path)
    run_in_workdir(tmp_path, spec.with_settings([("controller", "ACD")]))
    for name in ("aaact.c", "aaaref.c", "aaact.c.json", "aaact.c.rec.npz"):
        generation = name.replace("aaact.c", "aaact.c.1", 1) if name.startswith("aaact") else name + ".1"
        assert (tmp_path / generation).read_bytes() == first[name], name
    for log in ("aaact.c", "aaact.c.1"):
        assert all(r.identical for r in replay.check(tmp_path / log, "c")), log


def test_a_mixed_set_is_reported_as_mixed_not_as_differs(tmp_path, capsys):
    spec = ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1)
    run_in_workdir(tmp_path, spec)
    old_sidecar = (tmp_path / "aaact.c.json").read_bytes()
    old_record = (tmp_path / "aaact.c.rec.npz").read_bytes()
    run_in_workdir(tmp_path, spec.with_settings([("controller", "ACD")]))
    (tmp_path / "aaact.c.json").write_bytes(old_sidecar)  # a kill between files
    (tmp_path / "aaact.c.rec.npz").write_bytes(old_record)
    from nsklab.host.cli import main

    assert main(["replay", str(tmp_path / "aaact.c")]) == EXIT_DIFFERS
    out = capsys.readouterr().out
    assert "MIXED" in out and "aaact.c" in out and "DIFFERS" not in out


def test_sidecar_hashes_every_file_of_the_set(tmp_path):
    run_in_workdir(tmp_path, ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1))
    info = json.loads((tmp_path / "aaact.c.json").read_text())
    for name in ("aaact.c", "aaaref.c", "aaact.c.rec.npz"):
        assert info["sha256"][name] == hashlib.sha256((tmp_path / name).read_bytes()).hexdigest()


def test_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        run_in_workdir(tmp_path, ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1))
    finally:
        os.umask(old)
    assert (tmp_path / "aaact.c").stat().st_mode & 0o777 == 0o644


# -- replay ---------------------------------------------------------------------------------


def test_truncated_record_with_its_hash_updated_is_one_line(tmp_path):
    run_in_workdir(tmp_path, ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1))
    rec = tmp_path / "aaact.c.rec.npz"
    data = rec.read_bytes()[:-200]
    rec.write_bytes(data)
    info = json.loads((tmp_path / "aaact.c.json").read_text())
    info["record_sha256"] = info["sha256"]["aaact.c.rec.npz"] = hashlib.sha256(data).hexdigest()
    (tmp_path / "aaact.c.json").write_text(json.dumps(info))
    code, _, err = rpl("replay", "aaact.c", cwd=tmp_path)
    assert code == EXIT_REFUSED and "not a readable record" in one_line(err)


def test_replay_lab_with_an_empty_reference_is_one_line(tmp_path):
    run_in_workdir(tmp_path, ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1))
    (tmp_path / "aaaref.c").write_text("")
    code, _, err = rpl("replay", "--lab", "aaact.c", cwd=tmp_path)
    assert code == EXIT_REFUSED and "aaaref.c" in one_line(err)


# -- the shell: the tick never dies, paths stay in the working folder -----------------------


@pytest.fixture
def live(tmp_path):
    """A shell session ticking on its background thread at 50x real time."""
    init_workdir(tmp_path)
    session = LabPC(tmp_path, speed=50.0)
    session.runner.start()
    yield session
    session.runner.stop()


def ticking(session) -> bool:
    t0 = session.ex.tick_count
    time.sleep(0.3)
    return session.ex.tick_count > t0


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("set VF_kp1 1e39", "VF_kp1"),
        ("set VF_kp1 inf", "finite"),
        ("set k -1", "k"),
        ("run 1e39", "cycles"),
        ("speed 1e-300", "speed"),
        ("speed 1e300", "speed"),
        ("controller inf", "controller"),
        ("sin 0.8 1e-46 0.8 0.2", "freq1"),
        ("sin 1e39 0.2 0.8 0.2", "amp1"),
        ("upload ../../x.c", "working folder"),
        ("upload /tmp/x.c", "working folder"),
        ("load ../x.tra", "working folder"),
        ("params /etc/passwd", "working folder"),
        ("upload aaaref.c", "aaaref.c"),
        ("upload traj.tra", "traj.tra"),
    ],
)
def test_shell_refuses_with_one_line_and_keeps_ticking(live, line, message):
    before = snapshot(live.workdir)
    with pytest.raises(CommandError, match=message) as refused:
        execute(live, line)
    assert "\n" not in str(refused.value)
    assert ticking(live)
    assert snapshot(live.workdir) == before
    assert not os.path.exists(live.workdir.parent.parent / "x.c")


def test_parameter_file_value_out_of_range_names_file_and_line(live):
    text = (live.workdir / "addresss.c").read_text().replace("= 0x0003002C; 2040", "= 0x0003002C; 1e39")
    (live.workdir / "addresss.c").write_text(text)
    line_no = next(n for n, line in enumerate(text.splitlines(), 1) if "1e39" in line)
    execute(live, "params")
    deadline = time.time() + 10
    while live.runner.busy and time.time() < deadline:
        time.sleep(0.05)
    assert live.runner.error is not None and f"addresss.c:{line_no}" in live.runner.error
    assert "VF_kp1" in live.runner.error and live.fw["VF_kp1"] != float("inf")
    assert ticking(live)


def test_a_failing_host_action_ends_itself_not_the_dsp(live):
    def broken():
        yield from ()
        raise ZeroDivisionError("a bug in a procedure")

    live.runner.start_program(broken(), "broken")
    time.sleep(0.3)
    assert "broken: a bug in a procedure" in "\n".join(live.runner.messages)
    assert not live.runner.busy and live.ex.tick_count > 0
    t0 = live.ex.tick_count
    time.sleep(0.3)
    assert live.ex.tick_count > t0


def test_sin_refused_while_test_runs_moves_nothing(live):
    execute(live, "test")
    before = (live.workdir / "traj.tra").read_bytes()
    with pytest.raises(CommandError, match="running"):
        execute(live, "sin 0.5 0.5 0.5 0.5")
    assert (live.workdir / "traj.tra").read_bytes() == before and not (live.workdir / "traj.tra.1").exists()


def test_experiment_file_saveto_cannot_name_an_input(tmp_path):
    init_workdir(tmp_path)
    (tmp_path / "aaa.c").write_text("0.8 0.2 0.8 0.2 2 5 c:\\robot\\aaaref.c\n")
    with pytest.raises(traj.LabFileError, match="aaaref.c"):
        pc.labfiles.read_experiment(tmp_path / "aaa.c")


def test_shell_messages_scroll_to_the_newest(live):
    from nsklab.host.shell import ShellState

    state = ShellState(live)
    for n in range(300):
        state.add(f"message {n}")
    shown = "".join(text for _, text in state.log_text(200))
    assert "message 299" in shown
    assert state.cursor_line() == len(state.log_text(200)) - 1


def test_a_message_between_the_text_and_the_cursor_keeps_the_cursor_on_the_text(live):
    """prompt-toolkit draws the log's text, then asks for its cursor; the ticking
    thread may add a message between the two (a CI run crashed with IndexError)."""
    from nsklab.host.shell import ShellState

    state = ShellState(live)
    state.add("first")
    drawn = state.log_text(200)
    state.add("second")
    state.add("third")
    assert state.cursor_line(200) == len(drawn) - 1 == 0
    drawn = state.log_text(200)
    assert state.cursor_line(200) == len(drawn) - 1 == 2


def test_the_shell_record_stays_bounded_in_memory(tmp_path):
    from nsklab.host.core.recording import Recorder

    rec = Recorder(b"", 0, chunk_ticks=1000)
    for t in range(10_500):
        rec.position(t, -t)
    assert len(rec.positions.tail) <= 2 * 1000 and rec.ticks() == 10_500
    pos = rec.positions_array()
    assert pos.shape == (10_500, 2) and pos[10_499, 0] == 10_499 and pos[123, 1] == -123
    frozen = rec.frozen()
    rec.position(1, 1)
    assert frozen.ticks() == 10_500 and frozen.positions_array()[-1, 0] == 10_499


def test_long_runs_keep_bounded_memory_and_show_progress(tmp_path):
    """A run of many cycles allocates no per-tick arrays; Ctrl-C keeps what was saved."""
    seen = []

    def progress(done, total):
        seen.append((done, total))
        if done >= 3000:
            raise KeyboardInterrupt

    spec = ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1_000_000, save_mode=5)
    result = run(spec, tmp_path, progress=progress)
    assert result.interrupted and result.errors is None and np.all(np.isfinite(result.norm2))
    assert seen[-1][1] == result.timeline.ticks == 500_000_000 + result.timeline.windows["saved"][0] + 1
    assert 3000 <= result.ticks_tracked < 10_000
    assert result.session.fw["VF_controlflag"] == 100.0  # left safe: zero torque


SHELL_CASES = [
    ("set VF_kp1 1e39", "VF_kp1 is a float32"),
    ("set VF_kp1 inf", "finite"),
    ("set k -1", "k is a 32-bit unsigned"),
    ("run 1e39", "cycles must be a whole number"),
    ("speed 1e-300", "speed must be"),
    ("controller inf", "controller number must be a whole number"),
    ("upload traj.tra", "the upload would overwrite it"),  # not next to aaaref.c's: the same words, drawn as unchanged
    ("sin 0.8 1e-46 0.8 0.2", "freq1 must be 0.01 to 50 Hz, got 1e-46"),
    ("upload ../../x.c", "inside the working folder"),
    ("upload /tmp/x.c", "inside the working folder"),
    ("load ../x.tra", "inside the working folder"),
    ("upload aaaref.c", "the upload would overwrite it"),
]


@pytest.mark.slow
def test_real_shell_survives_bad_input_in_a_pseudo_terminal(tmp_path):
    """Every refused shell command of the suite, typed into the real `rpl shell`
    in a pseudo-terminal: one line each, and emulated time goes on."""
    import pexpect

    child = pexpect.spawn(sys.executable, ["-m", "nsklab.host.cli", "shell", "--workdir", str(tmp_path), "--speed",
                                           "20"], dimensions=(50, 160), encoding="utf-8", timeout=60)  # fmt: skip
    try:
        child.expect("rpl>")
        for line, message in SHELL_CASES:
            child.send(line + "\r")
            child.expect(message)
        # the emulated DSP goes on ticking: a download needs ticks to pass (read back 50 ticks later);
        # checked by its file, not on the screen (the terminal gets only the characters that changed)
        note = tmp_path / "traj.tra.json"
        deadline = time.time() + 40
        while '"points": 1000' not in (note.read_text() if note.exists() else "") and time.time() < deadline:
            child.send("sin 0.5 0.5 0.5 0.5\r")  # refused while test() still runs, then taken
            child.expect([pexpect.TIMEOUT], timeout=1.0)  # reads on: what was shown stays in child.before
            assert "Traceback" not in child.before
        assert '"points": 1000' in note.read_text()
        child.send("\x04")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    assert not (tmp_path.parent.parent / "x.c").exists() and not os.path.exists("/tmp/x.c")
