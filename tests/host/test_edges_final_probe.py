"""The final hostile probe of issue 23 (its findings, each as the user meets
it): a resumed chunk's rows checked before reuse, another upload's log or a
missing table reported as a mixed set (exit 1), a socket named as a file,
a float32 value that would be stored as 0."""

import hashlib
import json
import re
import socket

import pytest

from nsklab.host.batch.sweep import RESULT_COLUMNS, _chunk_digest, _Chunks
from nsklab.host.cli import main
from tests.host.cli_helpers import copy_set, one_line

EXIT_DIFFERS, EXIT_REFUSED = 1, 2


def rpl(*args, cwd) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``rpl ARGS`` run in `cwd`, in this
    process (cli.main, as the console entry calls it: no interpreter start
    for each case; the cases that need a process of their own spawn one)."""
    import contextlib
    import io
    import os

    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        os.chdir(here)
    return code, out.getvalue(), err.getvalue()


def forged(store: _Chunks, n: int, rows) -> None:
    """Chunk file `n` holding `rows`, with the sha256 a chunk of them has: an
    edit by someone who knows the format (a digest is integrity, not trust)."""
    timing = {"instance_ticks": 10}
    body = {"key": store.key, "rows": rows, "timing": timing, "sha256": _chunk_digest(store.key, n, rows, timing)}
    store.path(n).write_text(json.dumps(body))


GOOD = [0.125, 0.5, 0.01, 0.02, 0, 0, "ok"]


@pytest.mark.parametrize("row, said", [
    (["abc", *GOOD[1:]], "norm1 'abc' is no number"),
    ([float("nan"), *GOOD[1:]], "norm1 nan in a run that did not stop"),
    ([*GOOD[:3], -1.0, *GOOD[4:]], "max2 -1.0 is beyond any run's (0 to 1e+12 rad)"),
    ([*GOOD[:4], 1.5, *GOOD[5:]], "saturated 1.5 is no count"),
    ([*GOOD[:5], True, "ok"], "VI_faults True is no count"),
    ([*GOOD[:6], "fine"], "status 'fine'"),
    ([*GOOD[:6], "interrupted"], "status 'interrupted'"),  # an interrupted run is never kept as done
    (GOOD[:6], "6 values, not 7"),
])  # fmt: skip
def test_a_chunk_with_a_valid_digest_but_no_runs_row_is_recomputed(tmp_path, row, said):
    """Probe: a forged chunk (sha256 recomputed) with norm 'abc' reached
    results.csv and then a ValueError (internal error, exit 70); a NaN norm
    of a run that did not stop was reused silently."""
    store = _Chunks(tmp_path, "key", resume=True)
    forged(store, 0, [GOOD, row])
    assert store.done(0, 2) is None
    assert store.stale == [f"00000.json: its row 1 is no run's row ({said})"]


def test_a_stopped_runs_row_may_hold_a_non_finite_figure_and_is_reused(tmp_path):
    store = _Chunks(tmp_path, "key", resume=True)
    stopped = [float("inf"), 0.5, float("nan"), 0.02, 3, 1, "stopped at tick 5814"]
    forged(store, 0, [GOOD, stopped])
    rows, _ = store.done(0, 2)
    assert [list(r) for r in rows][0] == GOOD and rows[1][-1] == "stopped at tick 5814"
    assert store.stale == []


def test_a_chunk_with_the_wrong_count_of_rows_says_both_counts(tmp_path):
    store = _Chunks(tmp_path, "key", resume=True)
    forged(store, 0, [GOOD])
    assert store.done(0, 2) is None and store.stale == ["00000.json holds 1 rows, not 2"]


def test_a_forged_chunk_on_the_command_line_is_recomputed_not_an_internal_error(tmp_path):
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\ntraj = "sin"\namp = 0.3\nfreq = 1.0\n'
                                     '[grid]\ncontroller = ["PD", "ACD"]\n')  # fmt: skip
    code, _, err = rpl("sweep", "s.toml", "--out", "sw", "--workers", "1", "--chunk", "1", cwd=tmp_path)
    assert code == 0, err
    fresh = (tmp_path / "sw" / "results.csv").read_bytes()
    chunk = tmp_path / "sw" / "chunks" / "00001.json"
    data = json.loads(chunk.read_text())
    data["rows"][0][0] = "abc"
    data["sha256"] = _chunk_digest(data["key"], 1, data["rows"], data["timing"])
    chunk.write_text(json.dumps(data))
    code, _, err = rpl("sweep", "s.toml", "--out", "sw", "--workers", "1", "--chunk", "1", "--resume", cwd=tmp_path)
    assert code == 0 and "internal error" not in err, err
    assert "recomputes 1 chunk(s)" in err and "00001.json: its row 0 is no run's row (norm1 'abc'" in err
    assert (tmp_path / "sw" / "results.csv").read_bytes() == fresh
    assert len(RESULT_COLUMNS) == 7


# -- a set holding another upload's log, or missing its table, is a mixed set (exit 1) -------------------------


@pytest.fixture(scope="module")
def two_uploads(tmp_path_factory):
    """a.c (one cycle) and b.c (two cycles) in one folder: two sets of different lengths."""
    folder = tmp_path_factory.mktemp("uploads")
    for name, cycles in (("a.c", "1"), ("b.c", "2")):
        code, _, err = rpl("run", "--cycles", cycles, "--freq", "1", "--amp", "0.3", "--save", "0", "--out", name,
                           cwd=folder)  # fmt: skip
        assert code == 0, err
    assert (folder / "a.c.aaaref.c").exists() and (folder / "b.c.json").exists()
    return folder


def test_another_uploads_log_of_another_length_is_a_mixed_set(two_uploads, tmp_path):
    """Probe: `cp b.c a.c; rpl replay a.c` said '8744 records, the sidecar
    says 16376', exit 2 (bad input), where a mixed set is exit 1."""
    folder = copy_set(two_uploads, tmp_path / "set")
    (folder / "a.c").write_bytes((folder / "b.c").read_bytes())
    code, out, err = rpl("replay", "a.c", cwd=folder)
    assert code == EXIT_DIFFERS, (out, err)
    assert "MIXED SET OR EDITED FILE" in out and "a.c is not the file this sidecar was written with" in out


