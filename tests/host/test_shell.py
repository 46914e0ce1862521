"""The shell: commands and key bindings through prompt-toolkit's pipe input,
and one run of the real `rpl shell` in a pseudo-terminal."""

import os
import re
import sys
import threading
import time

import pexpect
import pytest
from prompt_toolkit.input import create_pipe_input
from prompt_toolkit.output import DummyOutput

from nsklab.firmware import DISPLAY_MODES
from nsklab.host.lab.pc import LabPC as Session
from nsklab.host.lab.pc import init_workdir
from nsklab.host.shell import build_app, chart, prepare_workdir, toolbar_text
from nsklab.host.shell.commands import CommandError, Quit, execute

F2, F10, F12 = "\x1bOQ", "\x1b[21~", "\x1b[24~"


@pytest.fixture
def session(tmp_path):
    init_workdir(tmp_path)
    s = Session(tmp_path, speed=50.0)
    return s


def run_app(session, keys, settle=0.3):
    """Run the shell app on a pipe, feed `keys` (a list of strings, each sent
    after a pause), and return the log lines."""
    with create_pipe_input() as pipe:
        app = build_app(session, input=pipe, output=DummyOutput())
        session.runner.start()
        result = {}

        def drive():
            time.sleep(settle)
            for k in keys:
                pipe.send_text(k)
                time.sleep(settle)
            pipe.send_text("quit\r")

        feeder = threading.Thread(target=drive)
        feeder.start()
        result["exit"] = app.run()
        feeder.join()
        session.runner.stop()
        return [line for _, line in app.shell_state.log], result["exit"]


def test_f_keys_and_f12_through_the_key_bindings(session):
    log, code = run_app(session, [F2, F12])
    assert code == "bye"
    assert session.fw["VF_controlflag"] == 2.0 and session.fw["VF_csaveflag"] == 100.0
    assert "F2: controller ACD" in log and any(line.startswith("F12: save trigger") for line in log)
    assert session.last_key == 88


def test_typed_commands_and_errors_are_one_line(session):
    log, _ = run_app(session, ["help\r", "get VF_kp1\r", "set VF_kp1 1000\r", "frobnicate\r", "set VF_kp 3\r",
                               "sin 0.8 zero 0.8 0.2\r", "load nothere.tra\r", "controller ACS\r"])  # fmt: skip
    text = "\n".join(log)
    assert "commands (help CMD for one):" in text
    assert "VF_kp1 = 2040  (0x0003002C)" in text
    assert "unknown command 'frobnicate'" in text
    assert "no firmware variable 'VF_kp'; closest: VF_kp2, VF_kp1" in text
    assert "F1 must be a number, got 'zero'" in text
    assert "nothere.tra: no such file" in text
    assert session.fw["VF_kp1"] == 1000.0 and session.fw["VF_controlflag"] == 1.0
    assert "Traceback" not in text


@pytest.mark.parametrize(
    "line, message",
    [
        ("run", "no trajectory loaded"),
        ("display 25", f"display mode must be a whole number 0-{DISPLAY_MODES - 1}"),
        ("speed -2", "speed must be positive"),
        ("set VI_PTS 2.5", "integer variable"),
        ("set TF_q1 1", "is a table"),
        ("upload", "nothing to upload"),
        ("help nope", "no command 'nope'"),
        ("sin 1 2", "usage: sin A1 F1 A2 F2"),
        ("circle 0.5", "leaves the workspace"),
        ("controller WARP", "unknown controller 'WARP'"),
    ],
)
def test_command_mistakes(session, line, message):
    with pytest.raises(CommandError, match=message):
        execute(session, line)


def test_quit_and_status(session):
    assert "controller PD" in execute(session, "status")
    with pytest.raises(Quit):
        execute(session, "quit")


def test_ctrl_c_during_a_run_is_inactive(session):
    session.ex.put("Host_Trigger", 1.0)
    session.ex.tick()
    log, _ = run_app(session, ["\x03"])
    assert session.fw["VF_controlflag"] in (100.0,) and any("Ctrl-C: inactive" in line for line in log)


def test_toolbar_and_chart_are_pure_functions_of_state(session):
    text = "".join(t for _, t in toolbar_text(session))
    assert "[p1: 1.7000 p2: 0.5000 p3: 0.5000" in text and "PD" in text and "F12 save trigger" in text
    rows = chart.render([(0.0, 1.0), (0.5, -1.0)] * 50, 60, 8)
    flat = ["".join(t for _, t in row) for row in rows]
    assert len(flat) == 8 and any("*" in r for r in flat) and any("+" in r for r in flat)


def test_empty_folder_gets_the_lab_files(tmp_path):
    assert "new working folder" in prepare_workdir(tmp_path / "lab")
    assert sorted(os.listdir(tmp_path / "lab")) == ["aaa.c", "address.c", "addresss.c", "traj.tra", "traj.tra.json"]


@pytest.mark.slow
def test_real_shell_in_a_pseudo_terminal(tmp_path):
    """`rpl shell`: homing, F2, F12, the saved cycles, aaact.c written; started
    as `make run` starts it, through the console command (host/launcher/rpl)."""
    launcher = os.path.join(os.path.dirname(sys.executable), "rpl")
    # real time until F12: test()'s three PD cycles are 15 s to press it in (at 25x they were 0.6 s, less than
    # the screen's lag behind the ticks on an idle machine: the keys came after test() had ended)
    child = pexpect.spawn(launcher, ["shell", "--workdir", str(tmp_path), "--speed", "1"], dimensions=(40, 140),
                          encoding="utf-8", timeout=90)  # fmt: skip
    try:
        child.expect("rpl>")
        child.expect("traj.tra: 2501 rows")  # test() is tracking under PD now
        child.send(F2)
        child.expect("controller ACD")
        child.send(F12)
        child.expect("save trigger")
        child.send("speed max\r")  # the saved cycles as fast as the machine goes
        child.expect("uploaded \\d+ records of save mode 5 to aaact.c")
        child.send("\x04")  # Ctrl-D
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    assert (tmp_path / "aaact.c").stat().st_size > 0 and (tmp_path / "aaaref.c").exists()


