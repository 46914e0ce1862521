"""Faults at every stage of the tick: each target x kind acts as the table
says or is refused in one line; a faulted run replays bit for bit; a sweep's
faults axis gives each row its `rpl run --fault`."""

import csv
import json

import numpy as np
import pytest

from nsklab.firmware import InputError
from nsklab.host.analysis import replay
from nsklab.host.cli import main
from nsklab.host.core.experiment import run
from nsklab.host.core.faults import KINDS, TARGETS, parse_fault, table_text
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab.pc import write_run_files
from nsklab.host.lab.record import read_record

SHORT = ExperimentSpec(controller="PD", amp=0.3, freq=1.0, cycles=1)
VALUES = {"bias": "50", "drift": "200", "noise": "3", "scale": "0.5", "delay": "5", "intermittent": "0.3",
          "quantise": "40", "saturate": "100", "ripple": "2,36", "overrun": "3", "jitter": "400", "drop": "1",
          "late": "30", "payload": "5", "friction": "2"}  # fmt: skip
MOTOR = {"bias": "2", "drift": "4", "noise": "3", "quantise": "2", "saturate": "2"}  # N m where counts would be tiny
PAIRS = [(t, k) for t, (_, _, kinds) in TARGETS.items() for k in kinds]


def fault_text(target, kind, at="0.2", span="0.4"):
    value = (MOTOR if target.startswith("motor") and kind in MOTOR else VALUES).get(kind)
    text = f"{target}:{kind}" + (f"={value}" if value else "")
    if target == "host":  # the host writes at the windows' starts: a window in the saved cycles holds none
        return text
    text += f"@{at}"
    return text if kind == "overrun" else text + f"+{span}"


def with_faults(*texts, spec=SHORT):
    return spec.with_settings([("faults", texts)])


@pytest.fixture(scope="module")
def clean():
    return run(SHORT)


@pytest.mark.parametrize(("target", "kind"), PAIRS)
def test_every_pair_acts_and_its_record_replays(target, kind, clean, tmp_path):
    result = run(with_faults(fault_text(target, kind)))
    assert result.row != clean.row, f"{target}:{kind} changed nothing"
    if result.complete and result.session.saved_k:  # a record of the run: the faulted run replays bit for bit
        write_run_files(result, tmp_path / "aaact.c")
        assert all(r.identical for r in replay.check(tmp_path / "aaact.c", "c"))


@pytest.mark.parametrize("target", list(TARGETS))
def test_every_other_pair_is_refused_in_one_line(target):
    for kind in set(KINDS) - set(TARGETS[target][2]):
        with pytest.raises(InputError, match=f"{target} does not take {kind}"):
            parse_fault(f"{target}:{kind}=1")


def window(result, text):
    first, last = parse_fault(text).window(result.timeline.windows["saved"][0], result.timeline.ticks)
    return first, last


def test_a_stuck_resolver_keeps_pos_through_its_window():
    text = "resolver1:stuck@0.2+0.5"
    result = run(with_faults(text))
    first, last = window(result, text)
    pos = result.session.recorder.positions_array()
    assert last - first == 250 and len(set(pos[first:last, 0].tolist())) == 1
    assert len(set(pos[last : last + 50, 0].tolist())) > 1  # and lets go after it


def test_a_dead_dac_applies_zero_torque_on_its_link():
    text = "dac2:off@0.2+0.3"
    result = run(with_faults(text))
    first, last = window(result, text)
    applied = result.session.recorder.applied.as_array()
    assert np.all(applied[first:last, 1] == 0) and np.any(applied[first:last, 0] != 0)
    assert np.any(applied[last:, 1] != 0)


def test_an_overrun_computes_no_control_for_its_ticks_and_holds_u(tmp_path):
    text = "dsp:overrun=3@0.5"
    result = run(with_faults(text))
    first, last = window(result, text)
    assert result.session.recorder.skipped == [first, first + 1, first + 2] and last == first + 3
    write_run_files(result, tmp_path / "aaact.c")
    assert read_record(tmp_path / "aaact.c.rec.npz").skipped == (first, first + 1, first + 2)
    assert all(r.identical for r in replay.check(tmp_path / "aaact.c", "both"))