def test_another_save_modes_log_is_a_mixed_set(tmp_path):
    for mode, name in (("0", "a.c"), ("1", "b.c")):
        code, _, err = rpl("run", "--cycles", "1", "--freq", "1", "--amp", "0.3", "--save", mode, "--out", name,
                           cwd=tmp_path)  # fmt: skip
        assert code == 0, err
    (tmp_path / "a.c").write_bytes((tmp_path / "b.c").read_bytes())
    code, out, err = rpl("replay", "a.c", cwd=tmp_path)
    assert code == EXIT_DIFFERS and "MIXED SET OR EDITED FILE" in out and "save mode 0" in out, (out, err)


def test_a_set_whose_reference_table_is_gone_is_not_called_whole(two_uploads, tmp_path):
    """Probe: with a.c.aaaref.c removed, `rpl replay a.c` said bit-identical, exit 0."""
    folder = copy_set(two_uploads, tmp_path / "set")
    (folder / "a.c.aaaref.c").unlink()
    code, out, err = rpl("replay", "a.c", cwd=folder)
    assert code == EXIT_DIFFERS, (out, err)
    assert "a.c.aaaref.c, the reference table of this set" in out and "is missing" in out
    code, out, err = rpl("replay", "b.c", cwd=folder)
    assert code == 0 and "bit-identical" in out, (out, err)  # the other set, whole, is untouched


# -- a socket, and a float32 value that would be stored as 0 -----------------------------------------------------


