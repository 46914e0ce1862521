"""The one engine's promises: a sweep row is a run (`rpl run --json` of the
command --show prints gives the row exactly), a sweep's records replay bit
for bit, set_current_ref uses what the DSP saw, the timeline is printed, and
an internal error is not called the user's mistake."""

import csv
import json
import shlex

import numpy as np
import pytest

from nsklab.host.analysis import replay
from nsklab.host.cli import EXIT_INTERNAL, main
from nsklab.host.core.experiment import run
from nsklab.host.core.spec import ExperimentSpec

SWEEP = """
[base]
amp = 0.3
freq = 1.0
cycles = 1
payload_at = 0.3
[grid]
controller = ["PD", "ACD"]
payload = [0.0, 6.0]
"plant.resolver_noise" = [0.0, 1.0]
VF_kp2 = [72.0, -3.0e5]            # the second runs away: a safety stop
"""


def table(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_every_sweep_row_is_the_rpl_run_that_show_prints(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SWEEP)
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--workdir", str(tmp_path)]) == 0
    rows = table(tmp_path / "out" / "results.csv")
    assert len(rows) == 16 and 1 <= sum(r["status"] != "ok" for r in rows) < 16  # PD with a negative kp2 stops
    capsys.readouterr()
    for n, row in enumerate(rows):
        assert main(["sweep", str(tmp_path / "out"), "--show", str(n)]) == 0
        words = shlex.split(capsys.readouterr().out)
        assert words[:2] == ["rpl", "run"]
        code = main([*words[1:], "--json", "--workdir", str(tmp_path)])
        got = json.loads(capsys.readouterr().out)
        assert code == (0 if row["status"] == "ok" else 3)
        for column in ("norm1", "norm2", "max1", "max2"):
            assert float(row[column]) == got[column], (n, column)  # exactly: repr in the CSV, full precision
        assert int(row["saturated"]) == got["saturated"] and int(row["VI_faults"]) == got["VI_faults"]
        assert row["status"] == got["status"]
        assert got["controller"] == row["controller"] and float(row["payload"]) == got["payload"]
        assert float(row["plant.resolver_noise"]) == got["plant.resolver_noise"]


def test_sweep_records_replay_bit_for_bit(tmp_path):
    (tmp_path / "s.toml").write_text(SWEEP.replace("VF_kp2 = [72.0, -3.0e5]", "VF_kp2 = [72.0]"))
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--records", "--chunk", "3"]) == 0
    logs = sorted(out.glob("records/row-*/aaact.c"))
    assert len(logs) == 8
    for log in logs:
        results = replay.check(log, "both")
        assert all(r.identical for r in results), log
        sidecar = json.loads(log.with_name("aaact.c.json").read_text())
        row = int(log.parent.name.split("-")[1])
        assert sidecar["result"]["norm1"] == float(table(out / "results.csv")[row]["norm1"])


def test_set_current_ref_holds_where_the_dsp_sees_the_arm():
    """With a 1000-count resolver offset on link 1, the hold after
    set_current_ref keeps the arm within 2 counts of where it was: ref is
    pos, what the DSP saw (the arm's true counts would pull it 1000 away)."""
    from nsklab.host.core.runner import Ticks, seconds
    from nsklab.host.core.session import Session
    from nsklab.host.core.spec import section_5_2_gains
    from nsklab.host.core.stages import ResolverOffset

    session = Session(speed=None)
    session.ex.sensor_stages.append(ResolverOffset(link=1, counts=1000))
    session.ex.arm.reset(q=(0.01, -0.02))
    start = session.ex.arm.counts()

    def program():  # as the headless timeline's set-up: 99 (then 0: hold at ref), ref = pos, the gains
        session.ex.put("VF_controlflag", 99.0)
        yield Ticks(1)
        yield from session.set_current_ref()
        yield from session.apply_parameters(section_5_2_gains())
        yield seconds(1.0)

    session.runner.run(program())
    assert session.fw["ref1"] == start[0] + 1000 and session.fw["ref2"] == start[1]
    end = session.ex.arm.counts()
    assert abs(end[0] - start[0]) <= 2 and abs(end[1] - start[1]) <= 2, (start, end)


def test_the_headless_hold_refers_to_what_the_dsp_saw():
    spec = ExperimentSpec(controller="PD", amp=0.0, cycles=1, hold=0.5, stages=("ResolverOffset(link=1, counts=1000)",))
    result = run(spec)
    positions = result.session.recorder.positions_array()
    hold = result.timeline.windows["hold"][0]
    refs = [v for t, name, v, _ in result.session.recorder.actions if name == "ref1"]
    assert refs[-1] == positions[hold - 1, 0]  # the counts of the last tick before the hold, offset included


def test_dry_run_prints_the_timeline_and_writes_nothing(tmp_path, capsys):
    assert main(["run", "--workdir", str(tmp_path), "--dry-run", "--warmup", "1", "--payload", "5",
                 "--payload-at", "2", "--cycles", "2"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    for window in ("set-up", "warm-up", "saved", "hold"):
        assert f"{window} window starts" in text
    assert "plant payload = 5 kg" in text and "VF_kp1 = 2040" in text
    lines = [line.split() for line in text.splitlines()]
    saved = next(int(w[0]) for w in lines if "saved" in w and "starts" in w)
    assert any(w[0] == str(saved + 1000) and "payload" in w for w in lines)  # 2 s into the saved cycles
    assert list(tmp_path.iterdir()) == []


def test_a_forced_internal_error_is_not_a_users_mistake(tmp_path, monkeypatch, capsys):
    import nsklab.host.lab.pc as pc

    def broken(*args, **kwargs):
        np.array([1.0, 2.0]).reshape(3)  # numpy's own ValueError, deep inside

    monkeypatch.setattr(pc, "run", broken)
    code = main(["run", "--workdir", str(tmp_path), "--cycles", "1"])
    err = capsys.readouterr().err
    assert code == EXIT_INTERNAL and "internal error" in err and err.count("\n") == 1
    written = list(tmp_path.glob("rpl-internal-error-*.txt"))
    assert len(written) == 1 and "Traceback" in written[0].read_text() and str(written[0]) in err


@pytest.mark.parametrize("name", ["warmup", "save", "payload_at", "hold", "stages"])
def test_sweep_base_takes_rpl_runs_keys(tmp_path, name):
    from nsklab.host.batch.sweep import base_of

    value = {"warmup": 1, "save": 0, "payload_at": 0.5, "hold": 0.1, "stages": ["DacGain(link=1, gain=0.9)"]}[name]
    spec = base_of({name: value})
    field = {"warmup": "warmup_cycles", "save": "save_mode", "stages": "stages"}.get(name, name)
    assert getattr(spec, field) == (tuple(value) if name == "stages" else value)


def test_a_controller_flag_without_a_law_runs_only_when_raw(tmp_path, capsys):
    args = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--amp", "0.1", "--freq", "1", "--no-upload"]
    assert main([*args, "--controller", "42"]) == 2
    assert "no control law" in capsys.readouterr().err
    assert main([*args, "--controller", "42", "--raw", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["controller"] == "42"


@pytest.mark.parametrize(
    "text",
    [
        '[random]\nn = 2\nseed = "one"\nVF_kp1 = {uniform = [1, 2]}',
        "[grid]\nVF_kp1 = [[1, 2], [3]]",
        "base = 3",
        "[base]\nset = 5",
        "[grid]\nVF_kp1 = [1, nan]",
        '[grid]\nVF_kp1 = {scale = ["x"]}',
        '[random]\nn = 2\nVF_kp1 = {uniform = ["a", "b"]}',
        '[base]\ncycles = "six"',
        '[base]\nstages = "ResolverOffset(link=1, counts=3)"',
        "[grid]\npayload = [1e300]",
        "[base]\nwarmup = 1.5",
    ],
)
def test_a_sweep_spec_of_the_wrong_toml_type_is_one_line(tmp_path, text, capsys):
    (tmp_path / "s.toml").write_text(text + "\n")
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rpl: ") and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out" / "results.csv").exists()


def test_a_run_whose_upload_and_rescue_both_fail_has_its_own_status(tmp_path, monkeypatch, capsys):
    import nsklab.host.lab.pc as pc
    from nsklab.host.cli import EXIT_LOST

    def nowhere(pending, path, reference):
        raise pc.RescueFailed("upload to aaact.c failed and no rescue could be written: 500 records lost")

    monkeypatch.setattr(pc, "write_or_rescue", nowhere)
    code = main(["run", "--workdir", str(tmp_path), "--cycles", "1", "--amp", "0.1", "--freq", "1"])
    err = capsys.readouterr().err
    assert code == EXIT_LOST != 2 and "lost" in err and err.count("\n") == 1


def test_rpl_diff_sees_an_edited_text_beside_its_record(tmp_path, capsys):
    import shutil

    args = ["run", "--cycles", "1", "--amp", "0.3", "--freq", "1"]
    assert main([*args, "--workdir", str(tmp_path / "a")]) == 0
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    lines = (tmp_path / "b" / "aaact.c").read_text().splitlines(keepends=True)
    words = lines[100].split()
    words[1] = "0.5"
    lines[100] = " ".join(words) + "\n"
    (tmp_path / "b" / "aaact.c").write_text("".join(lines))
    capsys.readouterr()
    assert main(["diff", str(tmp_path / "a" / "aaact.c"), str(tmp_path / "b" / "aaact.c"), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["first"]["record"] == 100 and report["first"]["column"] == "err1"
    assert any("not the text its sidecar" in note for note in report["notes"])


@pytest.mark.parametrize("line", ['traj = "/etc/hostname"', 'traj = "../t.tra"', 'friction_params = "../p.json"'])
def test_a_sweep_spec_names_files_only_inside_the_workdir(tmp_path, line, capsys):
    (tmp_path / "s.toml").write_text(f"[base]\n{line}\ncycles = 1\n")
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--workdir", str(tmp_path)]) == 2
    assert "inside --workdir" in capsys.readouterr().err and not (tmp_path / "out").exists()
