"""rpl sweep: the spec, the points, the CSV the same whatever the chunking
and the engine, and rows that rpl run reproduces."""

import csv
import shlex

import pytest

from nsklab.host.batch.sweep import SweepError, points_of, seed_value
from nsklab.host.cli import main

SPEC = """
[base]
amp = 0.3
freq = 1.0
cycles = 1
warmup_cycles = 1
controller = "ACD"

[grid]
controller = ["ACD", "PD"]
"Fc1" = {scale = [0.5, 2.0]}

[random]
n = 2
seed = 7
"plant.payload" = {uniform = [0, 5]}
"""


def rows(path):
    with open(path) as f:
        return list(csv.reader(f))


def test_points_grid_scale_and_seeded_draws(tmp_path):
    import tomllib

    base, axes, points = points_of(tomllib.loads(SPEC))
    assert axes == ["controller", "Fc1", "plant.payload"] and len(points) == 2 * 2 * 2
    assert {p[1] for p in points} == {0.5 * seed_value("Fc1"), 2.0 * seed_value("Fc1")}
    again = points_of(tomllib.loads(SPEC))[2]
    assert again == points  # seeded


@pytest.mark.slow
def test_the_csv_is_the_same_whatever_the_chunks_and_engine(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SPEC)
    outs = {}
    for name, extra in (("one", []), ("chunk1", ["--chunk", "1"]), ("workers", ["--workers", "2", "--chunk", "3"])):
        assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / name), *extra]) == 0
        outs[name] = (tmp_path / name / "results.csv").read_bytes()
    assert outs["one"] == outs["chunk1"] == outs["workers"]
    table = rows(tmp_path / "one" / "results.csv")
    assert table[0] == ["row", "controller", "Fc1", "plant.payload", "norm1", "norm2", "max1", "max2", "saturated",
                        "VI_faults", "status"]  # fmt: skip
    capsys.readouterr()
    for row in (1, 6, 7):  # sampled rows: rpl run gives the same figures
        assert main(["sweep", str(tmp_path / "one"), "--show", str(row)]) == 0
        command = shlex.split(capsys.readouterr().out)
        assert command[:2] == ["rpl", "run"]
        assert main([*command[1:], "--workdir", str(tmp_path / f"run{row}")]) == 0
        out = capsys.readouterr().out.splitlines()
        norms = [float(line.split()[1]) for line in out[2:4]]
        assert norms == [round(float(table[row + 1][4]), 6), round(float(table[row + 1][5]), 6)]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[base]\nnope = 1\n", "not a key of rpl run"),
        ("[grid]\nVF_nope = [1, 2]\n", "not a parameter"),
        ("[grid]\ncontroller = []\n", "empty list"),
        ('[random]\nn = 3\n"plant.p1" = {weird = [1, 2]}\n', "give one of"),
        ('[random]\n"plant.p1" = {uniform = [3, 4]}\n', "needs n"),
        ('[grid]\n"VF_controlflag" = {scale = [1, 2]}\n[base]\ncycles = 0\n', "cycles"),
        ("[sections]\n", "unknown section"),
        ("not toml ===", "not a TOML spec"),
    ],
)
def test_bad_specs_are_one_line(tmp_path, capsys, text, message):
    (tmp_path / "s.toml").write_text(text)
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_scale_needs_a_seed_value():
    with pytest.raises(SweepError, match="no seed value"):
        seed_value("controller")


SMALL = """
[base]
amp = 0.3
freq = 1.0
cycles = 1
[grid]
controller = ["ACD", "PD", "ACS"]
"Fc1 Fs1 Fc2 Fs2" = {scale = [0.5, 2.0]}
"""


def small_sweep(tmp_path, name, **kwargs):
    from nsklab.host.batch.sweep import run_sweep

    (tmp_path / "s.toml").write_text(SMALL)
    return run_sweep(tmp_path / "s.toml", tmp_path / name, chunk=2, **kwargs)


def test_linked_scale_axis_sets_every_name():
    import tomllib

    from nsklab.host.batch.sweep import spec_of

    base, axes, points = points_of(tomllib.loads(SMALL))
    spec = spec_of(base, axes, points[1])
    values = dict(spec.settings)
    assert values["Fc1"] == seed_value("Fc1") * 2.0 and values["Fs2"] == seed_value("Fs2") * 2.0


def test_interrupted_sweep_keeps_its_chunks_and_resumes(tmp_path):
    full = small_sweep(tmp_path, "full")
    assert full["figures"] == ["heatmap.png"] or full["figures"] == []

    def stop_after_first(done, total, ticks, wall):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        small_sweep(tmp_path, "cut", progress=stop_after_first)
    assert (
        len(list((tmp_path / "cut" / "chunks").glob("*.json"))) == 1 and not (tmp_path / "cut" / "results.csv").exists()
    )
    again = small_sweep(tmp_path, "cut", resume=True)
    assert again["resumed_points"] == 2
    assert (tmp_path / "cut" / "results.csv").read_bytes() == (tmp_path / "full" / "results.csv").read_bytes()


@pytest.mark.slow
def test_dask_local_cluster_and_a_killed_worker_give_the_same_csv(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    small_sweep(tmp_path, "here")
    small_sweep(tmp_path, "dask", dask="local", workers=2)
    monkeypatch.setenv("NSKLAB_SWEEP_KILL_ONCE", str(tmp_path / "killed"))
    small_sweep(tmp_path, "killed-worker", dask="local", workers=2)
    assert (tmp_path / "killed").exists()  # a worker did die mid-sweep, and its chunk was run again
    here = (tmp_path / "here" / "results.csv").read_bytes()
    assert (tmp_path / "dask" / "results.csv").read_bytes() == here
    assert (tmp_path / "killed-worker" / "results.csv").read_bytes() == here


def test_every_core_by_default_and_every_worker_has_work(tmp_path):
    import os

    from nsklab.host.batch.sweep import balanced_chunk, run_sweep

    (tmp_path / "s.toml").write_text(
        '[base]\namp = 0.3\nfreq = 1.0\ncycles = 1\n[grid]\ncontroller = ["PD", "CT", "AC"]\n'
    )
    summary = run_sweep(tmp_path / "s.toml", tmp_path / "out")
    cores = os.cpu_count() or 1
    chunk = balanced_chunk(3, cores)
    assert summary["chunk"] == chunk and summary["chunks"] == -(-3 // chunk)
    used = min(cores, summary["chunks"])
    assert summary["engine"] == (f"{used} local workers" if used > 1 else "in-process")
    assert balanced_chunk(4000, 2) == 1000 and balanced_chunk(900, 2) == 450 and balanced_chunk(1, 8) == 1
