"""The items the sixth and seventh hostile probes of issue 23 left, each as
the user meets it: a session script whose working folder is removed while
test() sets up says so in the project's words and does not exit 0."""

import os
import subprocess
import sys

import pytest

from tests.host.cli_helpers import rpl as run_rpl
from tests.host.test_edges_final_probe import rpl

EXIT_IO = 5

SCRIPT_REMOVED_IN_TEST = """
import os, shutil, sys
from nsklab.host.cli import main
from nsklab.host.lab import pc
real = pc.LabPC.read_traj_from_file
def remove_then_read(self, *args, **kwargs):
    shutil.rmtree(os.path.abspath(self.workdir))  # the working folder removed while test() sets up
    return (yield from real(self, *args, **kwargs))
pc.LabPC.read_traj_from_file = remove_then_read
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("workdir", ["absolute", "current"])
def test_a_script_whose_folder_is_removed_while_test_sets_up_says_so_and_fails(tmp_path, workdir):
    """Sixth probe: `test: [Errno 2] No such file or directory` (Python's
    words, no file), then the script's `all 0 expects hold`, exit 0.  Now the
    failing procedure names what is gone, and the script ends with exit 5
    naming the removed folder."""
    work = tmp_path / "w"
    work.mkdir()
    assert rpl("init", cwd=work)[0] == 0
    (tmp_path / "s.rpl").write_text("wait 5 s\nkey F2\nkey F12\nwait until idle\ntype upload long.c\n")
    where = ["--workdir", str(work)] if workdir == "absolute" else []
    done = subprocess.run([sys.executable, "-c", SCRIPT_REMOVED_IN_TEST, "shell", "--script", str(tmp_path / "s.rpl"),
                           *where, "--speed", "max"], capture_output=True, text=True, timeout=120,
                          cwd=work)  # fmt: skip
    said = done.stdout + done.stderr
    assert "[Errno" not in said, said
    assert "test: the current folder no longer exists" in said or f"test: {work}" in said, said
    assert done.returncode == EXIT_IO and f"the working folder {work} was removed during the script" in said, said


def test_an_os_error_without_a_file_is_said_without_pythons_errno_text():
    from nsklab.host.oserrors import os_error_line

    assert os_error_line(OSError(5, "Input/output error")) == "input/output error"
    assert os_error_line(FileNotFoundError(2, "No such file or directory", "x.tra")) == "x.tra: no such file or folder"


@pytest.mark.parametrize(
    "keys, kept",
    [
        ("wait 8 s\nkey Ctrl-C\n", False),  # before any F12: save mode 99 saves nothing
        ("wait 5 s\nkey F12\nwait 15 s\nkey Ctrl-C\n", True),
    ],  # fmt: skip
)
def test_ctrl_c_during_test_promises_kept_words_only_when_a_save_mode_saved_them(tmp_path, keys, kept):
    """Fifth and sixth probes: Ctrl-C during test()'s PD run before F12 said
    "27986 words saved are kept for 'upload'", and 'upload' then found
    nothing (k counts on in save mode 99).  Now the promise is made only for
    a save mode's words, and then 'upload' writes them."""
    work = tmp_path / "w"
    work.mkdir()
    assert rpl("init", cwd=work)[0] == 0
    (tmp_path / "c.rpl").write_text(keys + "wait 1 ticks\ntype upload k.c\n")
    done = subprocess.run([sys.executable, "-m", "nsklab.host.entry", "shell", "--script", str(tmp_path / "c.rpl"),
                           "--speed", "max"], capture_output=True, text=True, timeout=120, cwd=work)  # fmt: skip
    ctrl_c = [line for line in done.stdout.splitlines() if line.startswith("Ctrl-C: inactive")]
    assert len(ctrl_c) == 1, done.stdout
    assert ("words saved are kept for 'upload'" in ctrl_c[0]) == kept, ctrl_c
    assert ("uploaded" in done.stdout and (work / "k.c").exists()) == kept, done.stdout


def test_staging_files_a_killed_writer_left_are_cleared_by_the_next_write(tmp_path):
    """Fourth to sixth probes (left then): a `kill -9` during an upload left
    its hidden staging files in the folder for good.  Staging files now name
    their machine and process; the next write into the folder removes those
    of a process that is gone, and nothing else."""
    from nsklab.firmware import _common
    from nsklab.traj.atomic import write_text

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    stale = tmp_path / f"{_common.STAGE_PREFIX}{gone.pid}-abcd1234.tmp"
    live = tmp_path / f"{_common.STAGE_PREFIX}{os.getppid()}-abcd1234.tmp"  # a live process's: being written
    elsewhere = tmp_path / f".rpl-another-machine-{gone.pid}-abcd1234.tmp"  # a shared folder's other host
    users = [tmp_path / ".notes.tmp", tmp_path / f"{_common.STAGE_PREFIX}{gone.pid}-mine.tmp"]
    for path in [stale, live, elsewhere, *users]:
        path.write_text("x")
    write_text(tmp_path / "aaact.c", "1\n")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert stale.name not in left, left
    assert {live.name, elsewhere.name, *(p.name for p in users), "aaact.c"} == set(left), left
    assert not [n for n in left if n.startswith(_common.STAGE_PREFIX + str(os.getpid()))], left  # its own: placed


def test_a_writer_killed_mid_upload_leaves_nothing_after_the_next_upload(tmp_path):
    """The same end to end: a process killed by SIGKILL between staging and
    placing an upload's file; the next `rpl run` into the folder leaves no
    staging file."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    killed = subprocess.run([sys.executable, "-c", "import os, signal\nfrom nsklab.firmware._common import stage_file\n"
                             "stage_file('aaact.c', 'half')\nos.kill(os.getpid(), signal.SIGKILL)\n"],
                            cwd=tmp_path, timeout=60)  # fmt: skip
    assert killed.returncode == -9
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert run_rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0  # a process of its own: it clears once, at start
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