def test_a_late_host_write_lands_late():
    gain = [("VF_kp1", 1000.0)]
    spec = SHORT.with_settings(gain)
    on_time = run(spec)
    late = run(with_faults("host:late=40", spec=spec))
    first = [t for t, name, _, _ in on_time.session.recorder.actions if name == "VF_kp1"]
    moved = [t for t, name, _, _ in late.session.recorder.actions if name == "VF_kp1"]
    assert [t + 40 for t in first] == moved


def test_motor_ripple_is_a_torque_of_the_link_angle():
    from nsklab.host.core.faults import lay_out

    plan = lay_out(("motor1:ripple=0.8,36",), 0, 0, 100)
    tau1, tau2 = plan.motor(5, 1.0, 2.0, 0.1, 0.3)
    assert tau1 == 1.0 + 0.8 * np.sin(36 * 0.1) and tau2 == 2.0


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("resolver1", "write TARGET:KIND"),
        ("resolver3:off", "no target 'resolver3'"),
        ("dac1:wobble", "no kind 'wobble'"),
        ("dac1:bias", "bias needs a VALUE"),
        ("dac1:off=3", "off takes no VALUE"),
        ("dac1:bias=nan", "VALUE must be finite"),
        ("dac1:bias=1_0", "VALUE must be a number, got '1_0' (C's decimal form"),
        ("arm:friction=0", "more than 0"),
        ("resolver1:stuck@100", "after the run's last tick"),
        ("dac1:bias=x", "VALUE must be a number"),
        ("dac1:intermittent=2", "probability from 0 to 1"),
        ("motor1:ripple=1", "takes A,n"),
        ("dsp:overrun=3+1", "takes no +FOR"),
        ("dac1:bias=1@-1", "AT must be"),
        ("host:late=0.5", "whole number of ticks"),
        ("arm:payload=1e300", "0 to 100 kg"),
    ],
)
def test_a_bad_fault_string_is_one_line_and_exit_2(text, words, tmp_path, capsys):
    code = main(["run", "--workdir", str(tmp_path), "--cycles", "1", "--fault", text])
    err = capsys.readouterr().err
    assert code == 2 and words in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


def test_list_faults_prints_every_pair_with_its_unit(capsys):
    assert main(["run", "--list-faults"]) == 0
    out = capsys.readouterr().out
    assert out == table_text() + "\n"
    for target, kind in PAIRS:
        assert any(line.split()[:2] == [target, kind] for line in out.splitlines())


def test_a_fault_plan_file(tmp_path, capsys):
    (tmp_path / "plan.toml").write_text(
        '[[fault]]\ntarget = "resolver1"\nkind = "noise"\nvalue = 2\nat = 0.2\n'
        'seed = 7\n[[fault]]\ntarget = "motor1"\nkind = "ripple"\nvalue = [0.8, 36]\n'
    )
    args = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--amp", "0.3", "--freq", "1", "--no-upload", "--json"]
    assert main([*args, "--faults", str(tmp_path / "plan.toml")]) == 0
    planned = json.loads(capsys.readouterr().out)
    assert planned["faults"] == ["resolver1:noise=2@0.2#7", "motor1:ripple=0.8,36"]
    assert main([*args, "--fault", "resolver1:noise=2@0.2#7", "--fault", "motor1:ripple=0.8,36"]) == 0
    assert json.loads(capsys.readouterr().out)["norm1"] == planned["norm1"]


def test_a_sweep_faults_axis_gives_each_row_its_rpl_run(tmp_path, capsys):
    spec = (
        '[base]\ncontroller = "ACD"\namp = 0.3\nfreq = 1.0\ncycles = 1\n[grid]\n'
        'faults = ["", "resolver1:stuck@0.2+0.3", "dac2:bias=80@0.1", "motor1:ripple=2,36;dsp:overrun=4@0.5"]\n'
    )
    (tmp_path / "s.toml").write_text(spec)
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--workdir", str(tmp_path)]) == 0
    with open(tmp_path / "out" / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["faults"] for r in rows][:2] == ["", "resolver1:stuck@0.2+0.3"]
    capsys.readouterr()
    for row in rows:
        args = ["run", "--workdir", str(tmp_path), "--controller", "ACD", "--cycles", "1", "--amp", "0.3",
                "--freq", "1", "--no-upload", "--json"]  # fmt: skip
        for text in filter(None, row["faults"].split(";")):
            args += ["--fault", text]
        main(args)
        got = json.loads(capsys.readouterr().out)
        assert float(row["norm1"]) == got["norm1"] and float(row["norm2"]) == got["norm2"]
        assert row["status"] == got["status"]