def test_a_socket_named_as_a_trajectory_is_refused_by_what_it_is(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    server = socket.socket(socket.AF_UNIX)
    try:
        server.bind("sock.tra")
        assert main(["run", "--traj", "sock.tra", "--dry-run"]) == EXIT_REFUSED
    finally:
        server.close()
    assert "sock.tra: is a socket, not a regular file" in one_line(capsys.readouterr().err)


@pytest.mark.parametrize("value", ["1e-50", "-1e-46", "7e-46"])
def test_a_float32_value_that_would_be_stored_as_zero_is_refused(tmp_path, value):
    code, _, err = rpl("run", "--dry-run", "--set", f"VF_kp1={value}", cwd=tmp_path)
    assert code == EXIT_REFUSED, err
    assert "below its smallest" in one_line(err) and "stored as 0" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", ["0", "-0", "1e-45", "1e-40"])
def test_zero_and_float32s_smallest_values_are_taken(tmp_path, value):
    code, _, err = rpl("run", "--dry-run", "--set", f"VF_kp1={value}", cwd=tmp_path)
    assert code == 0, err


def test_the_forged_digest_is_the_one_chunks_carry(tmp_path):
    store = _Chunks(tmp_path, "key", resume=True)
    store.write(0, [GOOD], {"instance_ticks": 10})
    data = json.loads(store.path(0).read_text())
    text = json.dumps({"key": "key", "chunk": 0, "rows": [GOOD], "timing": {"instance_ticks": 10}}, sort_keys=True)
    assert data["sha256"] == hashlib.sha256(text.encode()).hexdigest()


def test_a_run_without_upload_writes_nothing_even_in_an_empty_folder(tmp_path):
    """Probe: `rpl run --no-upload` in an empty folder wrote aaa.c, address.c,
    addresss.c, traj.tra and its note ('run only: write no lab files')."""
    empty, lab = tmp_path / "empty", tmp_path / "lab"
    empty.mkdir()
    assert main(["init", str(lab)]) == 0
    rows = []
    for folder in (empty, lab):
        code, out, err = rpl("run", "--workdir", str(folder), "--cycles", "1", "--freq", "1", "--amp", "0.3",
                             "--no-upload", "--json", cwd=tmp_path)  # fmt: skip
        assert code == 0, err
        rows.append(json.loads(out))
    assert list(empty.iterdir()) == []
    assert rows[0]["norm1"] == rows[1]["norm1"] and rows[0]["max2"] == rows[1]["max2"]  # the same gains: Section 5.2's


def test_a_chunk_beyond_its_limit_is_refused_before_anything_is_built(tmp_path):
    """Probe: `--chunk 300000` for 300000 random points ran on (a chunk is the
    instances a worker holds at once: about 190 MB a 1000 where rows save)."""
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\n[random]\nn = 20000\nFc1 = {uniform = [0.5, 2.0]}\n")
    code, _, err = rpl("sweep", "s.toml", "--out", "sw", "--chunk", "10001", "--workers", "1", cwd=tmp_path)
    assert code == EXIT_REFUSED, err
    assert "--chunk 10001: at most 10000 instances a batch" in one_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_show_joins_a_value_that_starts_with_a_dash_to_its_option(tmp_path):
    """Probe: a row over the file -n.tra was shown as `--traj -n.tra`, which
    rpl refuses (argparse takes -n.tra for an option): not the row's run."""
    import shlex
    import subprocess
    import sys

    from nsklab import traj

    traj.write_tra(tmp_path / "-n.tra", traj.sine(0.3, 1.0, 0.3, 1.0))
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\ntraj = "-n.tra"\n[grid]\ncontroller = ["PD"]\n')
    code, _, err = rpl("sweep", "s.toml", "--out", "sw", "--workers", "1", cwd=tmp_path)
    assert code == 0, err
    code, shown, err = rpl("sweep", "sw", "--show", "0", cwd=tmp_path)
    assert code == 0 and "--traj=-n.tra" in shown, (shown, err)
    words = shlex.split(shown)
    assert words[:2] == ["rpl", "run"]
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", *words[1:], "--json"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    row = (tmp_path / "sw" / "results.csv").read_text().splitlines()[1]
    assert repr(json.loads(done.stdout)["norm1"]) in row


@pytest.mark.parametrize("base, grid, said", [
    ('traj = "t.tra"\namp = 0.25', 'controller = ["PD"]', "the point controller = 'PD': amp shape the sine"),
    ('traj = "circle"', "freq = [0.2, 0.5]", "the point freq = 0.5: freq shape the sine"),
])  # fmt: skip
def test_a_sweep_refuses_the_sines_shape_with_another_trajectory_as_rpl_run_does(tmp_path, base, grid, said):
    """Probe: a sweep took amp with a traj file and ignored it; the row's
    --show was then a command rpl run refuses."""
    from nsklab import traj

    traj.write_tra(tmp_path / "t.tra", traj.sine(0.3, 1.0, 0.3, 1.0))
    (tmp_path / "s.toml").write_text(f"[base]\ncycles = 1\n{base}\n[grid]\n{grid}\n")
    code, _, err = rpl("sweep", "s.toml", "--out", "sw", "--workers", "1", cwd=tmp_path)
    assert code == EXIT_REFUSED, err
    assert said in one_line(err) and "has its own shape: leave them out" in err
    assert not (tmp_path / "sw").exists()


def test_the_shells_upload_never_replaces_a_file_the_session_read(tmp_path, capsys):
    """Probe (a loss): `load ok.tra`, a save, then `upload ok.tra` replaced the
    trajectory the session had loaded with the log (only traj.tra itself was
    protected); its sidecar then named the log as its own trajectory."""
    from nsklab import traj
    from nsklab.host.lab.pc import init_workdir

    init_workdir(tmp_path)
    traj.write_tra(tmp_path / "ok.tra", traj.sine(0.3, 1.0, 0.3, 1.0))
    (tmp_path / "p2.c").write_bytes((tmp_path / "addresss.c").read_bytes())
    before = {n: (tmp_path / n).read_bytes() for n in ("ok.tra", "ok.tra.json", "p2.c")}
    script = ("wait until idle\ntype load ok.tra\nwait until idle\ntype params p2.c\nwait until idle\n"
              "type run 2\nwait 0.5 s\nkey F12\nwait until idle\n"
              "type upload ok.tra\ntype upload ok.tra.json\ntype upload p2.c\ntype upload fine.c\n"
              "wait until idle\n")  # fmt: skip
    (tmp_path / "s.rpl").write_text(script)
    assert main(["shell", "--script", str(tmp_path / "s.rpl"), "--workdir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ("ok.tra", "p2.c"):
        assert f"{name}: is an input of this session" in out, out
    assert {n: (tmp_path / n).read_bytes() for n in before} == before
    assert not (tmp_path / "ok.tra.1").exists() and (tmp_path / "fine.c").exists(), out


def test_a_piped_shell_writes_every_answer_to_an_output_that_is_no_terminal(tmp_path):
    """Probe: 40 lines piped at once, output into a pipe: the full-screen
    pane was drawn into it, and only the last 3 answers were ever written."""
    import subprocess
    import sys

    lines = "".join(f"set VF_kp1 {n}\n" for n in range(1, 41)) + "set VF_kp1 nan\nquit\n"
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "shell", "--speed", "max", "--workdir",
                           str(tmp_path / "w")], input=lines, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = done.stdout.splitlines()
    for n in range(1, 41):
        at = out.index(f"rpl> set VF_kp1 {n}")
        assert out[at + 1] == f"VF_kp1 = {n} (from the next tick)"
    assert "VF_kp1 is a float32 and takes a finite number, got nan" in out
    assert "\x1b" not in done.stdout and "\r" not in done.stdout  # plain lines, no screen drawn into the pipe


def test_the_transcript_never_holds_up_the_ticking_thread_when_nobody_reads():
    import threading

    from nsklab.host.shell import transcript

    release = threading.Event()

    class Stuck:
        written: list = []

        def write(self, text):
            release.wait(10)  # a reader that does not read: the pipe is full
            self.written.append(text)

        def flush(self):
            pass

    t = transcript.Transcript(Stuck())
    for n in range(transcript.MAX_QUEUED * 2):
        t.add(f"line {n}")  # returns at once, however many
    release.set()
    t.close()
    text = "".join(Stuck.written)
    assert "earlier lines not written: the output was not read" in text
    assert text.endswith(f"line {transcript.MAX_QUEUED * 2 - 1}\n")


@pytest.mark.parametrize("terminal_out", [True, False])
def test_quit_with_the_input_pipe_still_open_ends_cleanly(tmp_path, terminal_out):
    """Probe: `(echo quit; sleep 2) | rpl shell` aborted at exit ("Fatal
    Python error: _enter_buffered_busy", exit 134): the line feeder still
    waited in sys.stdin's buffered reader."""
    import os
    import subprocess
    import sys
    import time

    master, slave = os.openpty() if terminal_out else (None, None)
    out = slave if terminal_out else subprocess.PIPE
    argv = [sys.executable, "-m", "nsklab.host.cli", "shell", "--speed", "max", "--workdir", str(tmp_path / "w")]
    child = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=out, stderr=subprocess.PIPE)
    try:
        child.stdin.write(b"quit\n")
        child.stdin.flush()
        deadline = time.monotonic() + 60
        while child.poll() is None and time.monotonic() < deadline:  # the pipe stays open until the shell has left
            if terminal_out:
                import select

                if select.select([master], [], [], 0.1)[0]:
                    os.read(master, 1 << 16)
            else:
                time.sleep(0.1)
        status = child.wait(timeout=10)
        err = child.stderr.read().decode(errors="replace")
    finally:
        child.stdin.close()
        if terminal_out:
            os.close(master)
            os.close(slave)
        if child.poll() is None:
            child.kill()
    assert status == 0 and "Fatal Python error" not in err, (status, err)


@pytest.mark.parametrize("to_group, times", [(False, 1), (True, 3)])
def test_ctrl_c_in_a_sweep_with_workers_ends_it_without_waiting_for_a_chunk(tmp_path, to_group, times):
    """Probe (a hang): Ctrl-C 3 s into a 2-worker sweep of 6-point chunks of
    100 cycles ended it 60 s later -- a queued chunk ran whole in a worker
    that had spent its SIGINT, and shutdown waited for it.  Now the workers
    are ended at once; the chunks finished before are kept.  Pressed again
    (an impatient user), a worker's own KeyboardInterrupt printed its
    traceback, or deadlocked the pool's shutdown: the workers ignore it now."""
    import os
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "s.toml").write_text('[base]\ncycles = 100\n[grid]\ncontroller = ["ACD", "ACS", "PD", "CT"]\n'
                                     "payload = [0, 2.5, 5, 7.5, 10, 12.5]\n")  # fmt: skip
    child = subprocess.Popen([sys.executable, "-m", "nsklab.host.cli", "sweep", "s.toml", "--out", "sw", "--workers",
                              "2", "--chunk", "6"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + 60
    while not (tmp_path / "sw" / "chunks").is_dir() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # the workers are in their first chunks (each about a minute here)
    for _ in range(times):
        (os.killpg if to_group else os.kill)(child.pid, signal.SIGINT)
        time.sleep(0.05)
    try:
        _, err = child.communicate(timeout=30)  # a chunk's whole run would be longer
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    assert child.returncode == 130 and one_line(err) == "rpl: interrupted", err
    left = subprocess.run(["pgrep", "-g", str(child.pid)], capture_output=True, text=True).stdout.split()
    assert left == []  # no worker left running
    assert not (tmp_path / "sw").exists()  # no chunk was done: the folder the sweep made is not left empty


@pytest.fixture(scope="module")
def recorded_sweep(tmp_path_factory):
    """A 2-row sweep with --records: rr/records/row-00000, row-00001."""
    folder = tmp_path_factory.mktemp("recorded")
    (folder / "two.toml").write_text('[base]\ncycles = 1\nfreq = 1.0\namp = 0.3\n[grid]\ncontroller = ["PD", "ACD"]\n')
    (folder / "one.toml").write_text("[base]\ncycles = 1\nfreq = 1.0\namp = 0.3\n")
    code, _, err = rpl("sweep", "two.toml", "--out", "rr", "--records", "--workers", "1", cwd=folder)
    assert code == 0, err
    return folder


@pytest.mark.parametrize("damage, said", [
    ("note in a past row", "rr/records/row-00001/mine.txt: is no file of a sweep's row record"),
    ("note in a row", "rr/records/row-00000/mine.txt: is no file of a sweep's row record"),
    ("fifo as a log", "rr/records/row-00000/aaact.c: is no file of a sweep's row record"),
    ("own folder", "rr/records/mystuff: is no row record of a sweep"),
])  # fmt: skip
@pytest.mark.parametrize("records", [True, False])
def test_a_sweep_never_deletes_another_writers_file_in_its_records(recorded_sweep, tmp_path, damage, said, records):
    """Probe (a loss): a user's file in records/row-00007 was removed with
    the row by a shorter sweep; a FIFO in a row's log place was replaced."""
    import os
    import shutil

    folder = tmp_path / "f"
    shutil.copytree(recorded_sweep, folder, symlinks=True)
    records_dir = folder / "rr" / "records"
    if damage == "fifo as a log":
        (records_dir / "row-00000" / "aaact.c").unlink()
        os.mkfifo(records_dir / "row-00000" / "aaact.c")
    elif damage == "own folder":
        (records_dir / "mystuff").mkdir()
        (records_dir / "mystuff" / "mine.txt").write_text("precious")
    else:
        row = "row-00001" if damage == "note in a past row" else "row-00000"
        (records_dir / row / "mine.txt").write_text("precious")
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    code, _, err = rpl("sweep", "one.toml", "--out", "rr", "--workers", "1", *(["--records"] if records else []),
                       cwd=folder)  # fmt: skip
    assert code == EXIT_REFUSED, err
    assert said in one_line(err) and "move it, or give another --out" in err
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before


@pytest.mark.parametrize("name, said", [
    (".rpl_history", "is an input of this session (the script, a lab file or the history)"),
    ("aaact.c.json", "is the name of a sidecar of an upload set"),
    ("aaact.c.rec.npz", "is the name of a record of an upload set"),
    ("first.c.aaaref.c", "is the name of a reference table of an upload set"),
])  # fmt: skip
def test_a_recording_never_takes_the_history_or_a_name_an_upload_gives(tmp_path, capsys, name, said):
    """Probe: `--record .rpl_history` wrote the recording as the shell's
    history; `--record aaact.c.json` was refused only by test()'s upload at
    the end, which then lost the F12 save."""
    (tmp_path / "s.rpl").write_text("wait 2 ticks\n")
    argv = ["shell", "--script", str(tmp_path / "s.rpl"), "--workdir", str(tmp_path), "--record", str(tmp_path / name)]
    assert main(argv) == EXIT_REFUSED
    assert said in one_line(capsys.readouterr().err)
    assert not (tmp_path / name).exists()


def test_plot_show_without_a_window_says_so_in_one_line(two_uploads, tmp_path, monkeypatch, capsys):
    folder = copy_set(two_uploads, tmp_path / "set")
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    assert main(["plot", str(folder / "a.c"), "--show"]) == 0
    said = capsys.readouterr()
    assert "wrote" in said.out and (folder / "a.c.tracking.png").exists()
    assert said.err.startswith("rpl plot: --show: no window can be opened here") and said.err.count("\n") == 1


@pytest.mark.parametrize("how", ["swapped", "copied"])
def test_a_chunk_under_another_chunks_name_is_never_reused(tmp_path, how):
    """Probe (wrong rows, silently): 00000.json and 00001.json swapped (or
    one copied over the other) were reused, each chunk's rows on the other's
    points: every chunk of a sweep had the same key and digest inputs."""
    store = _Chunks(tmp_path, "key", resume=True)
    store.write(0, [GOOD], {"instance_ticks": 10})
    store.write(1, [[*GOOD[:6], "stopped at tick 7"]], {"instance_ticks": 10})
    first, second = store.path(0).read_bytes(), store.path(1).read_bytes()
    store.path(1).write_bytes(first)
    if how == "swapped":
        store.path(0).write_bytes(second)
    assert store.done(1, 1) is None and "00001.json edited, truncated or another chunk's" in store.stale[0]
    assert (store.done(0, 1) is None) == (how == "swapped")


DIGITS_310 = "1" * 310  # past a float's range, within TOML's and Python's int limits


@pytest.mark.parametrize("stage", [f"ResolverOffset(link=1, counts={DIGITS_310})",
                                   f"DacGain(link={DIGITS_310}, gain=1)",
                                   f"ResolverNoise(sigma=1.0, seed={DIGITS_310})"])  # fmt: skip
def test_a_stage_with_a_number_past_a_floats_range_is_one_line(tmp_path, capsys, monkeypatch, stage):
    """Probe: OverflowError (internal error, exit 70) from math.isfinite of a 310-digit int."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--dry-run", "--stage", stage]) == EXIT_REFUSED
    assert "is beyond its range, got a whole number of 310 digits" in one_line(capsys.readouterr().err)


@pytest.mark.parametrize("body, key", [
    (f"[grid]\nVF_kp1 = [{DIGITS_310}]", "grid.VF_kp1[0]"),
    (f"[grid]\nFc1 = {{scale = [{DIGITS_310}]}}", "grid.Fc1.scale[0]"),
    (f"[random]\nn = 2\npayload = {{uniform = [0, {DIGITS_310}]}}", "random.payload.uniform[1]"),
    (f"[base.set]\nVF_kp1 = {DIGITS_310}", "base.set.VF_kp1"),
    (f'[base]\nstages = ["DacGain(link=2, gain={DIGITS_310})"]', None),
])  # fmt: skip
def test_a_spec_with_a_number_past_a_floats_range_is_one_line_naming_its_key(tmp_path, capsys, body, key):
    """Probe: OverflowError (internal error, exit 70) from float() of a
    310-4300-digit whole number, in every place a spec takes a number."""
    head = "[base]\ncycles = 1\n" if not body.startswith("[base]") else ""
    (tmp_path / "s.toml").write_text(head + body + ("\ncycles = 1\n" if body.startswith("[base]\n") else "\n"))
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--workers", "1"]) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert (f"{key}: a whole number of 310 digits, beyond a float's range" in line) if key else "310 digits" in line
    assert not (tmp_path / "o").exists()


def test_ctrl_c_while_a_run_uploads_is_said_and_the_upload_kept(tmp_path, monkeypatch, capsys):
    """Probe: a Ctrl-C after the last tick (while the upload was written, the
    statistics made) was swallowed: the normal summary, exit 0."""
    import os
    import signal

    from nsklab.host.lab import pc

    real = pc.write_run_files

    def upload_with_a_ctrl_c(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # the terminal's Ctrl-C, as the set is written
        return real(*args, **kwargs)

    monkeypatch.setattr(pc, "write_run_files", upload_with_a_ctrl_c)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--cycles", "1", "--freq", "1", "--amp", "0.3", "--save", "0"]) == 130
    said = capsys.readouterr()
    assert one_line(said.err) == ("rpl: interrupted after the run's last tick: the run is complete, its upload "
                                  "aaact.c written")  # fmt: skip
    assert main(["replay", "aaact.c"]) == 0


def test_ctrl_c_while_a_script_uploads_keeps_the_upload(tmp_path, monkeypatch, capsys):
    """Probe: Ctrl-C while a script's upload (test()'s, or `upload ct.c`) was
    written dropped it: exit 130 and no word of the thousands of saved records."""
    import os
    import signal

    from nsklab.host.lab import pc

    real = pc.write_or_rescue

    def upload_with_a_ctrl_c(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        return real(*args, **kwargs)

    monkeypatch.setattr(pc, "write_or_rescue", upload_with_a_ctrl_c)
    (tmp_path / "s.rpl").write_text("wait 5 s\nkey F12\nwait until idle\nwait 1 s\n")
    assert main(["shell", "--script", str(tmp_path / "s.rpl"), "--workdir", str(tmp_path)]) == 130
    said = capsys.readouterr()
    assert "uploaded 16376 records of save mode 5 to aaact.c" in said.out and "rpl: interrupted" in said.err
    monkeypatch.setattr(pc, "write_or_rescue", real)
    assert main(["replay", str(tmp_path / "aaact.c")]) == 0


def peer_that(answer: bytes | None, drip: float = 0.0):
    """A TCP peer on 127.0.0.1 that, on each connection, sends `answer` (None:
    nothing; with `drip`, a byte every `drip` s) and stays silent until the
    test ends; returns (address, stop)."""
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    done = threading.Event()

    def talk(conn):
        with conn:
            for at in range(len(answer or b"")) if drip else ([0] if answer else []):
                conn.sendall(answer[at : at + 1] if drip else answer)
                if done.wait(drip):
                    return
            done.wait(10)

    def serve():
        server.settimeout(10)
        while not done.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                return
            threading.Thread(target=talk, args=(conn,), daemon=True).start()

    threading.Thread(target=serve, daemon=True).start()

    def stop():
        done.set()
        server.close()

    return f"127.0.0.1:{server.getsockname()[1]}", stop


@pytest.mark.parametrize("answer, said", [
    (b"HTTP/1.1 400 Bad Request\r\n\r\n", "the peer there is no Dask scheduler (it began with 'HTTP/1.1'"),
    (None, "no scheduler answers (no greeting within 0.5 s of the connection"),
    (b"\x10\x00\x00\x00\x00\x00\x00\x00", "no scheduler answers (its handshake of 16 bytes did not come within 0.5 s)"),
])  # fmt: skip
def test_a_peer_that_is_no_dask_scheduler_is_refused_before_dask_reads_it(answer, said):
    """Probe: a peer answering HTTP made Dask allocate 3.07 EiB (MemoryError,
    exit 70); a silent one, or one sending a length and no more, hung the sweep."""
    from nsklab.host.batch.scheduler import check_scheduler
    from nsklab.host.batch.spec_values import SweepError

    address, stop = peer_that(answer)
    try:
        with pytest.raises(SweepError, match=re.escape(said)):
            check_scheduler(address, seconds=0.5)
    finally:
        stop()


def test_a_peer_that_drips_its_greeting_is_refused_in_the_time_said():
    """Third probe: the limit was per recv(), so a byte every 9 s held the sweep for minutes."""
    from nsklab.host.batch.scheduler import check_scheduler
    from nsklab.host.batch.spec_values import SweepError

    address, stop = peer_that(b"\x10" + b"\x00" * 7 + b"x" * 16, drip=0.2)
    try:
        with pytest.raises(SweepError, match="no scheduler answers"):
            check_scheduler(address, seconds=0.5)
    finally:
        stop()


def test_a_peer_that_greets_and_then_talks_nonsense_is_one_line_not_dasks_traceback(capsys):
    """Third probe: past the greeting, Dask's own connection raised struct.error
    or MemoryError (internal error, exit 70) or logged a traceback, or hung."""
    from nsklab.host.batch.scheduler import check_scheduler, connect_client
    from nsklab.host.batch.spec_values import SweepError

    address, stop = peer_that(b"\x40" + b"\x00" * 7 + b"\xff" * 64)
    try:
        check_scheduler(address, seconds=2)  # a greeting of the right length
        with pytest.raises(SweepError, match="no scheduler answers"):
            connect_client(address, seconds=3)
    finally:
        stop()
    assert "Traceback" not in capsys.readouterr().err


def test_a_dask_scheduler_passes_the_check_and_an_empty_address_is_refused(tmp_path, capsys):
    from distributed import LocalCluster

    from nsklab.host.batch.scheduler import check_scheduler, connect_client

    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", dashboard_address=None) as cluster:
        check_scheduler(cluster.scheduler_address)
        check_scheduler(cluster.scheduler_address.removeprefix("tcp://"))
        connect_client(cluster.scheduler_address, seconds=10).close()
    capsys.readouterr()  # what the in-process cluster logged as it closed (a flake under load) is not rpl's line
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\n")
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--dask", ""]) == EXIT_REFUSED
    assert "--dask '': give the scheduler's ADDRESS" in one_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_leaving_with_saved_records_never_uploaded_says_so(tmp_path, capsys):
    """Probe: F12, then quit during the save: 'nothing uploaded', and
    not a word of the thousands of records the save had made."""
    (tmp_path / "s.rpl").write_text("wait 5 s\nkey F12\nwait 8 s\ntype quit\n")  # saving from t = 9 s
    assert main(["shell", "--script", str(tmp_path / "s.rpl"), "--workdir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "records saved since the last upload were not uploaded: they are gone with the session" in out, out
    (tmp_path / "t.rpl").write_text("wait 5 s\nkey F12\nwait until idle\ntype quit\n")  # test() uploaded it all
    assert main(["shell", "--script", str(tmp_path / "t.rpl"), "--workdir", str(tmp_path)]) == 0
    assert "not uploaded" not in capsys.readouterr().out


def test_commands_without_arguments_refuse_extra_words_as_save_does(tmp_path, capsys):
    """Probe: `quit now` left the session, `pause now` paused, while `save 3` was refused with its usage."""
    (tmp_path / "s.rpl").write_text("type quit now\ntype pause now\ntype status x\ntype resume 1\nwait 2 ticks\n")
    assert main(["shell", "--script", str(tmp_path / "s.rpl"), "--workdir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for usage in ("usage: quit", "usage: pause", "usage: status", "usage: resume"):
        assert usage in out, out
    assert "quit: the script ends here" not in out


def test_an_f_key_of_no_control_law_says_the_arm_gets_no_torque():
    """Probe: F6 and F9 said 'controller 6' and left the arm without torque, not a word of it."""
    from nsklab.host.core.session import Session

    session = Session(speed=None)
    assert session.press(59 + 5) == "F6: controller 6 -- no control law has flag 6: zero torque (as servo.c does)"
    assert session.press(59 + 1) == "F2: controller ACD"


def test_a_nan_against_a_number_is_no_difference_of_zero():
    """Probe: a NaN in a record's tables replayed as 'largest difference 0 (4294967296 ULP)'."""
    import numpy as np

    from nsklab.host.analysis.replay import _column_diffs

    a = np.array([[1.0], [np.nan]], np.float32)
    b = np.array([[1.0], [2.0]], np.float32)
    (diff,) = _column_diffs(["u1"], a, b, np.array([0, 1]), True)
    assert diff.first_record == 1 and diff.max_diff != diff.max_diff  # NaN


def test_ctrl_c_in_identify_before_any_upload_leaves_no_folder_of_lab_files(tmp_path, monkeypatch):
    """Probe: Ctrl-C 1 s into `identify oneshot --out idf` left idf/experiment
    holding the generated lab files only (README: no empty folder left)."""
    from nsklab.host.identify import oneshot
    from nsklab.host.identify.report import identify_oneshot
    from nsklab.host.lab.pc import init_workdir

    def cut(folder, *args):
        init_workdir(folder)  # the experiment's lab files, then the Ctrl-C before its upload
        raise KeyboardInterrupt

    monkeypatch.setattr(oneshot, "run_experiment", cut)
    with pytest.raises(KeyboardInterrupt):
        identify_oneshot((1, 2), None, out=tmp_path / "idf")
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "kept").mkdir()
    with pytest.raises(KeyboardInterrupt):
        identify_oneshot((1, 2), None, out=tmp_path / "kept")
    assert list(tmp_path.iterdir()) == [tmp_path / "kept"] and list((tmp_path / "kept").iterdir()) == []


