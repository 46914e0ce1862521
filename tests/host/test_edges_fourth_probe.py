"""The fourth hostile probe of issue 23 (its findings, each as the user
meets it): a refused sweep leaves the earlier sweep's files as they were;
SIGTERM and SIGHUP end a command as Ctrl-C does (no half-written file, no
orphaned worker); a working folder removed under a run keeps the run in a
rescue file."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.host.cli_helpers import one_line
from tests.host.test_edges_final_probe import peer_that, rpl

EXIT_REFUSED, EXIT_RESCUED, EXIT_INTERRUPTED = 2, 4, 130


def _tree(folder) -> dict:
    """Every path under `folder` with its bytes (None for a folder or a link)."""
    return {os.fspath(p.relative_to(folder)): (p.read_bytes() if p.is_file() and not p.is_symlink() else None)
            for p in sorted(folder.rglob("*"))}  # fmt: skip


@pytest.fixture(scope="module")
def two_sweeps(tmp_path_factory):
    """rr.toml (two points) swept twice: plain/ without records, rec/ with."""
    folder = tmp_path_factory.mktemp("sweeps")
    (folder / "rr.toml").write_text("[base]\ncycles = 1\nfreq = 1.0\namp = 0.3\n[grid]\npayload = [0, 1]\n")
    for out, more in (("plain", []), ("rec", ["--records"])):
        code, _, err = rpl("sweep", "rr.toml", "--out", out, "--workers", "1", "--chunk", "1", *more, cwd=folder)
        assert code == 0, err
    return folder


@pytest.mark.parametrize("earlier", ["plain", "rec"])
@pytest.mark.parametrize("damage, said", [
    ("records a symlink", "records: is a symlink"),
    ("records a file", "records: exists and is not a folder"),
])  # fmt: skip
def test_a_records_sweep_refused_for_its_records_folder_leaves_the_earlier_sweep(two_sweeps, tmp_path, earlier,
                                                                                damage, said):  # fmt: skip
    """Fourth probe (a loss): refused for a records/ that is a symlink or a
    file (exit 2, "nothing ran or was written"), the sweep had already
    deleted the earlier sweep's chunks, results.csv and sweep.json."""
    import shutil

    folder = tmp_path / "f"
    shutil.copytree(two_sweeps, folder, symlinks=True)
    records = folder / earlier / "records"
    if records.exists():
        shutil.rmtree(records)
    if damage == "records a symlink":
        (tmp_path / "elsewhere").mkdir()
        records.symlink_to(tmp_path / "elsewhere")
    else:
        records.write_text("notes")
    before = _tree(folder)
    code, _, err = rpl("sweep", "rr.toml", "--out", earlier, "--workers", "1", "--chunk", "1", "--records", cwd=folder)
    assert code == EXIT_REFUSED and said in one_line(err), err
    assert _tree(folder) == before
    assert list((tmp_path / "elsewhere").iterdir()) == [] if damage == "records a symlink" else True


@pytest.mark.parametrize("earlier, more", [("plain", []), ("rec", ["--records"])])
def test_a_dask_peer_that_fails_after_its_greeting_leaves_the_earlier_sweep(two_sweeps, tmp_path, capsys, earlier,
                                                                           more):  # fmt: skip
    """Fourth probe (a loss): a --dask peer that greeted as a scheduler and
    then sent a length of 3 EiB was refused (exit 2) after the earlier
    sweep's chunks -- and, with --records, its results.csv and sweep.json --
    were deleted; the message carried numpy's words ("Unable to allocate")."""
    import shutil

    folder = tmp_path / "f"
    shutil.copytree(two_sweeps, folder, symlinks=True)
    before = _tree(folder)
    address, stop = peer_that(b"\x10" + b"\x00" * 7 + (3 << 60).to_bytes(8, "little") + b"\x00" * 8)
    try:
        code, _, err = rpl("sweep", "rr.toml", "--out", earlier, "--chunk", "1", *more, "--dask", address, cwd=folder)
    finally:
        stop()
    line = one_line(err)
    assert code == EXIT_REFUSED and f"--dask {address}: no scheduler answers" in line, err
    assert "Unable to allocate" not in line
    assert _tree(folder) == before