def test_the_shell_injects_lists_and_clears_faults(tmp_path):
    from nsklab.host.lab.pc import LabPC
    from nsklab.host.shell.commands import CommandError, execute

    session = LabPC(tmp_path, speed=None)
    session.ex.put("VF_controlflag", 10.0)
    assert "injected" in execute(session, "fault resolver1:stuck")
    assert "injected" in execute(session, "fault host:late=5")
    assert execute(session, "faults") == "faults: resolver1:stuck, host:late=5"
    with pytest.raises(CommandError):
        execute(session, "faults nope")
    with pytest.raises(InputError, match="does not take"):
        execute(session, "fault dsp:bias=3")
    session.ex.arm.reset(q=(0.01, 0.0))
    for _ in range(3):
        session.ex.tick()
    first = session.fw["pos1"]
    session.ex.arm.reset(q=(0.02, 0.0))
    session.ex.tick()
    assert session.fw["pos1"] == first  # stuck
    session.ex.put("VF_kp1", 123.0)
    session.ex.tick()
    assert session.fw["VF_kp1"] != 123.0  # 5 ticks late
    for _ in range(5):
        session.ex.tick()
    assert session.fw["VF_kp1"] == 123.0
    assert execute(session, "faults clear") == "2 faults taken out" and session.ex.sensor_stages == []
    session.ex.tick()
    assert session.fw["pos1"] != first


