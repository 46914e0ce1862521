"""The batch plant: every instance gives the bits of its own NSKArm."""

import dataclasses
import math

import numpy as np
import pytest

from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, MODELS, ArmParameters, NSKArm
from nsklab.plant.batch import ArmBatch


def arms_of(kinds):
    out = []
    for n, (friction, substeps) in enumerate(kinds):
        scale = 0.6 + 0.2 * n
        lugre = (dataclasses.replace(LUGRE_LINK1, fs=LUGRE_LINK1.fs * scale, beta0=LUGRE_LINK1.beta0 / scale),
                 dataclasses.replace(LUGRE_LINK2, fc=LUGRE_LINK2.fc * min(scale, 2.0)))  # fmt: skip
        arm = NSKArm(friction=friction, substeps=substeps, arm=ArmParameters(p1=3.0 + 0.1 * n), lugre=lugre)
        arm.reset(q=(0.1 * n, -0.05 * n))
        out.append(arm)
    return out


@pytest.mark.parametrize("substeps", [1, 3])
def test_every_instance_is_bit_equal_to_its_own_arm(substeps):
    kinds = [(m, substeps) for m in MODELS] + [("lugre", substeps)] * 3
    batch_arms, singles = arms_of(kinds), arms_of(kinds)
    batch_arms[2].schedule_payload(4.0, at=0.3)
    singles[2].schedule_payload(4.0, at=0.3)
    batch = ArmBatch(batch_arms)
    assert batch.fast.sum() == 3 + 3  # none, dahl, lugre and the three extra lugre go through C
    rng = np.random.default_rng(3)
    for _ in range(400):
        u = np.column_stack([rng.integers(-2300, 2300, len(kinds)), rng.integers(-2300, 2300, len(kinds)) // 8])
        counts = batch.counts()
        assert counts.tolist() == [list(a.counts()) for a in singles]
        batch.step(u)
        for j, a in enumerate(singles):
            a.step(int(u[j, 0]), int(u[j, 1]))
    batch.sync()
    for b, s in zip(batch_arms, singles):
        assert (b._q1, b._q2, b._v1, b._v2) == (s._q1, s._q2, s._v1, s._v2), b.friction_name
        assert b.friction[0].state == s.friction[0].state and b.saturations == s.saturations
        assert b.payload == s.payload
    assert np.array_equal(batch.saturations, [s.saturations for s in singles]) and not batch.broken.any()


def test_static_friction_and_velocity_mode_arms_take_the_scalar_path():
    arms = [NSKArm(friction="stribeck"), NSKArm(mode="velocity"), NSKArm()]
    batch = ArmBatch(arms)
    assert batch.fast.tolist() == [False, False, True]
    twin = NSKArm(friction="stribeck")
    for _ in range(50):
        assert tuple(batch.counts()[0]) == twin.counts()
        batch.step(np.array([[300, 20], [300, 20], [300, 20]]))
        twin.step(300, 20)


@pytest.mark.parametrize("substeps", [1, 2])
def test_the_c_steps_kept_invariants_give_the_scalars_bits(substeps):
    """The C step computes LuGre's Fs - Fc and 1/ws^2 once and cos, sin of q2
    once for each q2 (a tick's end is the next tick's start): over moves, holds
    at rest (the ETD coefficients' series branch), a friction scale and a
    payload change, every instance stays its NSKArm to the bit."""
    kinds = [("lugre", substeps), ("dahl", substeps), ("none", substeps), ("lugre", substeps)]
    batch_arms, singles = arms_of(kinds), arms_of(kinds)
    batch = ArmBatch(batch_arms)
    assert batch.fast.all()
    rng = np.random.default_rng(11)
    for tick in range(1500):
        if tick == 400:
            batch.scale_friction(0, 1.7)
            singles[0].scale_friction(1.7)
        if tick == 700:
            batch.set_payload(3, 2.5)
            singles[3].set_payload(2.5)
        held = (tick // 150) % 2 == 1  # every other 0.3 s no torque: the arms come to rest
        u = np.zeros((len(kinds), 2), dtype=np.int64) if held else rng.integers(-900, 900, (len(kinds), 2))
        batch.step(u)
        for j, a in enumerate(singles):
            a.step(int(u[j, 0]), int(u[j, 1]))
        if tick % 100 == 0:
            assert batch.counts().tolist() == [list(a.counts()) for a in singles]
    batch.sync()
    for b, s in zip(batch_arms, singles):
        assert (b._q1, b._q2, b._v1, b._v2) == (s._q1, s._q2, s._v1, s._v2), b.friction_name
        assert b.friction[0].state == s.friction[0].state and b.friction[1].state == s.friction[1].state


def test_lugres_stribeck_curve_has_pythons_pow_bits():
    """rate1's (v / ws) ** 2 is libm's pow() in Python; C's pow(x, 2.0) must
    not be folded into x * x, which rounds otherwise for about 0.2 % of the
    velocities (this state is one: it diverged by an ulp in a shell session)."""
    state = (0.7917350275704704, 0.7922698797827616, 0.10235417986041336, 0.12875183060873946,
             0.0017745686355521019, 0.001051984384991075)  # fmt: skip
    rng = np.random.default_rng(5)
    states = [state] + [(*rng.uniform(-1, 1, 2), *rng.uniform(-2, 2, 2), *rng.uniform(-2e-3, 2e-3, 2))
                        for _ in range(1500)]  # fmt: skip

    def arm_at(s):
        arm = NSKArm()
        arm._q1, arm._q2, arm._v1, arm._v2 = s[:4]
        arm.friction[0].z, arm.friction[1].z = s[4:]
        return arm

    singles, batch_arms = [arm_at(s) for s in states], [arm_at(s) for s in states]
    u = np.column_stack([rng.integers(-300, 300, len(states)), rng.integers(-60, 60, len(states))])
    u[0] = 17, -9
    batch = ArmBatch(batch_arms)
    batch.step(u)
    batch.sync()
    for j, (a, b) in enumerate(zip(singles, batch_arms)):
        a.step(int(u[j, 0]), int(u[j, 1]))
        assert (a._q1, a._q2, a._v1, a._v2, a.friction[0].z, a.friction[1].z) == (
            b._q1, b._q2, b._v1, b._v2, b.friction[0].z, b.friction[1].z), j  # fmt: skip


def test_the_batch_counts_in_c_are_each_arms_counts_at_the_registers_edges():
    """ArmBatch.counts() takes the counts in C when every arm steps there: the
    same round half to even, NaN 0 and saturation at the 32-bit register's ends."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    c2r = NSKArm().drive.c2r
    edges = [0.5, 1.5, 2.5, -0.5, -2.5, 2147483646.5, 2147483647.0, 2147483647.5, -2147483648.0,
             -2147483648.5, -2147483649.0, 1e300, -1e300, math.inf, -math.inf, math.nan]  # fmt: skip

    def check(counts_each):
        arms = [NSKArm() for _ in counts_each]
        for arm, x in zip(arms, counts_each):
            arm._q1, arm._q2 = x * c2r, -x * c2r
        batch = ArmBatch(arms)
        assert batch.fast.all()
        assert batch.counts().tolist() == [list(a.counts()) for a in arms]

    check(edges)

    @settings(max_examples=60, deadline=None)
    @given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=8))
    def any_values(values):
        check(values)

    any_values()