def _spawn(args, cwd, **kw):
    return subprocess.Popen([sys.executable, "-m", "nsklab.host.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)  # fmt: skip


def _wait_for(condition, seconds=60.0):
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, "waited too long"
        time.sleep(0.05)


def _children(pid: int) -> list[int]:
    out = []
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as f:
            out += [int(c) for c in f.read().split()]
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_run_sent_sigterm_or_sighup_ends_as_on_ctrl_c_keeping_what_was_saved(tmp_path, signum):
    """Fourth probe: SIGTERM (or the terminal's SIGHUP) killed `rpl run` at
    once; in the upload it left hidden staging files (.XXXXXXXX.tmp) in the
    working folder.  Now it ends the run between two ticks, as Ctrl-C does:
    the arm made safe, what was saved uploaded whole, exit 130."""
    code, _, err = rpl("init", cwd=tmp_path)
    assert code == 0, err
    child = _spawn(["run", "--cycles", "3", "--speed", "1"], tmp_path)  # about 15 s of real time
    try:
        time.sleep(10.0)  # in the run, saving (from 2.6 s of emulated time; a loaded machine starts slowly)
        child.send_signal(signum)
        out, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == EXIT_INTERRUPTED and "interrupted after" in err and "Traceback" not in err, err
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert (tmp_path / "aaact.c").is_file(), (out, err)
    code, out, err = rpl("replay", "aaact.c", cwd=tmp_path)
    assert code == 0, (out, err)


def test_sigterm_to_a_sweeps_parent_ends_its_workers_too(tmp_path):
    """Fourth probe (a hang): `kill PID` of a sweep with two local workers
    killed the parent alone; the workers ran on as orphans, wrote rows into
    records/ with no results.csv, then blocked for ever (and a pipe reading
    their output never saw its end).  Now the parent ends as on Ctrl-C and
    ends them; and a worker whose parent is gone (kill -9) ends itself."""
    (tmp_path / "s.toml").write_text('[base]\ncycles = 100\n[grid]\ncontroller = ["ACD", "ACS", "PD", "CT"]\n'
                                     "payload = [0, 2.5, 5, 7.5, 10, 12.5]\n")  # fmt: skip
    for signum in (signal.SIGTERM, signal.SIGKILL):
        child = _spawn(["sweep", "s.toml", "--out", f"sw{signum}", "--workers", "2", "--chunk", "6"], tmp_path)
        try:
            _wait_for(lambda: len(_children(child.pid)) >= 2)  # noqa: B023 (used at once)
            workers = _children(child.pid)
            time.sleep(0.5)
            child.send_signal(signum)
            _, err = child.communicate(timeout=30)
            _wait_for(lambda: not any(_alive(w) for w in workers), seconds=15)  # noqa: B023 (used at once)
        finally:
            if child.poll() is None:
                os.killpg(child.pid, signal.SIGKILL)
        if signum == signal.SIGTERM:
            assert child.returncode == EXIT_INTERRUPTED and one_line(err) == "rpl: interrupted", err


def test_sigterm_and_sighup_are_held_with_ctrl_c_while_a_set_is_written():
    """Under held_sigint() (the writes of an upload set, a sweep's outputs),
    SIGTERM and SIGHUP wait with Ctrl-C, and land as it does after."""
    from nsklab.host.interrupts import forward_stop_signals, held_sigint

    restore = forward_stop_signals()
    try:
        for signum in (signal.SIGTERM, signal.SIGHUP):
            with pytest.raises(KeyboardInterrupt):
                with held_sigint():
                    os.kill(os.getpid(), signum)
                    time.sleep(0.01)
                    landed = "no"  # still here: held
            assert landed == "no"
    finally:
        restore()
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


RUN_THEN_REMOVE = """
import os, shutil, sys
from nsklab.host.cli import main
from nsklab.host.lab import pc
real = pc.run
def run_then_remove(*args, **kwargs):
    result = real(*args, **kwargs)
    shutil.rmtree(os.getcwd())  # the working folder removed under the run, before its upload
    return result
pc.run = run_then_remove
sys.exit(main(sys.argv[1:]))
"""


def test_a_working_folder_removed_under_a_run_keeps_the_run_in_a_rescue_file(tmp_path):
    """Fourth probe (a loss): `rm -rf` of the working folder during `rpl run`
    ended it with exit 2 ("the current folder no longer exists"), the whole
    run lost: the sidecar's build facts asked for the current folder before
    the upload's rescue could start.  Now the upload fails, the rescue file
    goes to the temporary folder, exit 4 names it."""
    work, temp = tmp_path / "w", tmp_path / "tmp"
    work.mkdir(), temp.mkdir()
    assert rpl("init", cwd=work)[0] == 0
    env = {**os.environ, "TMPDIR": str(temp)}
    done = subprocess.run([sys.executable, "-c", RUN_THEN_REMOVE, "run", "--cycles", "1", "--freq", "1"], cwd=work,
                          capture_output=True, text=True, timeout=120, env=env)  # fmt: skip
    line = one_line(done.stderr)
    rescued = list(temp.glob("rpl-rescue-*.npz"))
    assert done.returncode == EXIT_RESCUED and len(rescued) == 1 and os.fspath(rescued[0]) in line, done.stderr
    import numpy as np

    with np.load(rescued[0]) as data:
        assert len(data["saved"]) > 0 and "record" in data.files


SCRIPT_THEN_REMOVE = """
import os, shutil, sys
from nsklab.host.cli import main
from nsklab.host.lab import pc
real, removed = pc.LabPC.upload, []
def remove_then_upload(self, *args, **kwargs):
    if not removed:
        shutil.rmtree(os.path.abspath(self.workdir))  # the working folder removed before the script's upload
        removed.append(True)
    return real(self, *args, **kwargs)
pc.LabPC.upload = remove_then_upload
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("workdir", ["absolute", "current"])
def test_a_scripts_upload_into_a_removed_folder_is_rescued_and_said(tmp_path, workdir):
    """Fourth probe: a script's `upload long.c` after the working folder was
    removed said Python's bare "[Errno 2] No such file or directory", and
    the saved records were gone.  Now the upload is rescued and said."""
    work, temp = tmp_path / "w", tmp_path / "tmp"
    work.mkdir(), temp.mkdir()
    (tmp_path / "s.rpl").write_text("wait 5 s\nkey F2\nkey F12\nwait until idle\ntype upload long.c\n")
    where = ["--workdir", str(work)] if workdir == "absolute" else []  # the current folder: "." (fifth probe)
    done = subprocess.run([sys.executable, "-c", SCRIPT_THEN_REMOVE, "shell", "--script", str(tmp_path / "s.rpl"),
                           *where, "--speed", "max"], capture_output=True, text=True, timeout=120, cwd=work,
                          env={**os.environ, "TMPDIR": str(temp)})  # fmt: skip
    rescued = list(temp.glob("rpl-rescue-*.npz"))
    assert "[Errno" not in done.stdout + done.stderr, (done.stdout, done.stderr)
    said = done.stdout + done.stderr
    assert rescued and all(os.fspath(r) in said for r in rescued), (done.stdout, done.stderr)
    assert done.returncode == EXIT_RESCUED, (done.stdout, done.stderr)


def test_the_build_facts_of_a_sidecar_need_no_current_folder(tmp_path):
    from nsklab.firmware import build_info

    here = os.getcwd()
    gone = tmp_path / "gone"
    gone.mkdir()
    os.chdir(gone)
    try:
        gone.rmdir()
        assert build_info()["source_sha256"]
    finally:
        os.chdir(here)


def test_sigterm_ends_the_terminal_shell_as_quit_does_and_says_what_is_lost(tmp_path):
    """Fourth probe: SIGTERM or the terminal's hang-up killed the shell at
    once, saying nothing, with a running upload cut (its staging file left).
    Now the session ends as `quit` does (the running upload written), then
    exit 130."""
    import pexpect

    child = pexpect.spawn(sys.executable, ["-m", "nsklab.host.cli", "shell", "--workdir", str(tmp_path), "--speed",
                                           "max"], dimensions=(40, 120), timeout=60, encoding="utf-8")  # fmt: skip
    try:
        child.expect("rpl>")
        child.send("\x1b[24~")  # F12: save
        child.expect("sav")
        child.kill(signal.SIGTERM)
        child.expect(pexpect.EOF)
        child.close()
    finally:
        if child.isalive():
            child.terminate(force=True)
    assert child.exitstatus == EXIT_INTERRUPTED, (child.exitstatus, child.signalstatus, child.before)
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    history = json.dumps([p.name for p in tmp_path.iterdir()])
    assert "aaaref.c" in history or "addresss.c" in history  # the session's folder, whole


BAD_ADDRESSES = ["tcp://127.0.0.1:abc", "tcp://127.0.0.1:", "tcp://127.0.0.1:1/../../etc", "inproc://x",
                 "file:///etc/passwd", "http://127.0.0.1:1", "ws://127.0.0.1:1", "tcp://:1", "127.0.0.1:0",
                 "127.0.0.1:70000", "127.0.0.1:\u0661\u0662", "[]:1", "tls://127.0.0.1:1",
                 ".:1", "a..b:1", "a" * 70 + ":1", "tcp://" + "a" * 70 + ":1", "a" * 300 + ".com:1", "a-:1",
                 "h\u00fcst:1", "a b:1"]  # the seventh probe: the idna codec's UnicodeError (exit 70)  # fmt: skip


@pytest.mark.parametrize("address", BAD_ADDRESSES)
def test_a_dask_address_of_no_scheduler_is_refused_at_once_in_the_projects_words(tmp_path, address):
    """Fourth probe: such addresses were refused in Python's or Dask's words
    ("ValueError: invalid literal for int()", "unknown address scheme"), and
    ws:// or a missing host only after Dask's 30 s."""
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\n")
    started = time.monotonic()
    code, _, err = rpl("sweep", "s.toml", "--out", "o", "--dask", address, cwd=tmp_path)
    assert code == EXIT_REFUSED and time.monotonic() - started < 10, err
    line = one_line(err)
    assert f"--dask {address}: is no scheduler address; give HOST:PORT or tcp://HOST:PORT" in line
    assert "Error" not in line and not (tmp_path / "o").exists()


@pytest.mark.parametrize("body, said", [
    ("[grid]\npayload = [1, 2]\n[random]\nn = 2\npayload = {uniform = [0, 1]}\n",
     "payload is varied twice ([grid] 'payload' and [random] payload)"),
    ('[grid]\n"VF_kp1 VF_kp1" = {scale = [1, 2]}\n', "VF_kp1 is varied twice"),
])  # fmt: skip
def test_a_parameter_varied_in_two_places_is_refused_by_name(tmp_path, body, said):
    """Fourth probe: a payload in [grid] and in [random] ran 4 points whose
    results.csv had two payload columns, the grid's values used by no run."""
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\n" + body)
    code, _, err = rpl("sweep", "s.toml", "--out", "o", cwd=tmp_path)
    assert code == EXIT_REFUSED and said in one_line(err), err
    assert not (tmp_path / "o").exists()


def test_sigint_to_a_shell_reading_a_pipe_is_the_ctrl_c_key(tmp_path):
    """Fourth probe: a SIGINT to the shell with piped input did nothing at all
    (prompt-toolkit hands it on as a key of its own, which no binding took):
    test() ran on.  Now it is the Ctrl-C key, as typed in a terminal: the
    arm inactive, the session going on; SIGTERM then ends it as quit (130)."""
    out = tmp_path / "out.txt"
    with open(out, "w") as transcript:
        child = subprocess.Popen([sys.executable, "-m", "nsklab.host.cli", "shell", "--workdir", str(tmp_path / "w"),
                                  "--speed", "1"], stdin=subprocess.PIPE, stdout=transcript, stderr=subprocess.STDOUT,
                                 text=True, start_new_session=True)  # fmt: skip
        try:
            _wait_for(lambda: "test: 3 cycles" in out.read_text())
            child.send_signal(signal.SIGINT)
            _wait_for(lambda: "Ctrl-C: inactive" in out.read_text(), seconds=20)
            child.stdin.write("status\n")
            child.stdin.flush()
            _wait_for(lambda: "controller inactive" in out.read_text(), seconds=20)
            child.send_signal(signal.SIGTERM)
            assert child.wait(timeout=30) == EXIT_INTERRUPTED
        finally:
            if child.poll() is None:
                child.kill()
    text = out.read_text()
    assert "bye:" in text and "rpl: interrupted" in text and "Traceback" not in text, text


def test_diff_of_a_set_that_lost_its_table_is_a_mixed_set_as_replay_says(tmp_path):
    """The final probe's left item, now mended: `rpl diff` of a log whose
    table was removed said "no divergence", exit 0, where `rpl replay` of it
    says a mixed set, exit 1."""
    folder = tmp_path / "set"
    folder.mkdir()
    for name in ("a.c", "b.c"):
        code, _, err = rpl("run", "--cycles", "1", "--freq", "1", "--amp", "0.3", "--out", name, cwd=folder)
        assert code == 0, err
    (folder / "a.c.aaaref.c").unlink()
    code, out, err = rpl("diff", "a.c", "a.c", cwd=folder)
    assert code == 1 and "MIXED SET" in out and "has lost its table a.c.aaaref.c" in out, (out, err)
    code, out, err = rpl("diff", "b.c", "b.c", cwd=folder)
    assert code == 0 and "no divergence" in out, (out, err)


def test_a_second_identification_cut_short_never_leaves_the_firsts_results(tmp_path, monkeypatch):
    """Fourth probe (a mixed folder): Ctrl-C during a second `identify
    oneshot --out idf` replaced idf/experiment's set while the first run's
    identified.json, .md and figures stayed, naming the new experiment as
    theirs.  The earlier results go first now."""
    from nsklab.host.identify import oneshot
    from nsklab.host.identify.report import ONESHOT_RESULTS, identify_oneshot

    folder = tmp_path / "idf"
    (folder / "experiment").mkdir(parents=True)
    (folder / "experiment" / "aaact.c").write_text("the first run's log\n")
    for name in ONESHOT_RESULTS:
        (folder / name).write_text("the first run's\n")
    (folder / "identified.json").write_text('{"method": "oneshot (the first run)"}')

    def cut(*args):
        raise KeyboardInterrupt  # in the second run's experiment

    monkeypatch.setattr(oneshot, "run_experiment", cut)
    with pytest.raises(KeyboardInterrupt):
        identify_oneshot((1, 2), None, out=folder)
    assert sorted(p.name for p in folder.iterdir()) == ["experiment"]


def test_ctrl_c_while_a_report_is_drawn_lands_after_its_last_file(tmp_path, monkeypatch):
    """Fourth probe (a mixed folder): Ctrl-C 20-400 ms into a second `rpl
    report --out rep` left its first figure beside the earlier report.md and
    the earlier run's other figures.  The figures and report.md are written
    with Ctrl-C held now: it lands after the last of them."""
    from nsklab.host.analysis import report

    monkeypatch.setattr(report, "_runs", lambda cycles, progress: {})
    monkeypatch.setattr(report, "statements", lambda results: [])
    monkeypatch.setattr(report, "report_markdown", lambda *args: "the new report\n")

    def figures(results, out):
        (out / "first.png").write_text("new")
        os.kill(os.getpid(), signal.SIGINT)  # the Ctrl-C as the first figure is on disk
        time.sleep(0.05)
        (out / "second.png").write_text("new")
        return ["first.png", "second.png"]

    monkeypatch.setattr(report, "_figures", figures)
    with pytest.raises(KeyboardInterrupt):
        report.make_report(tmp_path / "rep", cycles=1)
    assert (tmp_path / "rep" / "second.png").read_text() == "new"
    assert (tmp_path / "rep" / "report.md").read_text() == "the new report\n"


def test_sigterm_ends_a_command_started_with_ctrl_c_ignored(tmp_path):
    """`rpl … &` in a shell script starts with SIGINT ignored: SIGTERM, answered
    as Ctrl-C, must still end it (not be ignored with it).  A sweep in one
    process: a command that sets no Ctrl-C handler of its own."""
    (tmp_path / "s.toml").write_text("[base]\ncycles = 100\n[grid]\npayload = [0, 1, 2, 3]\n")

    def ignore_ctrl_c():
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    child = subprocess.Popen([sys.executable, "-m", "nsklab.host.cli", "sweep", "s.toml", "--out", "sw", "--workers",
                              "1"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True, preexec_fn=ignore_ctrl_c)  # fmt: skip
    try:
        _wait_for(lambda: (tmp_path / "sw" / "chunks").is_dir())
        time.sleep(0.5)
        child.send_signal(signal.SIGTERM)
        _, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == EXIT_INTERRUPTED and one_line(err) == "rpl: interrupted", err


@pytest.mark.parametrize("command", ["replay", "plot", "diff"])
def test_a_trajectory_given_as_a_log_is_named_a_trajectory(tmp_path, command):
    """Fourth probe: `rpl replay traj.tra` said "traj.tra.json: the sidecar
    lacks 'save_mode'", taking the trajectory's note for an upload's sidecar."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    args = ["traj.tra", "traj.tra"] if command == "diff" else ["traj.tra"]
    code, _, err = rpl(command, *args, cwd=tmp_path)
    line = one_line(err)
    assert code == EXIT_REFUSED and "traj.tra: is a trajectory (traj.tra.json is its note" in line, err


@pytest.mark.parametrize("name", ["heatmap.png", "distributions.png"])
@pytest.mark.parametrize("more", [[], ["--resume"], ["--records"]])
def test_a_sweep_never_removes_a_folder_in_a_figures_place(two_sweeps, tmp_path, name, more):
    """Fourth probe (a loss): a user's folder DIR/heatmap.png, with its files,
    was removed by the next sweep into DIR as "the earlier sweep's figure"."""
    import shutil

    folder = tmp_path / "f"
    shutil.copytree(two_sweeps, folder, symlinks=True)
    (folder / "plain" / name).mkdir()
    (folder / "plain" / name / "notes.txt").write_text("mine")
    before = _tree(folder)
    code, _, err = rpl("sweep", "rr.toml", "--out", "plain", "--workers", "1", "--chunk", "1", *more, cwd=folder)
    assert code == EXIT_REFUSED and f"plain/{name}: is a folder; an output never replaces one" in one_line(err), err
    assert _tree(folder) == before


def test_identify_never_removes_a_folder_in_a_results_place(tmp_path, monkeypatch):
    from nsklab.firmware import InputError
    from nsklab.host.identify import oneshot
    from nsklab.host.identify.report import identify_oneshot

    folder = tmp_path / "idf"
    (folder / "identified.md").mkdir(parents=True)
    (folder / "identified.md" / "notes.txt").write_text("mine")
    monkeypatch.setattr(oneshot, "run_experiment", lambda *args: pytest.fail("ran before the refusal"))
    with pytest.raises(InputError, match="identified.md: is a folder"):
        identify_oneshot((1, 2), None, out=folder)
    assert (folder / "identified.md" / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("body", [
    '[base]\ncycles = 1\ntraj = "traj.tra\\u0000x"\n',
    '[base]\ncycles = 1\ntraj = "\\u0000"\n',
    '[base]\ncycles = 1\nplant_friction = "p\\u0000.json"\n',
    '[base]\ncycles = 1\nfriction_params = "p\\u0000.json"\n',
    '[base]\ncycles = 1\n[grid]\ntraj = ["traj.tra", "x\\u0000.tra"]\n',
])  # fmt: skip
def test_a_file_name_with_a_nul_in_a_spec_is_one_line(tmp_path, body):
    """Fourth probe (a traceback): a NUL in a file name a spec gives reached
    os.path.realpath (ValueError: embedded null byte, internal error, exit 70)."""
    assert rpl("init", cwd=tmp_path)[0] == 0
    (tmp_path / "s.toml").write_text(body)
    code, _, err = rpl("sweep", "s.toml", "--out", "o", "--workers", "1", cwd=tmp_path)
    assert code == EXIT_REFUSED and "a file name holds no NUL character" in one_line(err), err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL])
def test_a_sweep_worker_killed_is_said_and_the_chunks_done_kept(tmp_path, signum):
    """Fifth probe: `kill` of one local worker (as an OOM kill) ended the
    sweep as an internal error (BrokenProcessPool, exit 70, a traceback file
    in the folder).  Now one line says what happened and how to go on."""
    (tmp_path / "s.toml").write_text('[base]\ncycles = 100\n[grid]\ncontroller = ["ACD", "ACS", "PD", "CT"]\n'
                                     "payload = [0, 2.5, 5, 7.5, 10, 12.5]\n")  # fmt: skip
    child = _spawn(["sweep", "s.toml", "--out", "sw", "--workers", "2", "--chunk", "6"], tmp_path)
    try:
        _wait_for(lambda: len(_children(child.pid)) >= 2)
        workers = _children(child.pid)
        time.sleep(0.5)
        os.kill(workers[0], signum)
        _, err = child.communicate(timeout=60)
        _wait_for(lambda: not any(_alive(w) for w in workers), seconds=15)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    line = one_line(err)
    going_on = "--resume" in line or "no point had finished, nothing is kept" in line  # chunks done, or none yet
    assert child.returncode == EXIT_INTERRUPTED and "a sweep worker ended abruptly" in line and going_on, err
    assert not list(tmp_path.glob("rpl-internal-error-*"))


def test_a_generation_whose_name_is_too_long_leaves_the_earlier_set_whole(tmp_path):
    """Fifth probe (a loss): `rpl run --out NAME` a second time with a name
    whose set fits 255 bytes but whose earlier generation (NAME.aaaref.c.1)
    does not: the log was moved to NAME.1, the rest stayed, the set split.
    Now the earlier set is put back whole, the run rescued (exit 4)."""
    name = "a" * 244 + ".c"
    code, _, err = rpl("run", "--out", name, "--cycles", "1", "--freq", "1", "--amp", "0.3", cwd=tmp_path)
    assert code == 0, err
    before = _tree(tmp_path)
    code, _, err = rpl(
        "run", "--out", name, "--cycles", "1", "--freq", "1", "--amp", "0.3", "--payload", "2", cwd=tmp_path
    )
    assert code == EXIT_RESCUED and "the run's data is kept in" in one_line(err), err
    after = {k: v for k, v in _tree(tmp_path).items() if not k.startswith("rpl-rescue-")}
    assert after == before
    code, out, err = rpl("replay", name, cwd=tmp_path)
    assert code == 0, (out, err)


@pytest.mark.parametrize("content", ["[base]\ncycles = 1\n", '{"my": "notes"}', "plain text"])
def test_a_file_under_a_chunks_name_that_is_no_chunk_is_refused_not_deleted(two_sweeps, tmp_path, content):
    """Fifth probe (a loss): a sweep without --resume deleted any file of
    DIR/chunks named like a chunk -- a user's notes, even the spec it read."""
    import shutil

    folder = tmp_path / "f"
    shutil.copytree(two_sweeps, folder, symlinks=True)
    (folder / "plain" / "chunks" / "00005.json").write_text(content)
    before = _tree(folder)
    code, _, err = rpl("sweep", "rr.toml", "--out", "plain", "--workers", "1", "--chunk", "1", cwd=folder)
    assert code == EXIT_REFUSED and "chunks/00005.json: is no chunk of a sweep" in one_line(err), err
    assert _tree(folder) == before


def test_a_file_named_records_is_never_removed_by_a_sweep(two_sweeps, tmp_path):
    import shutil

    folder = tmp_path / "f"
    shutil.copytree(two_sweeps, folder, symlinks=True)
    (folder / "plain" / "records").write_text("my notes")
    before = _tree(folder)
    for more in ([], ["--resume"]):
        code, _, err = rpl("sweep", "rr.toml", "--out", "plain", "--workers", "1", "--chunk", "1", *more, cwd=folder)
        assert code == EXIT_REFUSED and "records: is a file, no sweep's records folder" in one_line(err), err
        assert _tree(folder) == before


@pytest.mark.parametrize("earlier", [True, False])
def test_a_refused_identification_keeps_the_earlier_results_and_a_users_files(tmp_path, monkeypatch, earlier):
    """Sixth probe (a loss): a second `identify oneshot --out DIR` refused
    (exit 2) had first deleted the earlier identification's results, and a
    first one deleted a user's oneshot_link2.png in a folder no
    identification had written."""
    from nsklab.firmware import InputError
    from nsklab.host.identify import oneshot
    from nsklab.host.identify.report import identify_oneshot

    folder = tmp_path / "idf"
    folder.mkdir()
    (folder / "oneshot_link2.png").write_text("mine")
    if earlier:
        (folder / "identified.json").write_text('{"method": "oneshot (the first run)"}')

    def refused(*args):
        raise InputError("refused before the experiment changed anything")

    monkeypatch.setattr(oneshot, "run_experiment", refused)
    before = _tree(folder)
    with pytest.raises(InputError):
        identify_oneshot((1,), None, out=folder)
    assert _tree(folder) == before


@pytest.mark.parametrize("more", [[], ["--resume"]])
def test_a_users_figure_in_a_folder_no_sweep_drew_into_is_kept(two_sweeps, tmp_path, more):
    """Sixth probe (a loss): a user's own heatmap.png in a folder that never
    held a sweep (or beside a 1-D sweep, which draws none) was removed as
    "the earlier sweep's"."""
    import shutil

    folder = tmp_path / "f"
    shutil.copytree(two_sweeps, folder, symlinks=True)
    fresh = folder / "proj"
    fresh.mkdir()
    for place in (fresh, folder / "plain"):
        (place / "heatmap.png").write_text("my own figure")
        (place / "distributions.png").write_text("my dist")
    for out in ("proj", "plain"):
        code, _, err = rpl("sweep", "rr.toml", "--out", out, "--workers", "1", "--chunk", "1", *more, cwd=folder)
        assert code == 0 and "removed" not in err, err
        assert (folder / out / "heatmap.png").read_text() == "my own figure"


def test_show_of_a_sweep_run_with_another_workdir_names_it(tmp_path):
    """Sixth probe (silent): --show of a sweep run with --workdir W3 printed a
    command without it; pasted, it ran the current folder's file of that name."""
    import shlex

    (tmp_path / "W3").mkdir()
    assert rpl("init", cwd=tmp_path / "W3")[0] == 0
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\ntraj = "traj.tra"\n[grid]\npayload = [0, 1]\n')
    code, _, err = rpl("sweep", "s.toml", "--out", "sw", "--workers", "1", "--workdir", "W3", cwd=tmp_path)
    assert code == 0, err
    code, out, err = rpl("sweep", "sw", "--show", "0", cwd=tmp_path)
    words = shlex.split(out)
    assert code == 0 and words[words.index("--workdir") + 1] == os.path.realpath(tmp_path / "W3"), (out, err)


def test_an_output_named_by_a_link_to_a_pipe_or_device_is_refused(tmp_path):
    """Sixth probe (a loss, as root: /dev/stdout replaced): `rpl run --out
    mystdout`, a link to /proc/self/fd/1, made mystdout a regular file."""
    (tmp_path / "mystdout").symlink_to("/proc/self/fd/1")
    (tmp_path / "null.c").symlink_to("/dev/null")
    from tests.host.cli_helpers import rpl as rpl_process  # standard output a pipe, as `| cat`

    for name, said in (("mystdout", "is a process's open file"), ("null.c", "is a symlink to a")):
        code, _, err = rpl_process("run", "--out", name, "--cycles", "1", "--freq", "1", "--amp", "0.3", cwd=tmp_path)
        assert code == EXIT_REFUSED and f"{name}: {said}" in one_line(err), err
        assert (tmp_path / name).is_symlink()


def test_a_users_hidden_folder_with_a_leftovers_prefix_is_kept(two_sweeps, tmp_path):
    """Sixth probe (a loss): any sweep removed `.retired-*` and `.row-*.new-*`
    entries in its --out folder by their prefix (a user's thesis drafts)."""
    import shutil

    folder = tmp_path / "f"
    shutil.copytree(two_sweeps, folder, symlinks=True)
    for place in (folder / "proj", folder / "rec"):
        (place / ".retired-thesis-drafts").mkdir(parents=True, exist_ok=True)
        (place / ".retired-thesis-drafts" / "ch1.tex").write_text("draft")
        (place / ".row-3.new-york").mkdir()
    (folder / "rec" / ".retired-row-00001-99").mkdir()  # what a kill -9 of a sweep leaves: cleared
    for out in ("proj", "rec"):
        code, _, err = rpl("sweep", "rr.toml", "--out", out, "--workers", "1", "--chunk", "1", "--records", cwd=folder)
        assert code == 0, err
        assert (folder / out / ".retired-thesis-drafts" / "ch1.tex").read_text() == "draft"
        assert (folder / out / ".row-3.new-york").is_dir()
    assert not (folder / "rec" / ".retired-row-00001-99").exists()


def test_a_refused_init_keeps_the_special_file_it_names(tmp_path):
    """Sixth probe (a loss): `rpl init` beside a FIFO traj.tra.json refused it
    ("it is never moved or replaced"), then removed it in its clean-up."""
    os.mkfifo(tmp_path / "traj.tra.json")
    code, _, err = rpl("init", cwd=tmp_path)
    assert code == EXIT_REFUSED and "traj.tra.json: is a FIFO" in one_line(err), err
    assert (tmp_path / "traj.tra.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["traj.tra.json"]  # refused before any of the set is written


def test_ctrl_c_while_the_shell_waits_for_its_last_upload_lands_after_it(tmp_path, monkeypatch):
    """Sixth probe (a loss): Ctrl-C as the terminal shell waited at its end
    for an upload typed just before quit cut that upload, unsaid.  The end
    of the session holds Ctrl-C now: the upload is written, then exit 130."""
    from prompt_toolkit.input import create_pipe_input
    from prompt_toolkit.output import DummyOutput

    from nsklab.host.lab.pc import LabPC
    from nsklab.host.shell import run_shell

    done = []

    def finish_then_ctrl_c(self):
        os.kill(os.getpid(), signal.SIGINT)  # the Ctrl-C while the upload is still being written
        time.sleep(0.05)
        done.append("written")

    monkeypatch.setattr(LabPC, "finish_uploads", finish_then_ctrl_c)
    with create_pipe_input() as pipe:
        pipe.send_text("quit\r")
        with pytest.raises(KeyboardInterrupt):
            run_shell(tmp_path / "w", speed=None, input=pipe, output=DummyOutput())
    assert done == ["written"]
