"""Replay that verifies: every column at the precision it was written with,
the torque judged where the state producing it is known, the controller
proven from the log, the first divergence shown (`--diff`, `rpl diff`).

The lab logs are written by the seed's own Upload_Table1()
(tests/seed/upload_seed.c) after the lab's procedure (test(), F12 during a
PD cycle)."""

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nsklab import traj
from nsklab.host.analysis.lab_replay import check_lab
from nsklab.host.analysis.precision import TOLERANCE_TABLE, tolerance_markdown, ulp_distance
from nsklab.host.cli import main
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.pc import run_in_workdir
from nsklab.host.lab.record import read_record
from tests.host.test_lab_logs import lab_session, seed_upload

QUICK = traj.sine(0.5, 0.5, 0.5, 0.5)  # 1000 points a cycle
README = Path(__file__).resolve().parents[2] / "README.md"


@pytest.fixture(scope="module")
def seed_log_folder(tmp_path_factory):
    """A mode-0 lab folder (ACD saved after F12), as the seed's writer left it."""
    base = tmp_path_factory.mktemp("seedlog")
    session = lab_session(base / "run", 0, 2.0, QUICK)
    lab = seed_upload(session, base / "lab")
    for name in ("aaa.c", "addresss.c"):
        shutil.copy(base / "run" / name, lab / name)
    return lab


@pytest.fixture
def seed_log(seed_log_folder, tmp_path):
    lab = tmp_path / "lab"
    shutil.copytree(seed_log_folder, lab)
    return lab / "aaact.c"


def last_digit_changed(token: str) -> str:
    """The token with its last printed digit changed (as an edit, or a
    drift of one unit in the last place of the text, would)."""
    mantissa, e, exponent = token.partition("e")
    digit = max(i for i, ch in enumerate(mantissa) if ch.isdigit())
    new = "8" if mantissa[digit] == "9" else str(int(mantissa[digit]) + 1)
    return mantissa[:digit] + new + mantissa[digit + 1 :] + e + exponent


def edit(log, record: int, column: str) -> tuple[str, str]:
    lines = log.read_text().splitlines(keepends=True)
    fields = lines[record].split()
    at = labfiles.upload_columns(0).index(column)
    before, fields[at] = fields[at], last_digit_changed(fields[at])
    lines[record] = " ".join(fields) + "\n"
    log.write_text("".join(lines))
    return before, fields[at]


