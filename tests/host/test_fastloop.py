"""A single run's ticks in C calls (nsklab.host.core.fastloop) give the
per-tick path's bits: every figure, saved word, record and state (==)."""

import io
from pathlib import Path

import numpy as np
import pytest

from nsklab import traj
from nsklab.firmware import Firmware
from nsklab.host.core import fastloop
from nsklab.host.core.engine import ArmGroup, Engine, FirmwareGroup
from nsklab.host.core.experiment import run
from nsklab.host.core.spec import ExperimentSpec
from nsklab.plant import NSKArm


def both_ways(monkeypatch, spec, workdir=".", **kwargs):
    """(per tick, C loop) results of `spec`, and the ticks each C call of the second ran."""
    monkeypatch.setattr(fastloop, "ENABLED", False)
    slow = run(spec, workdir, **kwargs)
    monkeypatch.setattr(fastloop, "ENABLED", True)
    calls = []
    real = fastloop.SingleLoop.run

    def counted(self, *args, **kw):
        ran, stopped = real(self, *args, **kw)
        calls.append(ran)
        return ran, stopped

    monkeypatch.setattr(fastloop.SingleLoop, "run", counted)
    fast = run(spec, workdir, **kwargs)
    return slow, fast, calls


def assert_same(a, b) -> None:
    assert a.row == b.row and a.sum_squares == b.sum_squares and a.peaks == b.peaks
    assert (a.ticks, a.ticks_tracked, a.stop_tick, a.stopped, a.saturated, a.faults) == (
        b.ticks, b.ticks_tracked, b.stop_tick, b.stopped, b.saturated, b.faults)  # fmt: skip
    assert np.array_equal(a.errors.view(np.uint64), b.errors.view(np.uint64))
    sa, sb = a.session, b.session
    assert (sa.saved_k, sa.saved_mode) == (sb.saved_k, sb.saved_mode)
    assert sa.fw.snapshot() == sb.fw.snapshot()  # every firmware word, the save buffer with them
    arm_a, arm_b = sa.arm, sb.arm
    assert arm_a.state == arm_b.state and arm_a.tau == arm_b.tau and arm_a.t == arm_b.t
    ra, rb = sa.recorder, sb.recorder
    assert np.array_equal(ra.positions_array(), rb.positions_array())
    assert ra.actions == rb.actions and ra.record_ticks == rb.record_ticks
    assert (ra.last_k, ra.closed, ra.skipped) == (rb.last_k, rb.closed, rb.skipped)


