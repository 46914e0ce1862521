"""The headless core: the experiment spec and its parameter names, runs that
write nothing, the tick's stages, the one replay engine."""

import os

import numpy as np
import pytest

from nsklab.host.analysis import replay
from nsklab.host.cli import main
from nsklab.host.core import stages
from nsklab.host.core.experiment import run
from nsklab.host.core.recording import HostInput, InputSchedule, Recorder, replay_inputs
from nsklab.host.core.session import Session, make_firmware
from nsklab.host.core.spec import ExperimentSpec, checked_setting, parameter_names, section_5_2_gains
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.pc import write_run_files
from nsklab.host.lab.record import read_record
from nsklab.host.shell.play import playback_session
from nsklab.plant import LUGRE_LINK1

SHORT = dict(amp=0.3, freq=1.0, cycles=1)  # 500 points


def test_run_writes_no_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = run(ExperimentSpec(controller="PD", **SHORT))
    assert os.listdir(tmp_path) == []
    assert result.errors.shape == (500, 2) and result.upload is None
    up = write_run_files(result, tmp_path / "x.c")  # the optional step after the run
    assert up.records == 500 and sorted(os.listdir(tmp_path)) == ["x.c", "x.c.aaaref.c", "x.c.json", "x.c.rec.npz"]


def test_default_gains_are_those_rpl_init_writes(tmp_path):
    from nsklab.host.lab.pc import init_workdir, workdir_gains

    init_workdir(tmp_path)
    assert workdir_gains(tmp_path) == section_5_2_gains()


def test_set_names_firmware_variables_and_plant_parameters():
    spec = ExperimentSpec().with_settings(
        [("VF_kp1", 1000), ("plant.p1", 3.6), ("plant.lugre.link1.fs", 9.0), ("plant.payload", 2.0), ("cycles", 2)]
    )
    assert spec.cycles == 2 and spec.payload == 2.0
    assert spec.firmware_settings() == [("VF_kp1", 1000.0)]
    kwargs = spec.arm_kwargs()
    assert kwargs["arm"].p1 == 3.6 and kwargs["lugre"][0].fs == 9.0 and kwargs["lugre"][0].fc == LUGRE_LINK1.fc
    names = {n for n, _ in parameter_names()}
    assert {"VF_kp1", "plant.p1", "plant.lugre.link2.beta0", "payload", "controller", "friction"} <= names


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("VF_kp1", 1e39, "out of its range"),
        ("VI_PTS", 2.5, "not a whole number"),
        ("plant.nope", 1.0, "no parameter 'plant.nope'"),
        ("plant.lugre.link3.fs", 1.0, "no parameter"),
        ("VF_kpp1", 1.0, "closest: VF_kp1"),
        ("plant.p1", float("inf"), "finite"),
        ("plant.substeps", 0, "plant.substeps must be 1 to 1024"),
        ("payload", 1e300, "payload must be 0 to 100 kg"),
        ("plant.lugre.link1.ws", 1e-200, "ws must be 1e-06 to"),
    ],
)
def test_bad_settings_are_refused_with_the_name(name, value, message):
    with pytest.raises(ValueError, match=message):
        checked_setting(name, value)


def test_a_plant_setting_reaches_the_plant():
    base = run(ExperimentSpec(controller="PD", **SHORT))
    heavier = run(ExperimentSpec(controller="PD", settings=(("plant.p1", 4.5),), **SHORT))
    assert heavier.session.arm.params.p1 == 4.5
    assert not np.array_equal(base.errors, heavier.errors)


