"""Dependable at the edges, round two: a sweep's resume knows what it
resumes, and its limits are said up front.

A chunk is keyed on the spec, the sha256 of every file the spec names and
the emulator version, and carries its own sha256: a truncated, edited or
foreign chunk is recomputed and said so in one line, never reused and never
a traceback.  DIR/chunks is never a symlink, nor holds one.
"""

import json
import os
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsklab import traj
from nsklab.host.batch.sweep import SweepError, run_sweep
from tests.host.cli_helpers import one_line, rpl

SPEC = """
[base]
traj = "my.tra"
cycles = 1
[grid]
controller = ["ACD", "PD", "ACS"]
"""


@pytest.fixture
def work(tmp_path):
    traj.write_tra(tmp_path / "my.tra", traj.sine(0.3, 1.0, 0.3, 1.0))
    (tmp_path / "s.toml").write_text(SPEC)
    return tmp_path


def sweep(work, name, **kwargs):
    return run_sweep(work / "s.toml", work / name, chunk=1, workdir=work, **kwargs)


def csv_of(work, name) -> bytes:
    return (work / name / "results.csv").read_bytes()


def test_resume_after_the_named_traj_file_changed_recomputes_every_chunk(work, capsys):
    sweep(work, "out")
    old = csv_of(work, "out")
    traj.write_tra(work / "my.tra", traj.sine(0.5, 0.5, 0.5, 0.5))  # the spec's text is the same
    capsys.readouterr()
    again = sweep(work, "out", resume=True)
    assert again["resumed_points"] == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "recomputes 3 chunk(s)" in err and "version of a file it names" in err
    sweep(work, "fresh")
    assert csv_of(work, "out") == csv_of(work, "fresh") != old


@pytest.mark.parametrize("damage", ["edit", "truncate", "empty"])  # "garbage": tests/host/test_edges_eighth_probe.py
def test_a_damaged_chunk_is_recomputed_and_said_so(work, capsys, damage):
    sweep(work, "out")
    full = csv_of(work, "out")
    chunk = work / "out" / "chunks" / "00001.json"
    text = chunk.read_text()
    if damage == "edit":  # a number changed in place: the JSON is still valid
        data = json.loads(text)
        data["rows"][0][0] = data["rows"][0][0] * 2 + 1
        chunk.write_text(json.dumps(data))
    elif damage == "truncate":
        chunk.write_text(text[: len(text) // 2])
    else:
        chunk.write_text("")
    (work / "out" / "results.csv").unlink()
    capsys.readouterr()
    again = sweep(work, "out", resume=True)
    err = capsys.readouterr().err
    assert again["resumed_points"] == 2
    assert err.count("\n") == 1 and "recomputes 1 chunk(s)" in err and "00001.json" in err
    assert csv_of(work, "out") == full


def test_a_chunks_folder_that_is_a_symlink_is_refused_and_its_target_untouched(work):
    elsewhere = work / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "precious.json").write_text("{}")
    (work / "out").mkdir()
    (work / "out" / "chunks").symlink_to(elsewhere)
    for resume in ([], ["--resume"]):
        code, out, err = rpl("sweep", "s.toml", "--out", "out", *resume, cwd=work)
        assert code == 2, (out, err)
        assert "chunks" in one_line(err) and "symlink" in err
    assert sorted(os.listdir(elsewhere)) == ["precious.json"]
    assert (elsewhere / "precious.json").read_text() == "{}"


def test_a_chunk_entry_that_is_a_symlink_is_refused(work):
    sweep(work, "out")
    outside = work / "outside.json"
    outside.write_text("{}")
    chunk = work / "out" / "chunks" / "00000.json"
    chunk.unlink()
    chunk.symlink_to(outside)
    with pytest.raises(SweepError, match="00000.json: is a symlink"):
        sweep(work, "out", resume=True)
    with pytest.raises(SweepError, match="00000.json: is a symlink"):
        sweep(work, "out")
    assert outside.read_text() == "{}" and chunk.is_symlink()


# -- limits said up front ------------------------------------------------------------------------


def test_workers_are_capped_at_the_processors_and_the_chunks(work):
    code, out, err = rpl("sweep", "s.toml", "--out", "out", "--workers", "10000", "--chunk", "2", cwd=work)
    assert code == 0, err
    cpus = os.cpu_count() or 1
    assert f"--workers 10000 capped at {cpus}" in err and err.count("\n") == 1
    used = min(cpus, 2)  # 3 points in chunks of 2: two chunks
    assert (f"{used} local workers" if used > 1 else "in-process") in out


def limited_memory():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("[random]\nn = 1000000000\nseed = 1\n'plant.payload' = {uniform = [0, 5]}\n", "1,000,000,000 points"),
        (
            "[grid]\n"
            + "".join(f"'VF_kp{j}' = [{', '.join(['1'] * 1000)}]\n" for j in (1, 2))
            + "'VF_kd1' = {scale = ["
            + ", ".join(["1"] * 1000)
            + "]}\n",
            "1,000,000,000 points",
        ),  # fmt: skip
    ],
)
def test_a_sweep_too_large_for_memory_is_refused_before_any_point_is_built(work, spec, message):
    (work / "big.toml").write_text(spec)
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "sweep", "big.toml", "--out", "out", "--yes"],
                          cwd=work, capture_output=True, text=True, timeout=120, preexec_fn=limited_memory)  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert message in one_line(done.stderr) and "split it" in done.stderr
    assert not (work / "out").exists()


