"""Dependable at the edges: standard output full, closed or without a reader (issue 23, S17/S18).

Every subcommand, through a subprocess: a failing write to standard output is
one line on standard error naming it, exit 5; a closed standard output the
same, and no file the command writes takes its place; a broken pipe is quiet,
exit 141 (128 + SIGPIPE, as the usual shells show a writer whose reader left).
"""

import os
import subprocess
import sys

import pytest

from nsklab.host.lab.pc import init_workdir

EXIT_IO, EXIT_BROKEN_PIPE = 5, 141
SPEC = "[base]\ncycles = 1\nfreq = 1\namp = 0.3\n[grid]\ncontroller = ['PD']\n"
COMMANDS = {
    "dry-run": ["run", "--dry-run"],
    "list-parameters": ["run", "--list-parameters"],
    "run": ["run", "--cycles", "1", "--freq", "1", "--amp", "0.3", "--out", "z.c"],
    "sweep": ["sweep", "s.toml", "--out", "o", "--workers", "1"],
    "traj": ["traj", "sin", "0.8", "0.2", "0.8", "0.2", "-o", "t.tra"],
    "help": ["--help"],
}


@pytest.fixture
def work(tmp_path):
    init_workdir(tmp_path)
    (tmp_path / "s.toml").write_text(SPEC)
    return tmp_path


def rpl(args, cwd, **streams):
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", *args], cwd=cwd, stderr=subprocess.PIPE,
                          text=True, timeout=300, **streams)  # fmt: skip
    return done.returncode, done.stderr


def said_once(err: str, why: str) -> None:
    assert "Traceback" not in err and "Exception ignored" not in err, err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("\r")]
    assert lines == [f"rpl: standard output: cannot be written ({why})"], err


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_standard_output_on_a_full_disk_is_one_line_and_exit_5(work, command):
    with open("/dev/full", "w") as full:
        code, err = rpl(COMMANDS[command], work, stdout=full)
    assert code == EXIT_IO, err
    said_once(err, "no space left")


@pytest.mark.parametrize("command", ["run", "traj", "dry-run"])
def test_a_closed_standard_output_is_one_line_and_exit_5_and_no_file_takes_its_place(work, command):
    code, err = rpl(COMMANDS[command], work, stdout=subprocess.DEVNULL, preexec_fn=lambda: os.close(1))
    assert code == EXIT_IO, err
    said_once(err, "it is closed")
    if command == "run":  # the run's set was written before its summary, and holds no summary text
        assert (work / "z.c").is_file() and b"points" not in (work / "z.c").read_bytes()[:200]


@pytest.mark.parametrize("command", ["list-parameters", "traj"])
def test_a_broken_pipe_is_quiet_and_exit_141(work, command):
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader went away before the first line
    try:
        code, err = rpl(COMMANDS[command], work, stdout=write_end)
    finally:
        os.close(write_end)
    assert code == EXIT_BROKEN_PIPE, err
    assert err == "", err


def test_standard_error_full_still_gives_the_commands_status(work):
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "traj", "sin", "x"], cwd=work, stderr=full,
                              stdout=subprocess.PIPE, timeout=60)  # fmt: skip
    assert done.returncode == EXIT_IO  # the refusal could not be said: never a traceback, never 1 or 120