def test_cli_set_and_list_parameters(tmp_path, capsys):
    assert main(["run", "--list-parameters"]) == 0
    out = capsys.readouterr().out
    assert "plant.lugre.link1.fs" in out and "VF_kp1" in out
    args = ["run", "--workdir", str(tmp_path), "--cycles", "1", "--freq", "1", "--amp", "0.3", "--controller", "PD"]
    assert main([*args, "--set", "VF_kp1=1e39"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "VF_kp1" in err and not (tmp_path / "aaact.c").exists()
    assert main([*args, "--set", "VF_kd1=40", "--set", "plant.p2=0.45", "--no-upload"]) == 0
    assert "no lab files written" in capsys.readouterr().out and not (tmp_path / "aaact.c").exists()


# -- stages ------------------------------------------------------------------------------


def test_stage_callables():
    off = stages.ResolverOffset(link=2, counts=5, start=3)
    assert off(2, 10, 20) == (10, 20) and off(3, 10, 20) == (10, 25)
    stuck = stages.StuckResolver(link=1, start=1)
    assert stuck(0, 1, 2) == (1, 2) and stuck(1, 7, 2) == (7, 2) and stuck(2, 9, 3) == (7, 3)
    assert stages.DacGain(link=1, gain=0.5)(0, 101, 7) == (50, 7)
    noise_a, noise_b = stages.ResolverNoise(1.0, seed=4), stages.ResolverNoise(1.0, seed=4)
    assert [noise_a(t, 0, 0) for t in range(50)] == [noise_b(t, 0, 0) for t in range(50)]
    assert stages.DacExcitation(((1, 2), (3, 4)), start=1)(2, 10, 10) == (13, 14)
    with pytest.raises(ValueError, match="link must be 1 or 2"):
        stages.ResolverOffset(link=3, counts=1)


def test_sensor_stage_is_recorded_so_replay_stays_bit_identical(tmp_path):
    spec = ExperimentSpec(controller="ACD", save_mode=6, **SHORT)
    plain = run(spec)
    noisy = run(spec, stages=([stages.ResolverNoise(2.0, seed=1)], []))
    assert not np.array_equal(plain.errors, noisy.errors)
    write_run_files(noisy, tmp_path / "aaact.c")
    results = replay.check(tmp_path / "aaact.c", "both")
    assert all(r.identical for r in results)
    info = replay.read_sidecar(tmp_path / "aaact.c.json")
    assert info["stages"]["sensor"] == ["ResolverNoise(sigma=2.0, seed=1)"] and info["stages"]["actuator"] == []


def test_actuator_stage_changes_the_plant_and_is_recorded(tmp_path):
    spec = ExperimentSpec(controller="PD", save_mode=6, **SHORT)
    weak = run(spec, stages=([], [stages.DacGain(link=1, gain=0.5)]))
    plain = run(spec)
    assert weak.norm2[0] > plain.norm2[0]
    write_run_files(weak, tmp_path / "aaact.c")
    record = read_record(tmp_path / "aaact.c.rec.npz")
    assert record.applied is not None and len(record.applied) == len(record.positions)
    saved = labfiles.read_upload(tmp_path / "aaact.c", 6)
    # the firmware's u1 is logged; the plant got half of it
    ticks = record.record_tick[:50]
    assert np.all(record.applied[ticks, 0] == np.round(0.5 * saved["u1"][:50]))
    assert replay.check(tmp_path / "aaact.c", "c")[0].identical


def test_no_stages_no_applied_record(tmp_path):
    result = run(ExperimentSpec(controller="PD", **SHORT))
    assert result.session.recorder.applied is None


# -- the one replay engine ---------------------------------------------------------------


def test_playback_applies_every_table_load_of_a_tick(tmp_path):
    """Two table loads at one tick: the replay and --play both apply both, in
    order (the old playback kept only the last one of a tick)."""
    session = Session(speed=None)
    rows_a = np.full((2503, 6), 0.1, np.float32)
    rows_b = np.full((10, 6), -0.2, np.float32)
    session.ex.load_tables(rows_a)
    session.ex.load_tables(rows_b)  # the same tick
    session.ex.put("VF_controlflag", 10.0)
    for _ in range(5):
        session.ex.tick()
    rec = session.ex.recorder
    assert [t for t, _ in rec.table_loads] == [0, 0]
    fw = make_firmware("c")
    fw.restore(rec.snapshot)
    replay_inputs(fw, rec.positions_array(), InputSchedule.of(rec))
    assert np.array_equal(fw.table("TF_q1"), session.fw.table("TF_q1"))
    assert fw.table("TF_q1")[0] == np.float32(-0.2)


def test_play_loads_tables_sharing_a_tick(tmp_path):
    from nsklab.host.lab.pc import capture_upload, write_or_rescue

    session = Session(speed=None)
    ex = session.ex
    ex.put("VF_controlflag", 10.0)
    ex.put("VF_csaveflag", 5.0)
    ex.put("iSave", 5)
    ex.put("Host_Trigger", 1.0)
    ex.tick()
    ex.load_tables(np.full((3, 6), 0.25, np.float32))
    ex.load_tables(np.full((3, 6), 0.5, np.float32))
    ex.tick()
    session.points = 3
    write_or_rescue(capture_upload(session, "aaact.c", "aaaref.c"), tmp_path / "aaact.c", tmp_path / "aaaref.c")
    session, program = playback_session(tmp_path / "aaact.c", speed=None)
    session.runner.run(program, "playback")
    assert session.fw.table("TF_q1")[0] == np.float32(0.5)
    assert np.array_equal(session.fw.snapshot(), ex.fw.snapshot())


def test_apply_input_is_the_executive_path():
    session = Session(speed=None)
    session.ex.submit(HostInput.write("VF_kp1", 123.0, "script"))
    session.ex.tick()
    assert session.fw["VF_kp1"] == 123.0
    assert session.ex.recorder.actions[-1] == (0, "VF_kp1", 123.0, "script")


def test_recorder_frozen_copy_is_independent():
    rec = Recorder(b"", 0)
    rec.position(1, 2)
    copy = rec.frozen()
    rec.position(3, 4)
    assert copy.ticks() == 1 and rec.ticks() == 2


@pytest.mark.parametrize(
    ("controller", "norm2", "max_abs"),
    [
        ("PD", [0.18771056591752497, 0.7912343519059175], [0.008838057518005371, 0.028486967086791992]),
        ("ACD", [0.19291456154706257, 0.08393802853266538], [0.007034406065940857, 0.0031835436820983887]),
    ],
)
def test_circle_figures_are_those_of_the_first_release(controller, norm2, max_abs):
    """The report's circle run (one warm-up cycle, then a saved one), to the
    bit as the first release computed it: the closed loop is sensitive to a
    one-ulp change in the plant (slow joints sit near resolver count
    boundaries), so this guards every refactoring of the plant and the host."""
    result = run(ExperimentSpec(controller=controller, traj="circle", cycles=1, warmup_cycles=1, save_mode=5))
    assert result.norm2.tolist() == norm2 and result.max_abs.tolist() == max_abs


def test_rpl_run_makes_a_new_working_folder(tmp_path):
    assert (
        main(["run", "--workdir", str(tmp_path / "new" / "lab"), "--cycles", "1", "--freq", "1", "--amp", "0.3"]) == 0
    )
    assert (tmp_path / "new" / "lab" / "aaact.c").exists() and (tmp_path / "new" / "lab" / "addresss.c").exists()
