"""A sweep folder holds one sweep (nsklab.host.batch.outputs): a second
`rpl sweep` into the same --out leaves nothing of the first that no longer
matches results.csv -- no records/ when it keeps none, no row folder past
its rows, no figure it did not draw, no row folder mixing two sweeps."""

import csv
import json
import os
import subprocess
import sys

import pytest

from nsklab.host.batch import outputs

GRID_3 = "[base]\ncycles = 1\nfreq = 1\n[grid]\namp = [0.1, 0.2, 0.3]\nVF_kp1 = [2000, 2400]\n"  # 6 rows, heat map
GRID_2 = "[base]\ncycles = 1\nfreq = 1\n[grid]\namp = [0.15, 0.25]\n"  # 2 rows, no heat map


def sweep(folder, text, *extra):
    (folder / "spec.toml").write_text(text)
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "sweep", "spec.toml", "--out", "runs",
                           "--workers", "1", *extra], cwd=folder, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    return done.stderr


def results(folder):
    with open(folder / "runs" / "results.csv") as f:
        return list(csv.DictReader(f))


def hidden(folder):
    return [p for p in (folder / "runs").rglob(".*") if p.name.startswith((".retired-", ".row-"))]


def test_a_sweep_without_records_removes_the_earlier_sweeps_records_and_figures(tmp_path):
    sweep(tmp_path, GRID_3, "--records")
    assert len(list((tmp_path / "runs" / "records").iterdir())) == 6
    assert (tmp_path / "runs" / "heatmap.png").exists()
    err = sweep(tmp_path, GRID_2)
    assert len(results(tmp_path)) == 2
    assert not os.path.lexists(tmp_path / "runs" / "records")
    assert not (tmp_path / "runs" / "heatmap.png").exists()  # the first sweep's figure, not this one's
    assert "removed the earlier sweep's heatmap.png, records/ (6 row records)" in err
    assert hidden(tmp_path) == []


def test_a_second_sweep_with_records_keeps_exactly_its_own_rows_each_one_set(tmp_path):
    sweep(tmp_path, GRID_3, "--records")
    err = sweep(tmp_path, GRID_2, "--records")
    rows = results(tmp_path)
    records = tmp_path / "runs" / "records"
    assert sorted(p.name for p in records.iterdir()) == ["row-00000", "row-00001"]
    assert "row-00002-00005 (4 rows past this sweep's 2)" in err
    for row in rows:
        folder = records / f"row-{int(row['row']):05d}"
        assert sorted(p.name for p in folder.iterdir()) == ["aaact.c", "aaact.c.json", "aaact.c.rec.npz", "aaaref.c"]
        assert json.loads((folder / "aaact.c.json").read_text())["experiment"]["amp"] == float(row["amp"])
    assert hidden(tmp_path) == []
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "replay", "runs/records/row-00001/aaact.c"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr


def test_a_resumed_sweep_with_records_keeps_the_rows_it_reuses(tmp_path):
    sweep(tmp_path, GRID_2, "--records", "--chunk", "1")
    first = {p.name: (p / "aaact.c.json").read_bytes() for p in (tmp_path / "runs" / "records").iterdir()}
    err = sweep(tmp_path, GRID_2, "--records", "--chunk", "1", "--resume")
    assert "removed" not in err
    assert {p.name: (p / "aaact.c.json").read_bytes() for p in (tmp_path / "runs" / "records").iterdir()} == first


def test_a_row_set_is_swapped_in_whole_and_a_failure_leaves_the_old_one(tmp_path):
    row = tmp_path / "row-00000"
    row.mkdir()
    (row / "aaact.c").write_text("old\n")
    (row / "aaact.c.1").write_text("older\n")

    def failing(staging):
        (staging / "aaact.c").write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        outputs.write_row(row, failing)
    assert sorted(os.listdir(tmp_path)) == ["row-00000"] and (row / "aaact.c").read_text() == "old\n"
    outputs.write_row(row, lambda staging: (staging / "aaact.c").write_text("new\n"))
    assert os.listdir(tmp_path) == ["row-00000"] and os.listdir(row) == ["aaact.c"]  # no .1 of another sweep


def test_records_that_are_a_symlink_are_removed_as_a_link_never_followed(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "row-00000").mkdir()
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "records").symlink_to(elsewhere)
    sweep(tmp_path, GRID_2)
    assert not os.path.lexists(tmp_path / "runs" / "records")
    assert (elsewhere / "row-00000").is_dir()