def spawn_shell(*args, timeout=60):
    return pexpect.spawn(sys.executable, ["-m", "nsklab.host.cli", "shell", *args], dimensions=(40, 140),
                         encoding="utf-8", timeout=timeout)  # fmt: skip


def expect_drawn(child, text: str, timeout: float = 10.0) -> bool:
    """`text` on the terminal as prompt-toolkit draws it, after what an
    earlier call found: a letter already on the screen in its cell is skipped
    with a cursor-forward (ESC [ n C), so each letter but the first and the
    last may be a skipped cell (at most three in a row)."""
    letters = "".join(f"(?:{re.escape(c)}|\x00)" for c in text[1:-1])
    pattern = re.compile(re.escape(text[0]) + letters + re.escape(text[-1]))
    seen, start = getattr(child, "drawn", (child.buffer, 0))
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            seen += child.read_nonblocking(4096, timeout=0.1)
        except pexpect.TIMEOUT:
            pass
        cells = re.sub(r"\x1b\[(\d*)C", lambda m: "\x00" * int(m.group(1) or 1), seen)
        cells = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", cells)
        for m in pattern.finditer(cells, start):
            if "\x00" * 4 not in m.group(0):
                child.drawn = (seen, m.end())
                return True
    child.drawn = (seen, start)
    return False


@pytest.mark.slow
def test_at_max_speed_every_key_and_command_is_answered(tmp_path):
    """`speed max`, then sin, F2, F12, run 2, upload each get their answer
    (a generous bound: 10 s each) and the status line's time keeps moving."""
    child = spawn_shell("--workdir", str(tmp_path), timeout=10)
    try:
        child.expect("press F12 before", timeout=60)
        child.send("speed max\r")
        child.expect("speed max")
        child.expect("nothing was saved")  # test() at max: no F12 came
        times = []
        for _ in range(2):
            for _ in range(3):  # the status line keeps redrawing its numbers
                child.expect("\x1b\\[0;7m\\d")
            child.send("status\r")
            child.expect(r"t = (\d+\.\d+) s, controller")
            times.append(float(child.match.group(1)))
            time.sleep(0.5)
        assert times[1] > times[0] + 0.5  # emulated time runs faster than real time
        for send, answer in [
            ("sin 0.3 1 0.3 1\r", "sine: 500 points"),
            ("", "500 points per cycle"),
            (F2, "controller ACD"),
            (F12, "save trigger"),
            ("run 2\r", "done at t = "),
        ]:  # fmt: skip  (at max, 'run started' may be drawn over)
            if send:
                child.send(send)
            # at max the screen moves fast: an answer may be drawn over an older line, so cell by cell
            assert expect_drawn(child, answer), f"no answer {answer!r} to {send!r}"
        child.send("upload\r")  # its answer is drawn over an older line's letters: look at the file
        deadline = time.monotonic() + 10
        while not (tmp_path / "aaact.c.1").exists() and time.monotonic() < deadline:
            child.expect([pexpect.TIMEOUT], timeout=0.1)
        assert (tmp_path / "aaact.c.1").exists() and (tmp_path / "aaact.c").stat().st_size > 0
        child.send("\x04")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)


@pytest.mark.slow
def test_a_session_typed_in_a_terminal_replays_to_the_byte(tmp_path):
    """Typed in a real terminal and recorded with --record, then run with
    --script in a fresh folder: aaact.c and aaaref.c byte for byte."""
    from nsklab.host.shell.headless import run_script

    live, headless, script = tmp_path / "live", tmp_path / "headless", tmp_path / "typed.rpl"
    # speed 5 and F2, F12 first: the keys within test()'s window (15 s emulated, 3 s here) even on a loaded
    # machine (make test runs two tests at once; at speed 10 with a line typed first, F12 once came too late)
    child = spawn_shell("--workdir", str(live), "--speed", "5", "--record", str(script))
    try:
        child.expect("press F12 before")
        child.send(F2)
        child.expect("controller ACD")
        child.send(F12)
        child.expect("save trigger")
        child.send("get VF_kp1\r")
        child.expect("VF_kp1 = 2040")
        child.expect(r"uploaded \d+ records of save mode 5 to aaact.c")
        child.send("display 1\r")
        child.expect("display mode 1")
        child.send("\x04")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    text = script.read_text()
    assert "key F2" in text and "key F12" in text and "type get VF_kp1" in text
    import io

    assert run_script(script, headless, out=io.StringIO()) == 0
    for name in ("aaact.c", "aaaref.c"):
        assert (live / name).read_bytes() == (headless / name).read_bytes(), name


def test_lines_typed_before_quit_all_run(session):
    """Piped input may end right after 'quit': the lines before it still run
    (at the last tick boundary), then the shell leaves."""
    with create_pipe_input() as pipe:
        app = build_app(session, input=pipe, output=DummyOutput())
        session.runner.start()
        pipe.send_text("set VF_kp1 1000\rstatus\rquit\r")
        assert app.run() == "bye"
    log = [line for _, line in app.shell_state.log]
    assert session.fw["VF_kp1"] == 1000.0 or "VF_kp1 = 1000 (from the next tick)" in log
    assert any(line.startswith("t = ") for line in log) and log[-1] == "rpl> quit"
