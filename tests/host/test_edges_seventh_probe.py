"""The items the sixth and seventh hostile probes of issue 23 left, each as
the user meets it: a session script whose working folder is removed while
test() sets up says so in the project's words and does not exit 0."""

import os
import subprocess
import sys
import time
import types

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


@pytest.mark.parametrize("second", ["plan.toml", "./plan.toml", "sub/../plan.toml"])
def test_a_fault_plan_given_twice_is_refused_before_anything_runs(tmp_path, second):
    """Sixth probe (left then): `--faults plan.toml --faults plan.toml`
    applied every fault of the plan twice (a bias doubled), exit 0."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "sub").mkdir()
    (tmp_path / "plan.toml").write_text('[[fault]]\ntarget = "dac2"\nkind = "bias"\nvalue = 50\nat = 1\n')
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = rpl("run", "--cycles", "1", "--faults", "plan.toml", "--faults", second, cwd=tmp_path)
    assert code == 2 and err.count("\n") == 1 and "the plan is given twice" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert rpl("run", "--cycles", "1", "--faults", "plan.toml", "--dry-run", cwd=tmp_path)[0] == 0


@pytest.mark.parametrize("noise", ["\x1b[31m", "\x1b[1;31mred\x1b[0m", "\x1b[<1;2m", "\x1b[M", "\x00"])
def test_escape_sequences_in_piped_input_neither_crash_nor_hang_the_shell(tmp_path, noise):
    """Seventh probe: an ANSI colour code in the shell's piped input (a
    coloured log pasted or piped, `foo\\x1b[31m`) was read as a mouse report:
    prompt-toolkit's traceback, then "Press ENTER to continue..." for ever.
    The shell takes no mouse; such a sequence is dropped and the lines go on.
    A NUL (Ctrl-Space, emacs's start of a selection) left Enter taking no
    line: every later line was lost; it is a key that does nothing now."""
    (tmp_path / "w").mkdir()
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "shell", "--workdir", str(tmp_path / "w"),
                           "--speed", "max"], input=f"status{noise}\nstatus\nquit\n", capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    said = done.stdout + done.stderr
    assert done.returncode == 0 and "bye:" in done.stdout, said
    assert "Traceback" not in said and "Unhandled exception" not in said and "Press ENTER" not in said, said
    assert said.count("rpl> status") == 2, said


SHELL_WITH_A_FAILING_KEY = """
import sys
import nsklab.host.shell as shell
real = shell.make_key_bindings
def with_a_failing_key(*args, **kwargs):
    kb = real(*args, **kwargs)
    @kb.add("c-x")
    def _(event):
        raise RuntimeError("boom")
    return kb
shell.make_key_bindings = with_a_failing_key
from nsklab.host.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_failing_key_binding_is_one_line_and_the_session_goes_on(tmp_path):
    """The same for any exception in the input's event loop: one line in
    the log, its traceback in a file, the session going on to its end
    (prompt-toolkit drops the keys it had read with the failing one: piped,
    the rest of that read; typed, nothing more)."""
    work = tmp_path / "w"
    work.mkdir()
    done = subprocess.run([sys.executable, "-c", SHELL_WITH_A_FAILING_KEY, "shell", "--workdir", str(work), "--speed",
                           "max"], input="status\n\x18status\nquit\n", capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    said = done.stdout + done.stderr
    assert done.returncode == 0 and "bye:" in done.stdout and "Press ENTER" not in said, said
    line = [x for x in done.stdout.splitlines() if x.startswith("internal error in the shell's input")]
    assert len(line) == 1 and "RuntimeError: boom" in line[0], said
    files = list(work.glob("rpl-internal-error-*.txt"))
    assert len(files) == 1 and str(files[0]) in line[0] and "boom" in files[0].read_text(), said


def test_an_upload_name_through_a_missing_folder_is_refused_before_the_run(tmp_path):
    """Fifth probe (left then): `rpl run --out nosuch/../x.c` was accepted
    (it resolves to x.c) and its upload then failed (the kernel walks
    `nosuch`): the run went to a rescue file.  Refused before it runs now."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = rpl("run", "--cycles", "1", "--out", "nosuch/../x.c", cwd=tmp_path)
    assert code == 2 and "cannot be reached" in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("out, link", [("loop", "loop"), ("x.c", "x.c.json"), ("x.c", "x.c.aaaref.c")])
def test_an_upload_named_by_a_symlink_loop_is_refused_before_the_run(tmp_path, out, link):
    """Seventh probe: `ln -s loop loop; rpl run --out loop` ran the whole run,
    then ended as an internal error (Path.resolve's RuntimeError), nothing
    uploaded, no rescue.  One line now, before the run."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    os.symlink(link, tmp_path / link)
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out_text, err = rpl("run", "--cycles", "1", "--out", out, cwd=tmp_path)
    assert code == 2 and f"{link}: a symlink on its way loops" in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_scripts_upload_to_a_symlink_loop_is_one_line_and_the_session_goes_on(tmp_path):
    """The same in a session script: `upload u.c` (a loop) ended the script
    as an internal error, the records saved since never written.  Now it is
    the command's one line; `upload ok.c` then writes them."""
    work = tmp_path / "w"
    work.mkdir()
    assert rpl("init", cwd=work)[0] == 0
    os.symlink("u.c", work / "u.c")
    os.symlink("lt", work / "lt")
    (tmp_path / "u.rpl").write_text("type load lt\nwait 5 s\nkey F12\nwait until idle\ntype upload u.c\n"
                                    "type upload ok.c\n")  # fmt: skip
    code, out, err = rpl("shell", "--script", str(tmp_path / "u.rpl"), "--workdir", str(work), "--speed", "max",
                         cwd=tmp_path)  # fmt: skip
    assert code == 0, (out, err)
    assert "lt: a symlink on its way loops" in out and "u.c: a symlink on its way loops" in out, out
    assert "uploaded 16376 records of save mode 5 to ok.c" in out and (work / "ok.c").is_file(), out


@pytest.mark.parametrize("option", ["--plant-friction", "--friction-params"])
def test_a_negative_beta0_without_beta1_is_refused_by_name(tmp_path, option):
    """Seventh probe: `{"link1": {"beta0": -1}}` was math's "domain error"
    (exit 70): beta1 was made of sqrt(beta0 J) before beta0's range was
    checked."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "fj.json").write_text('{"link1": {"beta0": -1}}')
    code, _, err = rpl("run", "--no-upload", "--cycles", "1", option, "fj.json", cwd=tmp_path)
    assert code == 2 and "fj.json: link1.beta0:" in err and "must be 0 to" in err and err.count("\n") == 1, err


@pytest.mark.parametrize("target", ["/dev/null", "fifo", "loop.tra"])
def test_a_trajectory_written_onto_a_link_to_a_pipe_or_device_is_refused(tmp_path, target):
    """Seventh probe (the sixth's fix held for uploads only): `rpl traj -o
    ms3`, ms3 a link to /proc/self/fd/1 or /dev/null, replaced the link by a
    regular file (as root, `-o /dev/stdout` renamed the system's).  Every
    generation now judges a link by what it leads to."""
    if target == "fifo":
        os.mkfifo(tmp_path / "fifo")
    os.symlink(target, tmp_path / ("loop.tra" if target == "loop.tra" else "t.tra"))
    name = "loop.tra" if target == "loop.tra" else "t.tra"
    before = sorted(p.name for p in tmp_path.iterdir())
    code, _, err = rpl("traj", "sin", "0.5", "1", "0.5", "1", "-o", name, cwd=tmp_path)
    assert code == 2 and err.count("\n") == 1 and name in err, err
    assert "loops" in err if target == "loop.tra" else "is a symlink to a FIFO or a device" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before and os.path.islink(tmp_path / name)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(10**400), 10**400), st.sampled_from(["s", "ticks"])
)
def test_a_scripts_wait_of_any_number_is_a_wait_or_one_line(number, unit):
    """Seventh probe: `wait 1e308 s` was int()'s OverflowError (exit 70),
    while `wait 1e305 s` was refused in one line."""
    from nsklab.host.shell.script import MAX_WAIT_TICKS, ScriptError, Wait, parse_script

    text = f"wait {number!r} {unit}" if isinstance(number, float) else f"wait {number} {unit}"
    try:
        (action,) = parse_script(text, "w.rpl")
    except ScriptError as exc:
        assert str(exc).startswith("w.rpl:1: ") and "\n" not in str(exc)
    else:
        assert isinstance(action, Wait) and 0 <= action.ticks <= MAX_WAIT_TICKS


def test_diff_of_a_set_whose_record_is_another_uploads_is_a_mixed_set(tmp_path):
    """Seventh probe: a.c's record replaced by b.c's: `rpl replay` said
    MIXED SET (exit 1), `rpl diff sw2/a.c sw2/b.c` "no divergence", exit 0."""
    import json
    import shutil

    assert rpl("init", cwd=tmp_path)[0] == 0
    for name, payload in (("a.c", "1"), ("b.c", "3")):
        assert rpl("run", "--out", name, "--cycles", "1", "--payload", payload, cwd=tmp_path)[0] == 0
    sets = tmp_path / "sw2"
    sets.mkdir()
    for p in tmp_path.iterdir():
        if p.name.startswith(("a.c", "b.c")):
            shutil.copy(p, sets / p.name)
    shutil.copy(sets / "b.c.rec.npz", sets / "a.c.rec.npz")
    code, out, err = rpl("diff", "sw2/a.c", "sw2/b.c", "--json", cwd=tmp_path)
    report = json.loads(out)
    assert code == 1 and report["mixed"] is True, (out, err)
    assert any("A's record is not the one its sidecar was written with" in n for n in report["notes"]), report


@pytest.mark.parametrize("link", ["nowhere", "a.c.aaaref.c"])  # dangling; a loop
def test_a_set_whose_table_is_a_link_to_no_file_is_a_mixed_set(tmp_path, link):
    """Seventh probe: the table replaced by a dangling (or looping) symlink:
    `rpl replay` said "bit-identical", exit 0 (a removed table was a mixed
    set already); `rpl diff` likewise."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "C").mkdir()
    assert rpl("run", "--cycles", "1", "--out", "C/a.c", cwd=tmp_path)[0] == 0
    assert rpl("run", "--cycles", "1", "--out", "C/b.c", cwd=tmp_path)[0] == 0
    (tmp_path / "C" / "a.c.aaaref.c").unlink()
    os.symlink(link, tmp_path / "C" / "a.c.aaaref.c")
    code, out, _ = rpl("replay", "C/a.c", cwd=tmp_path)
    assert code == 1 and "MIXED SET" in out and "is a link to no file" in out, out
    code, out, _ = rpl("diff", "C/a.c", "C/b.c", cwd=tmp_path)
    assert code == 1 and "lost its table" in out, out


def test_show_of_a_sweep_beside_an_edited_addresss_c_runs_the_rows_experiment(tmp_path, capsys):
    """Seventh probe: a sweep writes Section 5.2's gains, `rpl run` the
    working folder's addresss.c: with kp1 edited there to 500, --show's
    command gave norm1 0.759 for a row of 0.247.  It now spells the sweep's
    gains out (--set), and gives the row's figures exactly."""
    import json
    import shlex

    from nsklab.host.cli import main

    assert rpl("init", cwd=tmp_path)[0] == 0
    params = tmp_path / "addresss.c"
    params.write_text(params.read_text().replace("0x0003002C; 2040", "0x0003002C; 500"))
    (tmp_path / "pd.toml").write_text('[base]\ncycles = 1\ncontroller = "PD"\n[grid]\npayload = [0, 1]\n')
    assert rpl("sweep", "pd.toml", "--out", "P1", "--workers", "1", cwd=tmp_path)[0] == 0
    row = (tmp_path / "P1" / "results.csv").read_text().splitlines()[1].split(",")
    code, shown, _ = rpl("sweep", "P1", "--show", "0", cwd=tmp_path)
    assert code == 0 and "--set VF_kp1=2040.0" in shown, shown
    capsys.readouterr()
    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert main([*shlex.split(shown)[1:], "--json"]) == 0
    finally:
        os.chdir(here)
    assert json.loads(capsys.readouterr().out)["norm1"] == float(row[2])


def test_show_refuses_a_row_whose_trajectory_file_changed_since_the_sweep(tmp_path):
    """Seventh probe: A.tra rewritten after the sweep: --show printed a
    command that ran the new trajectory (another experiment), unsaid."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    assert rpl("traj", "sin", "0.5", "0.2", "0.5", "0.2", "-o", "A.tra", cwd=tmp_path)[0] == 0
    (tmp_path / "a.toml").write_text('[base]\ncycles = 1\ntraj = "A.tra"\n[grid]\npayload = [0, 1]\n')
    assert rpl("sweep", "a.toml", "--out", "S", "--workers", "1", cwd=tmp_path)[0] == 0
    assert rpl("sweep", "S", "--show", "1", cwd=tmp_path)[0] == 0
    assert rpl("traj", "sin", "0.7", "0.2", "0.5", "0.2", "-o", "A.tra", cwd=tmp_path)[0] == 0
    code, out, err = rpl("sweep", "S", "--show", "1", cwd=tmp_path)
    assert code == 2 and "A.tra" in err and "changed since the sweep" in err and err.count("\n") == 1, err
    assert out == ""


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="0123456789._-+eE \u0663\uff15\u0665acdACDPT", max_size=6))
def test_a_controller_given_as_text_is_a_law_or_a_number_in_cs_form(text):
    """Seventh probe: `--controller ５` (fullwidth), `٥` (Arabic-Indic) ran
    ACD6 and `1_0` PD: Python's float() of them; every other number was
    refused outside C's decimal form."""
    from nsklab.firmware import InputError
    from nsklab.host.core.controllers import CONTROLLERS, controller_flag
    from nsklab.traj.cformat import c_number

    try:
        flag = controller_flag(text)
    except InputError:
        assert text.upper() not in CONTROLLERS
        return
    assert flag == CONTROLLERS.get(text.upper(), c_number(text))
    assert text.upper() in CONTROLLERS or text.isascii() and "_" not in text and text.strip() == text


@pytest.mark.parametrize("given", ["\uff15", "\u0665", "1_0"])
def test_a_controller_number_outside_cs_form_is_refused_in_run_and_shell(tmp_path, given):
    assert rpl("init", cwd=tmp_path)[0] == 0
    code, _, err = rpl("run", "--cycles", "1", "--controller", given, "--dry-run", cwd=tmp_path)
    assert code == 2 and "unknown controller" in err, err


DASK_SWEEP = '[base]\ncycles = 2\n[grid]\ncontroller = ["ACD", "PD"]\npayload = [0, 2.5, 5, 7.5, 10, 12.5]\n'


def test_a_dask_scheduler_without_a_worker_is_refused_not_waited_for(tmp_path, monkeypatch, capsys):
    """Seventh probe: `--dask` at a scheduler with no worker waited for ever,
    without a word.  Refused now once none has joined in DASK_WORKER_WAIT
    (30 s; 2 here), before DIR is made."""
    from distributed import LocalCluster

    from nsklab.host.batch import sweep
    from nsklab.host.cli import main

    monkeypatch.setattr(sweep, "DASK_WORKER_WAIT", 2.0)
    (tmp_path / "s.toml").write_text(DASK_SWEEP)
    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", dashboard_address=None) as cluster:
        code = main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--dask",
                     cluster.scheduler_address])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "the scheduler has no worker (none joined within 2 s)" in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and one worker, each a process of its own (killed by the test)."""
    from distributed import Client

    address = f"127.0.0.1:{_free_port()}"
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                  "--port", address.split(":")[1], "--no-dashboard"], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)  # fmt: skip
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                               "--no-nanny", "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        yield address, scheduler, worker
    finally:
        for process in (worker, scheduler):
            process.kill()
            process.wait(timeout=30)


@pytest.mark.parametrize("killed, said", [("scheduler", "was lost")])  # the workers killed: checked by hand (README)
def test_a_dask_sweep_whose_cluster_goes_ends_keeping_its_chunks(tmp_path, monkeypatch, capsys, dask_cluster, killed,
                                                                 said):  # fmt: skip
    """Seventh probe: the scheduler killed mid-sweep was an internal error
    (FutureCancelledError, exit 70) under Dask's own traceback; the workers
    killed, Dask waited for a new one for ever.  Now the sweep ends as for a
    killed local worker: one line naming --resume, exit 130, the chunks
    done kept."""
    import threading

    from nsklab.host.batch import sweep
    from nsklab.host.cli import main

    address, scheduler, worker = dask_cluster
    monkeypatch.setattr(sweep, "DASK_WORKER_WAIT", 2.0)
    (tmp_path / "s.toml").write_text(DASK_SWEEP)
    chunks = tmp_path / "o" / "chunks"

    def kill_after_a_chunk():
        for _ in range(1200):
            if chunks.is_dir() and any(p.suffix == ".json" for p in chunks.iterdir()):
                (worker if killed == "worker" else scheduler).kill()
                return
            time.sleep(0.05)

    watcher = threading.Thread(target=kill_after_a_chunk, daemon=True)
    watcher.start()
    code = main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--chunk", "1", "--dask", address])
    watcher.join(timeout=30)
    err = capsys.readouterr().err
    assert code == 130 and said in err and "--resume added" in err and "Traceback" not in err, err
    assert err.count("\n") == 1, err
    assert any(p.suffix == ".json" for p in chunks.iterdir())


class _FinishedChunk:
    """A Dask future whose chunk ran: its result() fails as the given error does."""

    def __init__(self, key, status, error):
        self.key, self.status, self._error = key, status, error

    def result(self):
        raise self._error


@pytest.mark.parametrize("status, error, lost", [("finished", "comm", True), ("error", "disk", False)])
def test_a_chunks_rows_lost_with_the_scheduler_are_the_cluster_lost(monkeypatch, status, error, lost):
    """CI of stop 28: the scheduler killed just as a chunk finished, fetching
    its rows raised Dask's CommClosedError (an OSError), taken for the chunk's
    own: 'could not write or read a file ... check the disk', exit 5.  A
    finished chunk whose rows cannot be fetched is the cluster lost; a
    chunk's own OSError (status 'error', a full disk where it writes) stays
    its own."""
    import distributed
    from distributed.comm.core import CommClosedError

    from nsklab.host.batch import sweep

    raised = CommClosedError("in <TCP (closed) ConnectionPool.gather>: Stream is closed") if error == "comm" else (
        OSError(28, "No space left on device"))  # fmt: skip
    future = _FinishedChunk("chunk-0", status, raised)

    class Client:
        def map(self, *args, **kwargs):
            return [future]

    monkeypatch.setattr(distributed, "wait", lambda pending, **kwargs: types.SimpleNamespace(done=set(pending)))
    results = sweep._dask_results(Client(), "127.0.0.1:1", [{}])
    with pytest.raises(sweep.DaskLost if lost else OSError) as caught:
        next(results)
    if lost:
        assert "the Dask scheduler at 127.0.0.1:1 was lost (CommClosedError)" in str(caught.value)
    else:
        assert caught.value is raised


@pytest.mark.parametrize("signum", [15, 1])
def test_replay_play_in_a_terminal_ends_on_sigterm_and_sighup(tmp_path, signum):
    """Seventh probe: `rpl replay aaact.c --play` in a terminal ignored
    SIGTERM and SIGHUP (14 of 15 runs): the playback went on, live, until a
    typed quit.  It ends now as the shell does: exit 130."""
    import pexpect

    assert run_rpl("init", cwd=tmp_path)[0] == 0
    assert run_rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0
    child = pexpect.spawn(sys.executable, ["-m", "nsklab.host.cli", "replay", "aaact.c", "--play"], cwd=str(tmp_path),
                          dimensions=(45, 130), timeout=60, encoding="utf-8")  # fmt: skip
    try:
        child.expect("playing")
        time.sleep(1.0)
        child.kill(signum)
        child.expect(pexpect.EOF, timeout=30)
        child.close()
        assert child.exitstatus == 130, (child.exitstatus, child.signalstatus)
    finally:
        if child.isalive():
            child.kill(9)


def _file_size_limit(limit: int):
    import resource

    def set_limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return set_limit


def test_a_write_past_the_file_size_limit_is_said_once_and_a_failed_plot_leaves_no_folder(tmp_path):
    """Seventh probe (under `ulimit -f`): "traj.tra: cannot be written: File
    too large (File too large)", the words doubled; and a failed `rpl plot
    --out pl` left the empty pl/ it made (report and identify remove theirs)."""
    assert run_rpl("init", cwd=tmp_path)[0] == 0
    assert run_rpl("run", "--cycles", "1", cwd=tmp_path)[0] == 0
    for args in (["traj", "sin", "0.3", "2", "0.3", "2", "-o", "new.tra"], ["plot", "aaact.c", "--out", "pl"]):
        done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", *args], cwd=tmp_path, capture_output=True,
                              text=True, timeout=120, preexec_fn=_file_size_limit(4096))  # fmt: skip
        assert done.returncode == 5 and done.stderr.count("\n") == 1, done.stderr
        assert "the file is too large" in done.stderr and "File too large (File too large)" not in done.stderr
    assert not (tmp_path / "pl").exists() and not (tmp_path / "new.tra").exists()
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