def test_more_than_a_million_points_need_yes(work):
    from nsklab.host.batch.sweep import POINT_LIMIT, check_size

    spec = (
        "[grid]\n'VF_kp1' = [" + ", ".join(["1"] * 1001) + "]\n'VF_kp2' = {scale = [" + ", ".join(["1"] * 1000) + "]}\n"
    )
    (work / "big.toml").write_text(spec)
    code, out, err = rpl("sweep", "big.toml", "--out", "out", cwd=work)
    assert code == 2 and "1,001,000 points, more than 1,000,000; give --yes" in one_line(err)
    assert not (work / "out").exists()
    import tomllib

    assert check_size(tomllib.loads(spec), "big.toml", yes=True) == 1_001_000 > POINT_LIMIT


# -- a chunk file is reused only as it was written ------------------------------------------------

ROWS = [[0.125, 0.5, 0.01, 0.02, 0, 0, "ok"], [1.5e-3, 2.25, 0.3, 0.4, 3, 1, "stopped at tick 5814"]]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_a_chunk_file_changed_in_any_byte_is_never_reused_with_other_rows(tmp_path, data):
    import shutil

    from nsklab.host.batch.sweep import _Chunks

    shutil.rmtree(tmp_path / "chunks", ignore_errors=True)  # each example from a clean folder (tmp_path is shared:
    store = _Chunks(tmp_path, "key", resume=True)  # an earlier example's edited file is refused up front now)
    store.write(0, ROWS, {"instance_ticks": 10})
    raw = bytearray(store.path(0).read_bytes())
    edits = data.draw(st.lists(st.tuples(st.integers(0, len(raw) - 1), st.integers(0, 255)), min_size=1, max_size=4))
    for at, byte in edits:
        raw[at] = byte
    cut = data.draw(st.integers(1, len(raw)))
    store.path(0).write_bytes(bytes(raw[:cut]))
    kept = store.done(0, len(ROWS))
    assert kept is None or ([list(r) for r in kept[0]], kept[1]) == (ROWS, {"instance_ticks": 10})
    assert kept is not None or len(store.stale) == 1


@pytest.mark.parametrize("damage", ["fifo", "not a summary", "huge"])
def test_show_reads_only_a_regular_bounded_sweep_json(work, damage):
    out = work / "out"
    out.mkdir()
    if damage == "fifo":
        os.mkfifo(out / "sweep.json")
    elif damage == "not a summary":
        (out / "sweep.json").write_text("[1, 2]")
    else:
        (out / "sweep.json").write_text('{"spec": {}, "x": "' + "a" * (9 << 20) + '"}')
    code, _, err = rpl("sweep", "out", "--show", "0", cwd=work, timeout=60)
    assert code == 2 and "sweep.json" in one_line(err)


def test_resume_after_the_named_friction_parameters_changed_recomputes(work, capsys):
    (work / "f.json").write_text('{"link1": {"fc": 1.857}}')
    (work / "s.toml").write_text(SPEC.replace("[base]\n", '[base]\nplant_friction = "f.json"\n'))
    sweep(work, "out")
    (work / "f.json").write_text('{"link1": {"fc": 2.5}}')
    capsys.readouterr()
    again = sweep(work, "out", resume=True)
    assert again["resumed_points"] == 0 and "recomputes 3 chunk(s)" in capsys.readouterr().err
    sweep(work, "fresh")
    assert csv_of(work, "out") == csv_of(work, "fresh")
