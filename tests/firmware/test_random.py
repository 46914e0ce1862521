"""Random host sessions: hypothesis draws the host's actions (controller,
trigger, F12, table length, display, targets, gains) and the resolver counts;
C, reference and the seed's servo.c agree after every tick.  Plus the long
run: at least 10^5 compared ticks, C against reference."""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsklab.firmware import DISPLAY_MODES, LAWS, SAVE_LAYOUTS, Firmware
from nsklab.firmware.reference import ReferenceFirmware
from tests.firmware import seed_oracle
from tests.firmware.lockstep import Follower, Lockstep, following_positions, sine_tables

SEED_LAW_FLAGS = [law.flag for law in LAWS if law.from_seed]
EXECUTIVE_FLAGS = [7, 100, 98, 97, 99]  # home, inactive, stay, zero, reset
UNASSIGNED = [flag for flag in (0, 5, 6, 9) if flag not in {law.flag for law in LAWS}][:2]
FLAGS = SEED_LAW_FLAGS + EXECUTIVE_FLAGS + UNASSIGNED  # what the seed's servo.c can run
ALL_FLAGS = [law.flag for law in LAWS] + EXECUTIVE_FLAGS + UNASSIGNED


def actions(flags, laws, displays, saves):
    return st.one_of(
        st.tuples(st.just("VF_controlflag"), st.sampled_from(flags)),
        st.tuples(st.just("Host_Trigger"), st.sampled_from([0.0, 1.0, 1.0, 1.0])),
        st.tuples(st.just("F12"), st.tuples(st.sampled_from(laws), saves)),
        st.tuples(st.just("VI_PTS"), st.integers(1, 2503)),
        st.tuples(st.just("VF_CYCNUM"), st.integers(-1, 3)),
        st.tuples(st.just("VF_display"), displays),
        st.tuples(st.sampled_from(["VF_q1", "VF_q2"]), st.floats(-1.5, 1.5)),
        st.tuples(
            st.sampled_from(["VF_kp1", "VF_kd2", "VF_gAmmap1", "VF_gamma02", "VF_lamai1", "ki2"]), st.floats(0, 50)
        ),
        st.tuples(st.sampled_from(["VF_tau1max", "VF_tau2max"]), st.floats(0, 300)),
    )


# the seed's display modes are 0-19 and its save modes 0-18; the modes above
# show the emulator's own laws' state
SEED_DISPLAYS = st.one_of(st.integers(0, 19), st.integers(DISPLAY_MODES, DISPLAY_MODES + 2))
SEED_SAVES = st.one_of(st.integers(0, 18), st.integers(len(SAVE_LAYOUTS), len(SAVE_LAYOUTS) + 2))
segment = st.tuples(st.integers(1, 120), actions(FLAGS, SEED_LAW_FLAGS, SEED_DISPLAYS, SEED_SAVES))
every_law_segment = st.tuples(
    st.integers(1, 120),
    actions(
        ALL_FLAGS,
        [law.flag for law in LAWS],
        st.integers(0, DISPLAY_MODES + 1),
        st.integers(0, len(SAVE_LAYOUTS) + 1),
    ),
)
walk = st.tuples(st.integers(0, 2**31 - 1), st.sampled_from([0.5, 5.0, 80.0]))


def apply(ls, act):
    name, value = act
    if name == "F12":
        controller, save_mode = value
        ls.set("VF_controlflag1", controller)
        ls.set("VF_csaveflag1", save_mode)
        ls.set("VF_csaveflag", 100)
    else:
        ls.set(name, value)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(segments=st.lists(segment, min_size=1, max_size=12), noise=walk)
def test_random_host_sessions_match_seed(seed, segments, noise):
    seed.reset()
    ls = Lockstep(
        Firmware(),
        Follower(ReferenceFirmware()),
        # F1 changes TF_output in save mode 3 only; the C-vs-reference check covers TF_output
        Follower(seed, exclude=seed_oracle.EMULATOR_ONLY | seed_oracle.FIXED_IN_EMULATOR, output=False),
    )
    ls.load(sine_tables())
    ls.set("VI_PTS", 200)
    ls.set("VF_CYCNUM", 2)
    ls.set("Host_Trigger", 1.0)
    rng_seed, step = noise
    total = sum(n for n, _ in segments)
    pos = following_positions(total, rows=200, seed=rng_seed % 1000, noise_counts=step)
    at = 0
    for n, act in segments:
        apply(ls, act)
        ls.run(pos[at : at + n])
        at += n


@settings(max_examples=25, deadline=None)
@given(segments=st.lists(every_law_segment, min_size=1, max_size=12), noise=walk)
def test_random_host_sessions_every_law_c_against_reference(segments, noise):
    """The same sessions over every law of the table, the seed's and the
    emulator's own, C against reference (every scalar and TF_output)."""
    ls = Lockstep(Firmware(), ReferenceFirmware())
    ls.load(sine_tables())
    ls.set("VI_PTS", 200)
    ls.set("VF_CYCNUM", 2)
    ls.set("Host_Trigger", 1.0)
    rng_seed, step = noise
    pos = following_positions(sum(n for n, _ in segments), rows=200, seed=rng_seed % 1000, noise_counts=step)
    at = 0
    for n, act in segments:
        apply(ls, act)
        ls.run(pos[at : at + n])
        at += n


@pytest.mark.slow
def test_hundred_thousand_ticks_c_against_reference():
    """10^5 ticks through every tracking controller, save triggers, cycle
    ends, homing and stops; every scalar compared every tick, TF_output
    every 250 ticks and at the end."""
    ls = Lockstep(Firmware(), ReferenceFirmware(), output_every=250)
    ls.load(sine_tables())
    ls.set("VI_PTS", 2500)
    ls.set("VF_CYCNUM", 40)
    ls.set("Host_Trigger", 1.0)
    laws = [(law.flag, law.save_modes[n % len(law.save_modes)]) for n, law in enumerate(LAWS)]
    plan = (laws + [(7, 0)] + laws)[:10]
    pos = following_positions(100_000, rows=2500, seed=11)
    block = 10_000
    for n, (flag, save_mode) in enumerate(plan):
        ls.set("VF_controlflag", flag)
        ls.set("VF_controlflag1", flag if flag != 7 else 2)
        ls.set("VF_csaveflag1", save_mode)
        ls.set("VF_csaveflag", 100)
        if flag == 7:
            ls.set("VF_q1", 0.3)
        ls.run(pos[n * block : (n + 1) * block])
        if flag == 7:
            ls.set("Host_Trigger", 1.0)
            ls.set("VF_CYCNUM", 40)
    for follower in ls.followers:
        ls.compare_output(follower.fw)
    assert ls.ticks == 100_000
