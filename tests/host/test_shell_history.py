"""The shell's history when .rpl_history cannot be written (issue 23, S22).

The real `rpl shell` in a pseudo-terminal: in a read-only folder or on a
full disk every typed line runs at once (no traceback, no "Press ENTER"),
`quit` ends the session, and one line says the history is kept in memory.
A real tmpfs mount where the machine allows one (root), else skipped; the
same failures made by the system calls always.
"""

import errno
import os
import subprocess
import sys
import time

import pytest

from nsklab.host.lab.pc import init_workdir
from nsklab.host.shell.history import FolderHistory, folder_history

SAID = "history: .rpl_history cannot be written"

# `rpl` with every write to .rpl_history failing as `errno` says (what a read-only mount or a full disk does)
FAILING = """
import builtins, errno, os, sys
code = getattr(errno, sys.argv.pop(1))
real_open, real_os_open = builtins.open, os.open
def hit(path):
    return os.fspath(path).endswith(".rpl_history") if isinstance(path, (str, bytes, os.PathLike)) else False
def failing_open(file, mode="r", *args, **kwargs):
    if hit(file) and set(mode) & set("aw+x"):
        raise OSError(code, os.strerror(code), os.fspath(file))
    return real_open(file, mode, *args, **kwargs)
def failing_os_open(path, flags, *args, **kwargs):
    if hit(path) and flags & (os.O_WRONLY | os.O_RDWR):
        raise OSError(code, os.strerror(code), os.fspath(path))
    return real_os_open(path, flags, *args, **kwargs)
builtins.open, os.open = failing_open, failing_os_open
from nsklab.host.cli import main
sys.exit(main(sys.argv[1:]))
"""


def typed_lines_run_at_once(argv, workdir):
    """Type a line and quit into `rpl shell`: the line is answered and quit ends it, without an extra Enter.
    (Checked on the screen's first drawing of each text: the terminal gets only the characters that change.)"""
    import pexpect

    child = pexpect.spawn(argv[0], [*argv[1:], "shell", "--workdir", str(workdir), "--speed", "max"],
                          dimensions=(40, 200), encoding="utf-8", timeout=60)  # fmt: skip
    seen = ""
    try:
        child.expect("rpl>")
        child.send("get VF_kp1\r")
        child.expect(SAID, timeout=30)
        seen += child.before + child.after
        # quit ends the session at once: nothing waits behind "Press ENTER to continue"
        # (the answer to get is not looked for: at max, prompt-toolkit may draw it over
        # an older line's letters, skipping the cells that already hold them)
        child.send("quit\r")
        child.expect(pexpect.EOF, timeout=60)
        seen += child.before
    finally:
        child.close(force=True)
    assert "Traceback" not in seen and "Press ENTER" not in seen, seen[-2000:]
    assert SAID in seen, seen[-2000:]
    assert child.exitstatus == 0, seen[-2000:]


@pytest.mark.parametrize("why", ["EROFS", "ENOSPC"])
def test_the_shell_keeps_its_history_in_memory_when_the_file_cannot_be_written(tmp_path, why):
    init_workdir(tmp_path)
    typed_lines_run_at_once([sys.executable, "-c", FAILING, why], tmp_path)
    assert not (tmp_path / ".rpl_history").exists() or why == "ENOSPC"


@pytest.fixture
def tmpfs(tmp_path):
    mount = tmp_path / "mnt"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mount)], capture_output=True)
    if done.returncode != 0:
        pytest.skip("no tmpfs mount on this machine (needs root)")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


@pytest.mark.parametrize("kind", ["read-only", "full"])
def test_a_real_read_only_or_full_tmpfs_keeps_the_shell_answering(tmpfs, kind):
    work = tmpfs / "w"
    init_workdir(work)
    if kind == "read-only":
        assert subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)]).returncode == 0
    else:
        fd = os.open(tmpfs / "filler", os.O_WRONLY | os.O_CREAT)
        for size in (65536, 4096, 512, 1):  # to the last byte
            try:
                while True:
                    os.write(fd, b"\0" * size)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
        os.close(fd)
    rpl = os.path.join(os.path.dirname(sys.executable), "rpl")
    typed_lines_run_at_once([rpl], work)


def test_the_history_says_it_once_and_keeps_every_line(tmp_path, monkeypatch):
    said = []
    history = folder_history(tmp_path, said.append)
    assert isinstance(history, FolderHistory)

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(os, "open", read_only)
    for line in ("get VF_kp1", "status", "get VF_kv1"):
        history.append_string(line)
    assert said == [f"{SAID} (the folder is read-only); kept in memory"]
    assert list(history.get_strings()) == ["get VF_kp1", "status", "get VF_kv1"]


def test_a_history_file_swapped_for_a_symlink_is_not_written_through(tmp_path):
    said = []
    history = folder_history(tmp_path, said.append)
    history.append_string("status")
    outside = tmp_path / "outside"
    (tmp_path / ".rpl_history").unlink()
    os.symlink(outside, tmp_path / ".rpl_history")
    history.append_string("get VF_kp1")
    time.sleep(0)  # nothing asynchronous: the write is refused at once
    assert not outside.exists()
    assert said == [f"{SAID} (it is a symlink); kept in memory"]


def test_the_history_reads_what_it_wrote_newest_first_and_only_its_last_mib(tmp_path):
    """Lines stored as prompt_toolkit stores them come back newest first; a
    file larger than MAX_BYTES is read from its last MiB only (a cut line dropped)."""
    from nsklab.host.shell import history

    said = []
    h = FolderHistory(tmp_path / ".rpl_history", said.append)
    for line in ("get VF_kp1", "set VF_kp1 2040", "run"):
        h.store_string(line)
    assert list(h.load_history_strings()) == ["run", "set VF_kp1 2040", "get VF_kp1"]
    big = tmp_path / "big"
    big.mkdir()
    with open(big / ".rpl_history", "w") as f:
        for n in range(200_000):
            f.write(f"\n# t\n+line {n:07d}\n")
    reads = []
    real_read = os.read

    def counting_read(fd, size):
        reads.append(size)
        return real_read(fd, size)

    os.read = counting_read
    try:
        got = list(FolderHistory(big / ".rpl_history", said.append).load_history_strings())
    finally:
        os.read = real_read
    assert got[0] == "line 0199999" and all(line.startswith("line ") and len(line) == 12 for line in got)
    assert len(got) < 200_000 and sum(reads) <= history.MAX_BYTES and said == []