@pytest.mark.parametrize("body, said", [
    ("[random]\nn = 2\npayload = {loguniform = [1, inf]}", "loguniform needs finite 0 < a < b"),
])  # fmt: skip
def test_a_draw_to_infinity_is_one_line(tmp_path, capsys, body, said):
    """Third probe: loguniform [1, inf] reached numpy's uniform (OverflowError, exit 70)."""
    (tmp_path / "s.toml").write_text("[base]\ncycles = 1\n" + body + "\n")
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--workers", "1"]) == EXIT_REFUSED
    assert said in one_line(capsys.readouterr().err)


@pytest.mark.parametrize("value", [1.7e308, 10**300, -1.0])
def test_a_forged_row_figure_beyond_any_runs_is_recomputed(tmp_path, value):
    """Third probe: an 'ok' row's norm of 1.7e308 (digest redone) passed the
    row check and overflowed the heatmap's colorbar (internal error, exit 70)."""
    store = _Chunks(tmp_path, "key", resume=True)
    forged(store, 0, [[value, *GOOD[1:]]])
    assert store.done(0, 1) is None and "is beyond any run's" in store.stale[0]


def test_ctrl_c_while_a_sweep_writes_its_outputs_leaves_one_generation(recorded_sweep, tmp_path, monkeypatch):
    """Third probe (a mixed folder): a Ctrl-C while a second sweep drew its
    figures left its 24-row results.csv beside the first sweep's 12 row
    records; the outputs are now written with Ctrl-C held, then it lands."""
    import os
    import shutil
    import signal

    from nsklab.host.batch import figures

    folder = tmp_path / "f"
    shutil.copytree(recorded_sweep, folder, symlinks=True)
    real = figures.sweep_figures

    def drawn_with_a_ctrl_c(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        return real(*args, **kwargs)

    monkeypatch.setattr(figures, "sweep_figures", drawn_with_a_ctrl_c)
    code, _, err = rpl("sweep", "one.toml", "--out", "rr", "--workers", "1", cwd=folder)
    assert code == 130 and "interrupted" in err
    rows = (folder / "rr" / "results.csv").read_text().splitlines()[1:]
    assert len(rows) == 1 and not (folder / "rr" / "records").exists()  # the earlier sweep's records are gone


def test_a_middle_point_that_is_no_experiment_is_named_with_its_spec(tmp_path, capsys):
    """Third probe: controller 99 in a middle point of a grid was refused without naming the spec or the point."""
    (tmp_path / "s.toml").write_text('[base]\ncycles = 1\n[grid]\ncontroller = ["PD", 99, "ACD"]\n')
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--workers", "1"]) == EXIT_REFUSED
    line = one_line(capsys.readouterr().err)
    assert "s.toml: the point controller = 99 is not an experiment: controller 99 is no control law" in line
    assert not (tmp_path / "o").exists()


def test_a_records_sweep_cut_short_never_leaves_the_earlier_results_naming_its_rows(recorded_sweep, tmp_path,
                                                                                   monkeypatch):  # fmt: skip
    """Third probe (a loss): a --records sweep into an earlier --records
    sweep's folder, cut by Ctrl-C, left the earlier results.csv (row 0: PD)
    beside its own row-00000 (ACD). The earlier results go first now."""
    import shutil

    from nsklab.host.batch import outputs

    folder = tmp_path / "f"
    shutil.copytree(recorded_sweep, folder, symlinks=True)
    (folder / "acd.toml").write_text('[base]\ncycles = 1\nfreq = 1.0\namp = 0.3\ncontroller = "ACD"\n')
    real = outputs.write_row

    def row_then_ctrl_c(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt  # the Ctrl-C lands as the first row's set is in place

    monkeypatch.setattr(outputs, "write_row", row_then_ctrl_c)
    code, _, err = rpl("sweep", "acd.toml", "--out", "rr", "--records", "--workers", "1", cwd=folder)
    assert code == 130, err
    assert not (folder / "rr" / "results.csv").exists() and not (folder / "rr" / "sweep.json").exists()
    sidecar = json.loads((folder / "rr" / "records" / "row-00000" / "aaact.c.json").read_text())
    assert "ACD" in json.dumps(sidecar) or sidecar.get("controller") in (2, 2.0, "ACD")


def test_an_upload_typed_just_before_quit_is_written(tmp_path):
    """Third probe (a loss): `upload foo.c` piped right before `quit` was
    never written: the writer thread, made by the daemon ticking thread, was
    a daemon too and died with the session."""
    import subprocess
    import sys
    import time

    argv = [sys.executable, "-m", "nsklab.host.cli", "shell", "--speed", "max", "--workdir", str(tmp_path)]
    child = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    child.stdin.write("save\n")
    child.stdin.flush()
    deadline = time.monotonic() + 60
    while not (tmp_path / "aaact.c.json").exists() and time.monotonic() < deadline:  # test() uploaded its save
        time.sleep(0.1)
    out, err = child.communicate("upload foo.c\nquit\n", timeout=60)
    assert child.returncode == 0, err
    assert "uploaded 16376 records of save mode 5 to foo.c" in out and (tmp_path / "foo.c.json").exists()


def test_a_recording_never_replaces_an_upload_under_an_upper_case_name(tmp_path, capsys):
    """Third probe (a loss): `--record AAACT.C` replaced that upload's log (the suffix check was case-sensitive)."""
    assert main(["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--amp", "0.3", "--out",
                 "AAACT.C"]) == 0  # fmt: skip
    before = (tmp_path / "AAACT.C").read_bytes()
    (tmp_path / "s.rpl").write_text("wait 2 ticks\n")
    argv = [
        "shell",
        "--script",
        str(tmp_path / "s.rpl"),
        "--workdir",
        str(tmp_path),
        "--record",
        str(tmp_path / "AAACT.C"),
    ]
    capsys.readouterr()
    assert main(argv) == EXIT_REFUSED
    assert "is a lab file, an upload's or a plan" in one_line(capsys.readouterr().err)
    assert (tmp_path / "AAACT.C").read_bytes() == before


@pytest.mark.parametrize("target", ["/dev/full", "closed"])
def test_the_transcript_on_an_output_that_fails_is_the_projects_line_not_a_threads_traceback(tmp_path, target):
    """Third probe: stdout /dev/full or closed gave 'Exception in thread rpl-transcript: Traceback ... StreamLost'."""
    import os
    import subprocess
    import sys

    argv = [sys.executable, "-m", "nsklab.host.cli", "shell", "--speed", "max", "--workdir", str(tmp_path)]
    with open(os.devnull if target == "closed" else target, "w") as out:
        done = subprocess.run(argv, input="get VF_kp1\nquit\n", stdout=out, stderr=subprocess.PIPE, text=True,
                              timeout=60, preexec_fn=(lambda: os.close(1)) if target == "closed" else None)  # fmt: skip
    assert "Traceback" not in done.stderr and "Exception in thread" not in done.stderr, done.stderr
    assert done.returncode == 5 and one_line(done.stderr).startswith("rpl: standard output"), done.stderr


def test_show_of_an_edited_summary_never_builds_more_points_than_a_sweep_may(tmp_path):
    """Third probe: --show of a sweep.json edited to n = 10^9 asked for 7.45 GiB (MemoryError, exit 70)."""
    (tmp_path / "s.toml").write_text(
        "[base]\ncycles = 1\nfreq = 1.0\namp = 0.3\n[random]\nn = 1\nFc1 = {uniform = [1, 2]}\n"
    )
    code, _, err = rpl("sweep", "s.toml", "--out", "sw", "--workers", "1", cwd=tmp_path)
    assert code == 0, err
    summary = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert summary["workdir"] == str(tmp_path)
    summary["spec"]["random"]["n"] = 10**9
    (tmp_path / "sw" / "sweep.json").write_text(json.dumps(summary))
    code, _, err = rpl("sweep", "sw", "--show", "0", cwd=tmp_path)
    assert code == EXIT_REFUSED and "a sweep holds at most 10,000,000" in one_line(err), err


def test_standard_input_a_folder_is_one_line_from_the_console_command(tmp_path):
    """Third probe: `rpl run --help < /` ended in Python's 'Fatal Python error: init_sys_streams', exit 1."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    launcher = Path(sys.executable).with_name("rpl")
    fd = os.open(tmp_path, os.O_RDONLY)
    try:
        done = subprocess.run([str(launcher), "run", "--help"], stdin=fd, capture_output=True, text=True, timeout=60)
    finally:
        os.close(fd)
    assert done.returncode == 2 and "Fatal Python error" not in done.stderr
    assert one_line(done.stderr).startswith("rpl: standard input is a folder")