def test_an_untouched_seed_log_shows_no_difference(seed_log, capsys):
    result = check_lab(seed_log)
    assert result.ok and result.report.first is None
    judged = {n: c for n, c in result.columns.items() if c.judged}
    assert {"err1", "err2", "dq1", "dq2", "u1", "u2", "VF_beta01"} <= set(judged)
    assert all(c.differing == 0 for c in judged.values())
    assert "proven" in result.controller_line
    assert main(["replay", "--lab", str(seed_log), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["first"] is None and report["columns"]["u1"]["max_ulp"] == 0


@pytest.mark.parametrize("column", ["err1", "err2", "dq1", "dq2", "u1", "u2"])
@pytest.mark.parametrize("record", [0, 1, 1234, 2339])
def test_a_change_to_the_last_printed_digit_is_named_by_record_and_time(seed_log, capsys, column, record):
    if column.startswith("dq") and record == 0:
        record = 1  # record 0's dq gives the count before it: judged from record 1 (the table says so)
    old, new = edit(seed_log, record, column)
    assert old != new
    result = check_lab(seed_log)
    assert not result.ok and result.first_differing == {column: record}
    assert result.columns[column].differing == 1
    assert main(["replay", "--lab", str(seed_log)]) == 1
    out = capsys.readouterr().out
    assert f"first at record {record} (t = {record * 0.002:g} s)" in out


def test_a_drift_of_one_unit_in_the_sixth_digit_of_err_is_found(seed_log):
    """The issue's case: -0.0019722 -> -0.0019723 passed an absolute 5e-6."""
    lines = seed_log.read_text().splitlines()
    record = next(r for r in range(700, 2000) if len(lines[r].split()[1].lstrip("-").replace(".", "").lstrip("0")) == 5)
    edit(seed_log, record, "err1")
    result = check_lab(seed_log)
    assert result.first_differing == {"err1": record} and result.columns["err1"].max_abs < 1e-6


def test_the_tolerance_table_covers_every_column_of_every_save_mode_and_is_in_the_readme():
    covered = {c for columns, *_ in TOLERANCE_TABLE for c in columns.split()}
    assert "every other column" in {c for c, *_ in TOLERANCE_TABLE}  # modes 1-4, 7-18: no positions to re-run
    for mode in (0, 5, 6):
        assert set(labfiles.upload_columns(mode)) <= covered
    assert tolerance_markdown() in README.read_text()


def test_ulp_distance_counts_float32_steps():
    one = np.float32(1.0)
    assert ulp_distance(one, np.nextafter(one, np.float32(2))) == 1
    assert ulp_distance(np.float32(0.0), np.float32(-0.0)) == 0
    assert ulp_distance(-np.nextafter(np.float32(0), np.float32(1)), np.nextafter(np.float32(0), np.float32(1))) == 2


# -- the controller, proven -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def pd_in_an_acd_folder(tmp_path_factory):
    """The issue's case: `rpl run --controller PD --save 0` in an `rpl init`
    folder, whose aaa.c still says ACD (and save 5)."""
    folder = tmp_path_factory.mktemp("pd")
    assert main(["init", str(folder)]) == 0
    assert main(["run", "--workdir", str(folder), "--controller", "PD", "--save", "0", "--cycles", "1",
                 "--amp", "0.5", "--freq", "0.5"]) == 0  # fmt: skip
    assert labfiles.read_experiment(folder / "aaa.c").controller == 2.0
    return folder / "aaact.c"


def test_pd_in_an_acd_folder_never_passes_as_acd(pd_in_an_acd_folder, capsys):
    log = pd_in_an_acd_folder
    capsys.readouterr()
    assert main(["replay", "--lab", str(log)]) == 1
    out = capsys.readouterr().out
    assert "the log is explained by PD (flag 10), not by ACD as aaa.c says" in out
    assert main(["replay", "--lab", str(log), "--infer"]) == 0
    out = capsys.readouterr().out
    assert "the log is explained by PD (flag 10), not by ACD as aaa.c says" in out and "DIFFERS" not in out
    assert main(["replay", "--lab", str(log), "--controller", "PD"]) == 0
    assert "controller PD (flag 10, given)" in capsys.readouterr().out
    assert main(["replay", "--lab", str(log), "--controller", "ACD"]) == 1
    assert "explained by PD (flag 10), not by ACD (given)" in capsys.readouterr().out


def test_controller_names_are_those_of_rpl_run(pd_in_an_acd_folder, capsys):
    assert main(["replay", "--lab", str(pd_in_an_acd_folder), "--controller", "10"]) == 0
    capsys.readouterr()
    assert main(["replay", "--lab", str(pd_in_an_acd_folder), "--controller", "FAST"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown controller 'FAST'" in err


def test_a_wrong_controller_in_aaa_c_of_a_lab_session_is_named(tmp_path):
    """The lab's procedure with PD after F12 (ctr 10), aaa.c edited to say CT afterwards."""
    session = lab_session(tmp_path / "run", 0, 10.0, QUICK)
    lab = seed_upload(session, tmp_path / "lab")
    shutil.copy(tmp_path / "run" / "addresss.c", lab / "addresss.c")
    labfiles.write_experiment(lab / "aaa.c", labfiles.Experiment(0.5, 0.5, 0.5, 0.5, 3, 0, "aaact.c"))
    result = check_lab(lab / "aaact.c")
    assert not result.ok and "the log is explained by PD (flag 10), not by CT as aaa.c says" in result.controller_line
    assert check_lab(lab / "aaact.c", infer=True).ok


def test_adaptive_estimates_unknown_when_saving_began_are_said_so(tmp_path):
    """ACD tracked a warm-up cycle before saving: its estimates when saving
    began are not the parameter file's and not in the log."""
    run_in_workdir(tmp_path, ExperimentSpec(controller="ACD", amp=0.5, freq=0.5, cycles=1, warmup_cycles=1,
                                            save_mode=0))  # fmt: skip
    result = check_lab(tmp_path / "aaact.c", controller="ACD")
    assert "not proven" in result.controller_line and "VF_p1" in result.controller_line
    assert "never washes out" in result.controller_line
    assert not result.columns["u1"].judged and result.columns["err1"].judged
    assert result.ok  # err and dq still judged and agree; the torque is said not to be judged, and why
    without = tmp_path / "nowarm"
    run_in_workdir(without, ExperimentSpec(controller="ACD", amp=0.5, freq=0.5, cycles=1, save_mode=0))
    proven = check_lab(without / "aaact.c", controller="ACD")
    assert proven.ok and proven.columns["u1"].judged and "proven" in proven.controller_line


# -- --diff and rpl diff ----------------------------------------------------------------------------


def test_lab_diff_shows_the_first_divergence_and_the_state_before_it(seed_log, capsys):
    edit(seed_log, 1500, "u2")
    assert main(["replay", "--lab", str(seed_log), "--diff", "--json", "--before", "5"]) == 1
    report = json.loads(capsys.readouterr().out)
    first = report["first"]
    assert (first["record"], first["tick"], first["column"]) == (1500, 1500, "u2")
    assert first["ulp"] >= 1 and first["logged_hex"] != first["replayed_hex"]
    assert abs(float(first["logged"]) - float(first["replayed"])) == 1
    assert [row["tick"] for row in report["before"]] == list(range(1495, 1501))
    assert report["before"][-1]["u2"] == float(first["replayed"])
    assert report["columns"]["u2"]["judged"] and report["columns"]["u2"]["max_ulp"] == first["ulp"]
    assert main(["replay", "--lab", str(seed_log), "--diff", "--before", "3"]) == 1
    out = capsys.readouterr().out
    assert "first divergence: tick 1500, record 1500, t = 3 s, column u2 (output)" in out
    assert "firmware state of the 3 ticks before it" in out


def make_log(folder, **spec):
    run_in_workdir(folder, ExperimentSpec(**{"controller": "PD", "amp": 0.3, "freq": 1.0, "cycles": 2,
                                             "save_mode": 0, **spec}))  # fmt: skip
    return folder / "aaact.c"


def test_record_diff_names_a_firmware_change_with_the_state_before_it(tmp_path, monkeypatch, capsys):
    from nsklab.host.analysis import replay

    log = make_log(tmp_path)
    assert main(["replay", str(log), "--diff", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["first"] is None
    record = read_record(tmp_path / "aaact.c.rec.npz")
    record.positions[1500:] += 1  # as if the firmware had seen other counts from tick 1500
    monkeypatch.setattr(replay, "read_hashed_record", lambda path, sha256, folder=None: record)
    report = replay.record_report(log, before=4)
    first = report.first
    assert first.tick == 1500 and first.column == "err1" and first.stage == "firmware variable"
    assert first.record == int(np.flatnonzero(record.record_tick == 1500)[0]) and first.ulp > 0
    assert [row["tick"] for row in report.before] == list(range(1496, 1501))


def test_a_one_ulp_change_to_a_recorded_gain_is_named_at_its_tick(tmp_path, capsys):
    a = make_log(tmp_path / "a")
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    b = tmp_path / "b" / "aaact.c"
    assert main(["diff", str(a), str(b), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["first"] is None
    path = tmp_path / "b" / "aaact.c.rec.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    at = int(np.flatnonzero(arrays["action_name"] == "VF_kp1")[0])
    tick = int(arrays["action_tick"][at])
    value = np.float32(arrays["action_value"][at])
    arrays["action_value"][at] = float(np.nextafter(value, np.float32(np.inf)))
    np.savez_compressed(path, **arrays)
    assert main(["diff", str(a), str(b), "--json", "--before", "2"]) == 1
    report = json.loads(capsys.readouterr().out)
    first = report["first"]
    assert (first["tick"], first["column"], first["stage"], first["ulp"]) == (tick, "VF_kp1", "host input", 1)
    assert first["logged"] == f"{value:.9g}" and any("edited" in n for n in report["notes"])
    assert report["before"][-1]["tick"] == tick and "B:VF_kp1" in report["before"][-1]
    assert main(["diff", str(a), str(b)]) == 1
    assert f"first divergence: tick {tick}" in capsys.readouterr().out


def test_text_diff_of_two_lab_logs(seed_log, tmp_path, capsys):
    other = tmp_path / "other"
    shutil.copytree(seed_log.parent, other)
    edit(other / "aaact.c", 222, "dq2")
    assert main(["diff", str(seed_log), str(other / "aaact.c"), "--json", "--before", "1"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert (report["first"]["record"], report["first"]["column"]) == (222, "dq2")
    assert report["columns"]["dq2"]["differing"] == 1 and len(report["before"]) == 2
    assert main(["diff", str(seed_log), str(seed_log)]) == 0


def test_play_counts_the_ticks_it_played_the_same_way_twice(tmp_path):
    from nsklab.host.shell.play import playback_session

    log = make_log(tmp_path)
    session, program = playback_session(log, speed=None)
    total = session.playback.total
    session.runner.run(program, "playback")
    for _ in range(300):  # the firmware goes on live after the record: not counted as played
        session.runner.step()
    end = next(m for m in session.runner.messages if m.startswith("end of aaact.c"))
    assert f"played {total} ticks of aaact.c" in end
    assert session.playback.summary(log) == f"played {total} ticks of aaact.c, then {session.playback.live} live ticks"
    assert session.playback.played == total and session.playback.live >= 300


def test_an_integral_term_makes_the_torque_undetermined_and_says_why(tmp_path):
    """VF_lamai1 != 0: CT's reference velocity weighs serr1, the integral of
    err since the firmware started, which no log holds."""
    run_in_workdir(tmp_path, ExperimentSpec(controller="CT", amp=0.5, freq=0.5, cycles=1, save_mode=0,
                                            warmup_cycles=1, settings=(("VF_lamai1", 0.5),)))  # fmt: skip
    params = tmp_path / "addresss.c"
    lines = [line.split(";")[0] + "; 0.5" if "addr_VF_lamai1 " in line else line
             for line in params.read_text().splitlines()]  # fmt: skip
    params.write_text("\n".join(lines) + "\n")
    result = check_lab(tmp_path / "aaact.c", controller="CT")
    assert "serr1" in result.controller_line and "never washes out" in result.controller_line
    assert not result.columns["u1"].judged and result.columns["err1"].judged and result.ok


def test_record_diff_of_an_edited_aaact_c_names_the_text(tmp_path, capsys):
    log = make_log(tmp_path)
    lines = log.read_text().splitlines(keepends=True)
    fields = lines[321].split()
    fields[5] = last_digit_changed(fields[5])  # u1
    lines[321] = " ".join(fields) + "\n"
    log.write_text("".join(lines))
    assert main(["replay", str(log), "--diff", "--json", "--before", "2"]) == 1
    report = json.loads(capsys.readouterr().out)
    first = report["first"]
    assert (first["record"], first["column"], first["stage"]) == (321, "u1", "aaact.c text")
    assert report["columns"]["u1"]["differing"] == 0  # the record's float32 still agree: the text was edited
    assert report["columns"]["u1 (aaact.c text)"]["differing"] == 1 and len(report["before"]) == 3
    assert any("sha256 differs" in n for n in report["notes"])


def test_the_save_mode_is_proven_by_the_values(tmp_path, capsys):
    """A two-value log fits save modes 1, 3, 5 and 8-18 by its columns: the
    values say which (err + q_d whole counts: 5; whole counts a tick: 1)."""
    assert main(["init", str(tmp_path)]) == 0  # aaa.c: save 5
    assert main(["run", "--workdir", str(tmp_path), "--controller", "PD", "--save", "1", "--cycles", "1",
                 "--amp", "0.5", "--freq", "0.5"]) == 0  # fmt: skip
    capsys.readouterr()
    log = tmp_path / "aaact.c"
    assert main(["replay", "--lab", str(log)]) == 1
    assert "explained by save mode 1 (dq1 dq2: whole resolver counts a tick), not by save mode 5 as aaa.c says" in (
        capsys.readouterr().out
    )
    assert main(["replay", "--lab", str(log), "--infer"]) == 0
    capsys.readouterr()
    assert main(["run", "--workdir", str(tmp_path), "--controller", "PD", "--save", "5", "--cycles", "1",
                 "--amp", "0.5", "--freq", "0.5"]) == 0  # fmt: skip
    labfiles.write_experiment(tmp_path / "aaa.c", labfiles.Experiment(0.5, 0.5, 0.5, 0.5, 10, 1, "aaact.c"))
    capsys.readouterr()
    assert main(["replay", "--lab", str(log)]) == 1
    assert (
        "explained by save mode 5 (err1 err2: err + q_d is whole resolver counts from aaaref.c's row 0 on every "
        "record), not by save mode 1 as aaa.c says" in capsys.readouterr().out
    )
    result = check_lab(log, infer=True)
    assert result.ok and result.mode == 5 and result.replayed and result.columns["err1"].judged


def test_gains_that_are_not_addresss_c_are_found_and_named(tmp_path, capsys):
    assert main(["init", str(tmp_path)]) == 0  # addresss.c: VF_kp1 2040, aaa.c: ACD
    assert main(["run", "--workdir", str(tmp_path), "--controller", "PD", "--save", "0", "--cycles", "1",
                 "--amp", "0.5", "--freq", "0.5", "--set", "VF_kp1=1500", "--set", "VF_kd2=9.5"]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["replay", "--lab", str(tmp_path / "aaact.c")]) == 1
    out = capsys.readouterr().out
    assert (
        "the log is explained by PD (flag 10) with VF_kp1 = 1500, VF_kd1 = 45.6, VF_kp2 = 72, VF_kd2 = 9.5 "
        "(addresss.c: 2040, 45.6, 72, 7.6), not by ACD as aaa.c says with addresss.c's gains" in out
    )
    assert main(["replay", "--lab", str(tmp_path / "aaact.c"), "--infer"]) == 0


def test_many_edited_torques_of_an_adaptive_log_are_differences_not_an_unknown_start(seed_log):
    for record in range(1000, 1100):  # 4 % of the records: more than a few edits
        edit(seed_log, record, "u1")
    result = check_lab(seed_log)
    assert not result.ok and "the estimates' start is right" in result.controller_line
    assert result.columns["u1"].judged and result.columns["u1"].differing == 100
    assert result.first_differing == {"u1": 1000}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["diff", "{a}", "{missing}"], "no such file"),
        (["replay", "--lab", "{a}", "--before", "-1"], "--before takes a number of ticks >= 0"),
        (["replay", "--lab", "{a}", "--before", "x"], "--before takes a number of ticks"),
        (["diff", "{a}", "{other_mode}"], "their columns are not the same"),
    ],
)
def test_bad_diff_input_is_one_line(seed_log, tmp_path, capsys, argv, message):
    other = tmp_path / "other"
    other.mkdir()
    (other / "aaact.c").write_text("0 1e-05 2e-05\n0.002 1e-05 2e-05\n")
    labfiles.write_experiment(other / "aaa.c", labfiles.Experiment(0.5, 0.5, 0.5, 0.5, 10, 5, "aaact.c"))
    names = {"a": seed_log, "missing": tmp_path / "nope.c", "other_mode": other / "aaact.c"}
    before = {p: p.stat().st_mtime_ns for p in seed_log.parent.iterdir()}
    assert main([a.format(**names) for a in argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert {p: p.stat().st_mtime_ns for p in seed_log.parent.iterdir()} == before


@settings(max_examples=25, deadline=None)
@given(column=st.sampled_from(["err1", "err2", "dq1", "dq2", "u1", "u2"]), record=st.integers(0, 2339))
def test_any_last_digit_change_in_any_record_of_the_buffer_is_named(seed_log_folder, column, record):
    if column.startswith("dq") and record == 0:
        record = 1  # record 0's dq gives the count before it (the tolerance table says so)
    with tempfile.TemporaryDirectory() as tmp:
        lab = Path(tmp) / "lab"
        shutil.copytree(seed_log_folder, lab)
        edit(lab / "aaact.c", record, column)
        result = check_lab(lab / "aaact.c")
        assert not result.ok and result.first_differing == {column: record}
        assert f"first at record {record} (t = {record * 0.002:g} s)" in result.describe("aaact.c")


def test_diff_of_the_c_against_the_reference_on_one_record(tmp_path, capsys):
    log = make_log(tmp_path, controller="ACD")
    assert main(["replay", str(log), "--diff", "--impl", "both", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["first"] is None and all(c["max_ulp"] == 0 for c in report["columns"].values())
    ref = make_log(tmp_path / "ref", controller="ACD", impl="reference")
    assert main(["diff", str(log), str(ref), "--json"]) == 0  # each re-run on its own firmware: the same bits
    assert json.loads(capsys.readouterr().out)["first"] is None