@pytest.mark.parametrize(
    ("text", "column", "stage"),
    [
        ("resolver1:bias=20@0.5", "pos1", "sensor stage"),
        ("dac1:bias=30@0.5", "applied u1", "actuator stage (D/A)"),
        ("dsp:overrun=3@0.5", "control() ran", "dsp tick (overrun)"),
        ("host:late=5", "VF_controlflag", "host input"),
        ("motor1:bias=3@0.5", "pos1", "sensor stage"),
    ],
)
def test_rpl_diff_shows_the_faults_stage_where_the_divergence_starts(text, column, stage, tmp_path, capsys):
    args = ["run", "--cycles", "1", "--amp", "0.3", "--freq", "1", "--controller", "PD"]
    assert main([*args, "--workdir", str(tmp_path / "clean")]) == 0
    assert main([*args, "--workdir", str(tmp_path / "faulted"), "--fault", text]) == 0
    capsys.readouterr()
    assert main(["diff", str(tmp_path / "clean" / "aaact.c"), str(tmp_path / "faulted" / "aaact.c"), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    first = report["first"]
    assert (first["column"], first["stage"]) == (column, stage)
    start = parse_fault(text).window(1301, 10**9)[0]
    assert first["tick"] == start or (stage == "sensor stage" and text.startswith("motor") and first["tick"] > start)
    assert any(text in note for note in report["notes"])  # the faulted side's fault, named


def test_probe_cases_of_the_new_surfaces(tmp_path, capsys):
    """Cases a hostile probe found: each now one line and the right status, nothing written or read outside."""
    import os

    work = tmp_path / "w"
    work.mkdir()
    os.mkfifo(work / "f.rpl")
    os.mkfifo(work / "p.toml")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "plan.toml").write_text('[[fault]]\ntarget = "dac1"\nkind = "off"\n')
    cases = [
        (["shell", "--script", str(work / "f.rpl"), "--workdir", str(work / "lab")], 2, "FIFO"),
        (["shell", "--script", "/dev/zero", "--workdir", str(work / "lab")], 2, "not a regular file"),
        (["run", "--workdir", str(work), "--faults", "p.toml"], 2, "FIFO"),
        (["run", "--workdir", str(work), "--faults", "../elsewhere/plan.toml"], 2, "leads outside"),
        (["run", "--workdir", str(work), "--fault", "arm:friction=0"], 2, "more than 0"),
        (["run", "--workdir", str(work), "--fault", "dac1:bias=1e+3@100"], 2, "after the run's last tick"),
    ]
    for args, status, words in cases:
        assert main(args) == status, args
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, (args, err)
    assert sorted(p.name for p in work.iterdir()) == ["f.rpl", "p.toml"]  # nothing written


def test_huge_stage_values_are_refused_and_a_runaway_saturates_the_counts(tmp_path, capsys):
    args = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--amp", "0.3", "--freq", "1", "--no-upload"]
    for stage in ("DacGain(link=2, gain=1e300)", "ResolverOffset(link=1)", "ResolverNoise(sigma=1, seed=-1)"):
        assert main([*args, "--stage", stage]) == 2
        assert capsys.readouterr().err.count("\n") == 1
    assert main([*args, "--fault", "arm:friction=100"]) == 3  # the arm runs away: a safety stop, not a traceback
    assert "stopped for safety" in capsys.readouterr().err


def test_a_faults_axis_adds_to_the_base_faults(tmp_path):
    from nsklab.host.batch.sweep import points_of, spec_of

    base, axes, points = points_of({"base": {"faults": ["dac2:bias=50@0.2"]}, "grid": {"faults": ["", "dac1:off"]}})
    assert [spec_of(base, axes, p).faults for p in points] == [("dac2:bias=50@0.2",),
                                                               ("dac2:bias=50@0.2", "dac1:off")]  # fmt: skip


def test_shell_edges_of_the_probe(tmp_path):
    """Piped input that ends without quit is a normal end (not exit 70); a
    symlinked history file is never written through; --record never
    overwrites the script or a lab file; sweep records never go through a symlink."""
    import os
    import subprocess
    import sys

    work = tmp_path / "w"
    work.mkdir()
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    os.symlink(outside / "hist", work / ".rpl_history")
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", "shell", "--speed", "max", "--workdir", str(work)],
                          input="get VF_kp1\n", capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert not (outside / "hist").exists()
    (work / "s.rpl").write_text("wait 2 ticks\n")
    for target in (work / "s.rpl", work / "addresss.c"):
        assert main(["shell", "--script", str(work / "s.rpl"), "--workdir", str(work), "--record", str(target)]) == 2
    assert (work / "s.rpl").read_text() == "wait 2 ticks\n"
    (tmp_path / "s.toml").write_text("[base]\namp = 0.3\nfreq = 1.0\ncycles = 1\n")
    (tmp_path / "out").mkdir()
    os.symlink(outside, tmp_path / "out" / "records")
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--records"]) == 2
    assert list(outside.iterdir()) == []


@pytest.mark.parametrize("text", ["arm:friction=2@0.3", "arm:payload=5@0.3", "motor1:ripple=2,36@0.2",
                                  "dsp:jitter=300@0.2", "host:late=7", "dac2:delay=4@0.2"])  # fmt: skip
def test_a_batch_of_faulted_runs_is_its_single_runs(text):
    from nsklab.host.core.experiment import run_batch

    spec = with_faults(text)
    single = run(spec)
    batch, _ = run_batch([spec, SHORT, spec])
    assert batch[0].row == batch[2].row == single.row and batch[1].row != single.row


def test_plans_add_up_and_the_dry_run_shows_faults_and_stages(tmp_path, capsys):
    (tmp_path / "a.toml").write_text('[[fault]]\ntarget = "dac1"\nkind = "off"\nat = 1\n')
    (tmp_path / "b.toml").write_text('[[fault]]\ntarget = "resolver2"\nkind = "bias"\nvalue = 3\n')
    args = ["run", "--workdir", str(tmp_path), "--dry-run", "--faults", "a.toml", "--faults", "b.toml",
            "--fault", "host:late=2", "--stage", "DacGain(link=1, gain=0.9)"]  # fmt: skip
    assert main([*args, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["faults"] == ["dac1:off@1", "resolver2:bias=3", "host:late=2"]
    assert data["stages"] == ["DacGain(link=1, gain=0.9)"] and data["windows"]["saved"][1] == data["ticks"] - 1
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "fault: dac1:off@1" in text and "stage: DacGain(link=1, gain=0.9)" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml", "b.toml"]


def test_second_probe_cases(tmp_path, capsys):
    """A refused sweep leaves an earlier sweep's folder as it was; an upload
    never replaces the plan or the traj.tra note it read; --record never
    replaces an upload; a script's '#SEED' is no comment; plan fields are
    typed; a stage or payload step after the run's end is refused."""
    from nsklab.host.shell.script import parse_script

    (tmp_path / "s1.toml").write_text("[base]\namp = 0.3\nfreq = 1.0\ncycles = 1\n")
    assert main(["sweep", str(tmp_path / "s1.toml"), "--out", str(tmp_path / "o1"), "--workers", "1"]) == 0
    before = sorted((p.name, p.stat().st_size) for p in (tmp_path / "o1").rglob("*"))
    (tmp_path / "t2.toml").write_text(
        '[base]\namp = 0.3\nfreq = 1.0\ncycles = 1\n[grid]\nfaults = ["resolver1:stuck@100"]\n'
    )
    assert main(["sweep", str(tmp_path / "t2.toml"), "--out", str(tmp_path / "o1")]) == 2
    assert "t2.toml: row 0" in capsys.readouterr().err
    assert sorted((p.name, p.stat().st_size) for p in (tmp_path / "o1").rglob("*")) == before
    work = tmp_path / "w"
    work.mkdir()
    (work / "plan.toml").write_text('[[fault]]\ntarget = "dac1"\nkind = "off"\nat = 0.2\n')
    run_args = ["run", "--workdir", str(work), "--cycles", "1", "--amp", "0.3", "--freq", "1"]
    assert main([*run_args, "--faults", "plan.toml", "--out", "plan.toml"]) == 2
    assert main([*run_args, "--out", "traj.tra.json"]) == 2
    assert (work / "plan.toml").read_text().startswith("[[fault]]")
    assert main(run_args) == 0
    (work / "s.rpl").write_text("wait 2 ticks\n")
    assert (
        main(["shell", "--script", str(work / "s.rpl"), "--workdir", str(work), "--record", str(work / "aaact.c")]) == 2
    )
    actions = parse_script("type fault resolver1:noise=3#5  # a comment\n", "x.rpl")
    assert actions[0].text.endswith("resolver1:noise=3#5")
    (work / "bad.toml").write_text('[[fault]]\ntarget = "arm"\nkind = "payload=3"\n')
    assert main([*run_args, "--faults", "bad.toml", "--no-upload"]) == 2
    assert main([*run_args, "--no-upload", "--stage", "StuckResolver(link=2, start=99999999)"]) == 2
    assert main([*run_args, "--no-upload", "--payload", "5", "--payload-at", "100"]) == 2
    assert main([*run_args, "--no-upload", "--stage", "DacGain(link=1, gain=0x10)"]) == 2
    assert main([*run_args, "--no-upload", "--controller", "2147483647", "--raw"]) == 2
    capsys.readouterr()


def test_the_shell_takes_at_most_max_faults(tmp_path):
    from nsklab.host.core.faults import MAX_FAULTS
    from nsklab.host.lab.pc import LabPC
    from nsklab.host.shell.commands import execute

    session = LabPC(tmp_path, speed=None)
    for _ in range(MAX_FAULTS):
        execute(session, "fault resolver1:bias=1")
    with pytest.raises(InputError, match=f"at most {MAX_FAULTS} faults"):
        execute(session, "fault resolver1:bias=1")
    assert execute(session, "faults clear") == f"{MAX_FAULTS} faults taken out"


def test_an_overflowing_plant_is_a_safety_stop_in_the_projects_words(tmp_path, capsys):
    args = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--amp", "0.3", "--freq", "1", "--no-upload"]
    assert main([*args, "--fault", "motor1:bias=1e9"]) == 3
    err = capsys.readouterr().err
    assert "stopped for safety" in err and "Numerical result" not in err and "math domain" not in err