def test_a_six_cycle_run_is_the_per_tick_runs_bits(monkeypatch):
    seen = []
    slow, fast, calls = both_ways(monkeypatch, ExperimentSpec(cycles=6), progress=lambda d, t: seen.append((d, t)))
    assert_same(slow, fast)
    assert seen[: len(seen) // 2] == seen[len(seen) // 2 :] and len(seen) >= 6  # the same progress calls
    assert slow.ticks == 16296 and slow.complete and max(calls) <= fastloop.CAP and len(calls) >= 4


def test_a_record_that_fills_the_save_buffer_closes_on_the_same_tick(monkeypatch):
    spec = ExperimentSpec(amp=0.3, freq=1.0, cycles=6, save_mode=0)  # 14 words a tick: full after 2340 ticks
    slow, fast, calls = both_ways(monkeypatch, spec)
    assert_same(slow, fast)
    assert fast.session.recorder.closed and len(fast.session.recorder.positions) < fast.ticks


@pytest.mark.parametrize("friction", ["lugre", "dahl", "none"])
def test_a_payload_step_is_the_per_tick_runs_bits(monkeypatch, friction):
    spec = ExperimentSpec(amp=0.3, freq=1.0, cycles=2, save_mode=5, payload=5.0, payload_at=0.4, friction=friction)
    slow, fast, calls = both_ways(monkeypatch, spec)
    assert_same(slow, fast)
    assert fast.session.arm.payload == 5.0 and len(calls) > 2  # the step is a boundary of the C calls


def test_a_safety_stop_is_the_per_tick_runs_bits(monkeypatch, tmp_path):
    text = traj.tra_text(traj.sine(0.3, 1.0, 0.3, 1.0)).splitlines(keepends=True)
    text[200] = "1e30 1e30 0 0 0 0 \n"
    (tmp_path / "t.tra").write_text("".join(text))
    spec = ExperimentSpec(cycles=1, save_mode=5, traj="t.tra", points=500, controller="PD")
    slow, fast, calls = both_ways(monkeypatch, spec, tmp_path)
    assert_same(slow, fast)
    assert fast.stop_tick is not None and "tracking error" in fast.stopped and fast.ticks_tracked == 200
    assert calls and sum(calls) > 200  # the C ran up to the stopping tick


def test_a_run_with_a_python_stage_ticks_in_python(monkeypatch):
    spec = ExperimentSpec(amp=0.3, freq=1.0, cycles=1, save_mode=5).with_settings([("plant.resolver_noise", 1.0)])
    slow, fast, calls = both_ways(monkeypatch, spec)
    assert_same(slow, fast)
    assert calls == []  # the sensor stage needs every tick


def engine_of(arm):
    fw = Firmware()
    fw["VF_controlflag"] = 2.0
    return Engine(FirmwareGroup([fw]), ArmGroup([arm]), [[]], [[]], [None])


def test_a_plant_that_stops_being_finite_is_handed_back_to_python(monkeypatch):
    """The C puts the arm back as it was before the failing step; the
    scalar arm takes that step and the engine says why, as per tick."""
    results = []
    for enabled in (False, True):
        arm = NSKArm()
        arm.reset(q=(0.1, 0.2))
        engine = engine_of(arm)
        for _ in range(30):
            engine.tick()
        arm._v1 = 1e200  # the next step overflows
        monkeypatch.setattr(fastloop, "ENABLED", enabled)
        loop = fastloop.SingleLoop.of(engine)
        if loop is None:
            stopped = engine.tick()
        else:
            assert loop.usable()
            ran, stopped = loop.run(100)
            assert ran == 0
        results.append((bool(stopped[0]), engine.why, engine.tick_count, arm.state, engine.fw.members[0].snapshot()))
    assert results[0] == results[1]
    assert results[0][0] and "non-finite" in results[0][1][0]


SESSIONS = Path(__file__).resolve().parents[2] / "examples" / "sessions"


def script_both_ways(monkeypatch, tmp_path, script):
    """The shell's session `script` at 'max', per tick and with run_ticks:
    (files, messages, session) of each, and the ticks each C call ran."""
    from nsklab.host.shell import headless

    out = []
    for enabled in (False, True):
        monkeypatch.setattr(fastloop, "ENABLED", enabled)
        sessions = []

        class Kept(headless.LabPC):
            def __init__(self, *args, kept=sessions, **kwargs):
                super().__init__(*args, **kwargs)
                kept.append(self)

        monkeypatch.setattr(headless, "LabPC", Kept)
        text = io.StringIO()
        (tmp_path / str(enabled)).mkdir()
        monkeypatch.chdir(tmp_path / str(enabled))  # the same folder name in the messages
        assert headless.run_script(SESSIONS / script, "lab", out=text) == 0, text.getvalue()[-2000:]
        files = {p.name: p.read_bytes() for p in sorted(Path("lab").iterdir()) if p.is_file()}
        out.append((files, text.getvalue(), sessions[0]))
    return out


@pytest.mark.parametrize("script", ["payload.rpl", "home_after_ctrl_c.rpl", "f2_f12.rpl"])
def test_the_shells_executive_at_max_is_the_per_tick_sessions_bits(monkeypatch, tmp_path, script):
    calls = []
    real = fastloop.SingleLoop.run

    def counted(self, *args, **kw):
        ran, stopped = real(self, *args, **kw)
        calls.append(ran)
        return ran, stopped

    monkeypatch.setattr(fastloop.SingleLoop, "run", counted)
    (files_a, text_a, a), (files_b, text_b, b) = script_both_ways(monkeypatch, tmp_path, script)
    assert text_a == text_b
    assert files_a.keys() == files_b.keys() and "aaact.c" in files_a
    for name in files_a:
        assert files_a[name] == files_b[name], name
    assert a.ex.tick_count == b.ex.tick_count and a.fw.snapshot() == b.fw.snapshot()
    assert a.ex.arm.state == b.ex.arm.state and list(a.ex.history) == list(b.ex.history)
    assert sum(calls) > 1000  # the session's Ticks waits and idle ticks ran in C calls


@pytest.mark.parametrize("seed", range(6))
def test_the_bulk_record_of_many_ticks_is_the_tick_by_tick_record(seed):
    """fastloop._record against Recorder.position/after_tick tick by tick:
    k growing by any amount, reset, the save mode changing, TF_output filling."""
    from nsklab.firmware import SAVE_GUARD
    from nsklab.host.core.recording import SAVE_WIDTHS, Recorder

    rng = np.random.default_rng(seed)
    n = 600
    steps = rng.choice([0, 1, 2, 3, 14, 28, 40], n)
    k = np.cumsum(steps).astype(np.int64)
    k[rng.integers(0, n, 3)] = 0  # Slave_Trigger(0) resets k
    k = np.minimum(k * (1 + seed % 3) * (40 if seed >= 4 else 1), 2**32 - 1).astype(np.uint32)
    modes = rng.choice([5, 5, 5, 0, 6, -1], n).astype(np.int32) if seed % 2 else np.full(n, 5, dtype=np.int32)
    positions = rng.integers(-5000, 5000, (n, 2)).astype(np.int32)
    first = 37
    one, bulk = Recorder(b"", 10, close_when_full=seed >= 4), Recorder(b"", 10, close_when_full=seed >= 4)
    one.last_k = bulk.last_k = 4
    for t in range(n):
        one.position(int(positions[t, 0]), int(positions[t, 1]))
        one.after_tick(first + t + 1, int(k[t]), SAVE_WIDTHS.get(int(modes[t])))
    fastloop._record(bulk, positions, k, modes, n, n, first)
    assert np.array_equal(one.positions_array(), bulk.positions_array())
    assert one.record_ticks == bulk.record_ticks and list(one.record_ticks) == list(bulk.record_ticks)
    assert (one.last_k, one.closed) == (bulk.last_k, bulk.closed)
    if seed >= 4:
        assert bulk.closed and int(k.max()) >= SAVE_GUARD


def test_an_interrupted_run_stops_between_two_c_calls_as_per_tick_at_that_tick(monkeypatch):
    """Ctrl-C (interrupted()) is looked at between two C calls, at most CAP
    ticks apart; what the run leaves is the per-tick run's interrupted there."""
    asked = []
    monkeypatch.setattr(fastloop, "ENABLED", True)
    fast = run(ExperimentSpec(cycles=6), interrupted=lambda: asked.append(1) or len(asked) > 32)
    assert fast.interrupted and 2000 < fast.ticks < 16296 and len(asked) == 33
    looked = []
    monkeypatch.setattr(fastloop, "ENABLED", False)  # per tick: interrupted() before every tick
    slow = run(ExperimentSpec(cycles=6), interrupted=lambda: looked.append(1) or len(looked) > fast.ticks)
    assert slow.interrupted
    assert_same(slow, fast)
