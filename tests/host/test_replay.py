"""rpl replay: bit-identical re-runs of the emulator's own logs, edits and
corruption detected and named, lab logs without a record, playback."""

import os
import shutil

import numpy as np
import pytest

from nsklab import traj
from nsklab.host.analysis import replay
from nsklab.host.analysis.lab_replay import check_lab
from nsklab.host.cli import main
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab.pc import run_in_workdir
from nsklab.host.lab.record import RecordError, read_record

FAST = traj.sine(0.3, 1.0, 0.3, 1.0)


def make_log(folder, controller="ACD", save=5, cycles=2):
    run_in_workdir(folder, ExperimentSpec(controller=controller, amp=0.3, freq=1.0, cycles=cycles, save_mode=save))
    return folder / "aaact.c"


@pytest.mark.parametrize("controller", ["PD", "CT", "AC", "ACS", "ACD", "CTL"])
def test_every_controller_replays_bit_identical_in_both_firmwares(tmp_path, controller):
    log = make_log(tmp_path, controller)
    results = replay.check(log, "both")
    assert [r.implementation for r in results] == ["c", "reference"]
    assert all(r.identical and r.records == 2 * FAST.points for r in results)


@pytest.mark.parametrize("save", range(19))
def test_every_save_mode_replays_bit_identical(tmp_path, save):
    log = make_log(tmp_path, "ACD" if save not in (8, 9, 10, 11) else "ACS", save=save, cycles=1)
    results = replay.check(log, "c")
    assert results[0].identical and results[0].records > 0
    text, status = replay.describe(results, log)
    assert status == 0 and "bit-identical" in text


def test_one_digit_edit_is_found_and_named(tmp_path, capsys):
    log = make_log(tmp_path)
    lines = log.read_text().splitlines(keepends=True)
    fields = lines[100].split()
    digit = next(i for i, ch in enumerate(fields[1]) if ch.isdigit() and ch != "0")
    fields[1] = fields[1][:digit] + str((int(fields[1][digit]) + 1) % 10) + fields[1][digit + 1 :]
    lines[100] = " ".join(fields) + "\n"
    log.write_text("".join(lines))
    result = replay.check(log, "c")[0]
    assert not result.identical and not result.bits  # the firmware still agrees with the record
    assert [d.column for d in result.text] == ["err1"] and result.text[0].first_record == 100
    assert result.text[0].first_tick > 0
    assert main(["replay", str(log)]) == 1
    out = capsys.readouterr().out
    assert "column err1" in out and "first at record 100" in out


def test_firmware_change_shows_in_the_bits(tmp_path, monkeypatch):
    log = make_log(tmp_path)
    record = read_record(tmp_path / "aaact.c.rec.npz")
    record.positions[300:] += 1  # as if the firmware had seen other counts from tick 300
    monkeypatch.setattr(replay, "read_hashed_record", lambda path, sha256, folder=None: record)
    result = replay.check(log, "c")[0]
    assert result.bits and result.bits[0].first_tick >= 300


def test_edited_record_is_refused(tmp_path):
    log = make_log(tmp_path)
    rec = tmp_path / "aaact.c.rec.npz"
    data = bytearray(rec.read_bytes())
    data[len(data) // 2] ^= 0xFF
    rec.write_bytes(bytes(data))
    with pytest.raises(RecordError, match="changed since the upload"):
        replay.check(log)


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda d: os.remove(d / "aaact.c.json"), "no sidecar"),
        (lambda d: os.remove(d / "aaact.c.rec.npz"), "record file is missing"),
        (lambda d: (d / "aaact.c.json").write_text((d / "aaact.c.json").read_text().replace('"save_mode": 5',
                                                                                            '"save_mode": 42')),
         "save mode 42 is unknown"),
        (lambda d: (d / "aaact.c.json").write_text("{nope"), "not valid JSON"),
    ],
)  # fmt: skip
def test_bad_logs_give_one_clear_line(tmp_path, capsys, damage, message):
    log = make_log(tmp_path)
    damage(tmp_path)
    assert main(["replay", str(log)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda d: (d / "aaact.c").write_text("".join((d / "aaact.c").read_text().splitlines(True)[:-10])),
         "the sidecar says"),
        (lambda d: (d / "aaact.c").write_text("0 1 2 3\n"), "4 columns, save mode 5 has 3"),
    ],
)  # fmt: skip
def test_a_log_cut_or_replaced_beside_its_record_is_a_mixed_set(tmp_path, capsys, damage, message):
    """The log is not the file its sidecar (whose sha256 of it differs) was
    written with -- cut short, edited, or another upload's: a mixed set or an
    edited file, exit 1, as the README's table says (the final probe: `cp
    b.c a.c` was exit 2, bad input)."""
    log = make_log(tmp_path)
    damage(tmp_path)
    assert main(["replay", str(log)]) == 1
    out = capsys.readouterr().out
    assert "MIXED SET OR EDITED FILE" in out and message in out and "is not the file this sidecar" in out


def test_replay_writes_nothing(tmp_path):
    log = make_log(tmp_path)
    before = {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    replay.check(log, "both")
    assert {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == before


def test_lab_log_without_a_record(tmp_path, capsys):
    make_log(tmp_path, save=0)
    lab = tmp_path / "lab"
    lab.mkdir()
    for name in ("aaact.c", "aaaref.c", "addresss.c"):
        shutil.copy(tmp_path / name, lab / name)
    result = check_lab(lab / "aaact.c", controller=2)
    assert result.mode == 0 and result.ok and result.first_row == 0  # rpl run saves from row 0
    assert result.columns["err1"].differing == 0 and result.columns["err1"].cls == "text"
    assert result.columns["VF_beta01"].judged and result.columns["u1"].cls == "exact"  # the estimates' start is known
    assert any("addresss.c's values" in n for n in result.notes)
    assert main(["replay", "--lab", str(lab / "aaact.c"), "--controller", "2"]) == 0
    assert "controller ACD (flag 2, given): its torque and estimates come back" in capsys.readouterr().out


def test_lab_log_of_a_mode_without_errors_is_not_replayed(tmp_path):
    log = make_log(tmp_path, save=7)
    result = check_lab(log, mode=7)
    assert not result.replayed and not any(c.judged for c in result.columns.values())
    assert any("cannot be rebuilt" in n for n in result.notes)


def test_play_drives_the_display(tmp_path):
    from nsklab.host.shell.play import playback_session

    log = make_log(tmp_path)
    session, program = playback_session(log, speed=None)
    session.runner.run(program, "playback")
    fw = replay.replay_firmware(read_record(tmp_path / "aaact.c.rec.npz"))
    assert session.fw["VF_abs_err1"] == fw["VF_abs_err1"] and len(session.ex.history) > 100
    assert np.isfinite(session.fw["User1"])
