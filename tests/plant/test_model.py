"""Dynamics, friction models, drives, resolvers, payload and bad input."""

import math

import numpy as np
import pytest

from nsklab.plant import LUGRE_LINK1, MODELS, ArmParameters, DriveParameters, LuGreParameters, NSKArm, PlantError
from nsklab.plant import friction as fm
from nsklab.plant.arm import coriolis_matrix, mass_matrix


def test_mdot_minus_2c_is_skew_symmetric():
    """x^T (Mdot - 2C) x = 0 (eq. 2.3) for any q, qd, x."""
    p = ArmParameters()
    rng = np.random.default_rng(0)
    for _ in range(200):
        q2, qd1, qd2 = rng.uniform(-3, 3, size=3)
        h = 1e-6
        mdot = (mass_matrix(p, q2 + h * qd2) - mass_matrix(p, q2 - h * qd2)) / (2 * h)
        S = mdot - 2 * coriolis_matrix(p, q2, (qd1, qd2))
        assert np.allclose(S, -S.T, atol=1e-6)


def test_coriolis_matches_christoffel_symbols():
    p = ArmParameters()
    q2, qd = 0.7, np.array([1.3, -0.4])
    h = 1e-6
    dM = (mass_matrix(p, q2 + h) - mass_matrix(p, q2 - h)) / (2 * h)  # dM/dq2
    # c_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_kj/dq_i) qd_k, only q2 matters
    dMk = [np.zeros((2, 2)), dM]
    C = np.zeros((2, 2))
    for i in range(2):
        for j in range(2):
            C[i, j] = sum(0.5 * (dMk[k][i, j] + dMk[j][i, k] - dMk[i][k, j]) * qd[k] for k in range(2))
    assert np.allclose(C, coriolis_matrix(p, q2, qd), atol=1e-6)


def test_payload_changes_parameters_like_the_matlab():
    p = ArmParameters()
    m = 2.5
    q = p.with_payload(m)
    assert q.p1 == pytest.approx(p.p1 + m * (p.l1**2 + p.l2**2))
    assert q.p2 == pytest.approx(p.p2 + m * p.l2**2)
    assert q.p3 == pytest.approx(p.p3 + m * p.l1 * p.l2)


def test_payload_stepped_in_at_two_seconds():
    arm = NSKArm()
    arm.schedule_payload(5.0, at=2.0)
    for _ in range(999):
        arm.step(100, 10)
    assert arm.payload == 0.0
    arm.step(100, 10)  # the tick that starts at t = 1.998 s
    assert arm.t == pytest.approx(2.0) and arm.payload == 0.0
    arm.step(100, 10)  # starts at t = 2.0 s: the payload is on
    assert arm.payload == 5.0 and arm.params.p1 > 3.4


def test_heavier_arm_accelerates_less():
    light, heavy = NSKArm(friction="none"), NSKArm(friction="none", payload=10.0)
    for arm in (light, heavy):
        for _ in range(50):
            arm.step(500, 0)
    assert abs(heavy.q[0]) < abs(light.q[0])


@pytest.mark.parametrize("name", MODELS)
def test_every_model_runs_and_dissipates(name):
    arm = NSKArm(friction=name)
    arm.reset(qd=(0.5, -0.5))
    for _ in range(200):
        arm.step(0, 0)
    assert arm.kinetic_energy() < 0.5 * (4.0 * 0.25 + 0.4 * 0.25)
    assert np.isfinite(arm.q).all()


def test_static_formulas():
    p = LUGRE_LINK1
    assert fm.Coulomb(2.0).force(-0.3) == -2.0
    assert fm.Viscous(2.0, 3.0).force(0.5) == 3.5
    s = fm.Stribeck(p.fc, p.beta2, p.fs, p.ws)
    assert s.force(1e-9) == pytest.approx(p.fs, rel=1e-6)  # stiction level at rest
    assert s.force(5.0) == pytest.approx(p.fc + p.beta2 * 5.0, rel=1e-6)
    assert fm.Stiction(p.fc, p.beta2, p.fs).breakaway == p.fs


def _lugre_steady(v, p=LUGRE_LINK1):
    return p.fc + (p.fs - p.fc) * math.exp(-((v / p.ws) ** 2)) + p.beta2 * v


@pytest.mark.parametrize(
    "model, steady",
    [
        (fm.LuGre(LUGRE_LINK1), _lugre_steady),
        (fm.Dahl(1.857, 3410.0), lambda v: 1.857),
        (fm.BlimanSorine(11.0, 9.143, 0.5, (22.0 - 9.143) / 3410.0), lambda v: 11.0 - 9.143),
    ],
)
def test_dynamic_models_reach_their_steady_state(model, steady):
    """Sliding at constant v, the state settles where f = steady(v) (eq. 2.19)."""
    v = 0.6
    x = model.state
    for _ in range(100000):  # explicit Euler at 1 us over 0.1 s: ten space constants
        dx, _ = model.derivative(v, x, 0.0)
        x = tuple(a + 1e-6 * b for a, b in zip(x, dx))
    model.set_state(x)
    force = model.force(v)
    assert force == pytest.approx(steady(v), rel=1e-3)


def test_stiction_holds_below_breakaway_and_slips_above():
    for name in ("stiction", "stribeck", "coulomb"):
        arm = NSKArm(friction=name)
        below = 0.9 * (LUGRE_LINK1.fs if name != "coulomb" else LUGRE_LINK1.fc)
        for _ in range(100):
            arm.step(int(below * 8.3551), 0)
        assert arm.q[0] == 0.0 and arm.qd[0] == 0.0, name
        arm2 = NSKArm(friction=name)
        above = 1.2 * LUGRE_LINK1.fs
        for _ in range(100):
            arm2.step(int(above * 8.3551), 0)
        assert arm2.q[0] > 0.0, name


def test_lugre_presliding_below_stiction():
    """Below Fs the LuGre joint only deflects its bristles (micro-radians);
    well above, it slides."""
    arm = NSKArm()
    for _ in range(500):
        arm.step(int(0.8 * 11.0 * 8.3551), 0)
    assert 0 < arm.q[0] < 1e-2
    arm2 = NSKArm()
    for _ in range(500):
        arm2.step(int(2.0 * 11.0 * 8.3551), 0)
    assert arm2.q[0] > 0.1


def test_torque_mode_scaling_and_limits():
    arm = NSKArm(friction="none")
    arm.step(836, -518)
    assert arm.tau == pytest.approx((836 / 8.3551, -518 / 51.75))
    arm.step(2047, 2047)
    assert arm.tau == (245.0, 2047 / 51.75)  # motor 1's limit; the D/A's for motor 2
    assert arm.saturations == 0
    arm.step(5000, -9000)
    assert arm.saturations == 2 and arm.tau == (245.0, -2048 / 51.75)


def test_velocity_mode_follows_the_command():
    arm = NSKArm(mode="velocity")
    volts = 2.0
    for _ in range(1000):
        arm.step(int(volts * 204.8), 0)
    assert arm.qd[0] == pytest.approx(volts * 0.3, rel=0.02)


@pytest.mark.parametrize(
    "bad, error", [(1.5, TypeError), ("3", TypeError), (float("nan"), ValueError), (True, TypeError)]
)
def test_dac_values_must_be_integers(bad, error):
    arm = NSKArm()
    with pytest.raises(error, match="u1"):
        arm.step(bad, 0)


def test_numpy_integers_are_accepted():
    arm = NSKArm()
    arm.step(np.int32(100), np.int64(-5))
    assert arm.ticks == 1


def test_resolver_counts():
    arm = NSKArm(friction="none")
    arm.reset(q=(0.1, -0.2))
    assert arm.counts() == (round(0.1 / 0.00004091), round(-0.2 / 0.00004091))
    assert all(isinstance(c, int) for c in arm.counts())
    assert arm.counts() == arm.counts()  # ideal: resolver noise is the tick's sensor stage, its one model


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: NSKArm(arm=ArmParameters(p1=-1.0)), "p1"),
        (lambda: NSKArm(arm=ArmParameters(p1=0.5, p2=0.4, p3=0.3)), "positive definite"),
        (lambda: NSKArm(drive=DriveParameters(t2c_1=0.0)), "t2c_1"),
        (lambda: NSKArm(friction="sticky"), "sticky"),
        (lambda: NSKArm(mode="current"), "mode"),
        (lambda: NSKArm(substeps=0), "substeps"),
        (lambda: NSKArm(payload=-2.0), "payload"),
    ],
)
def test_bad_parameters_are_refused_by_name(make, name):
    with pytest.raises(ValueError, match=name):
        make()


def test_stiction_below_coulomb_is_refused():
    with pytest.raises(ValueError, match="fs"):
        LuGreParameters(fc=2.0, fs=1.0, ws=0.1, beta0=100.0, beta1=1.0, beta2=0.1)


def test_non_finite_state_raises():
    arm = NSKArm(friction="none")
    arm.reset(q=(0.0, 1.0), qd=(1e200, 0.0))
    with pytest.raises(PlantError, match="non-finite"):
        arm.step(0, 0)


@pytest.mark.parametrize("friction", ["none", "dahl", "lugre"])
@pytest.mark.parametrize("substeps", [1, 3])
def test_fast_path_is_bit_equal_to_the_general_integrator(friction, substeps):
    """The scalar ETDRK4 is kept only because it gives the general one's bits."""
    rng = np.random.default_rng(7)
    u = rng.integers(-900, 900, size=(600, 2))
    fast, general = NSKArm(friction=friction, substeps=substeps), NSKArm(friction=friction, substeps=substeps)
    general._fast = False
    for a, b in u:
        fast.step(int(a), int(b // 6))
        general.step(int(a), int(b // 6))
        s, g = fast.state, general.state
        assert (s.q, s.qd, s.friction) == (g.q, g.qd, g.friction)
    assert np.any(fast.qd != 0.0)


@pytest.mark.parametrize("friction", MODELS)
def test_state_snapshot_restores_the_future(friction):
    """set_state(state) makes the arm repeat its future bit for bit (friction
    state, payload schedule and noise generator included)."""
    arm = NSKArm(friction=friction)
    arm.schedule_payload(4.0, at=0.05)
    rng = np.random.default_rng(2)
    u = rng.integers(-700, 700, size=(80, 2))
    for a, b in u[:20]:
        arm.step(int(a), int(b // 6))
    snap = arm.state

    def future():
        out = []
        for a, b in u[20:]:
            arm.step(int(a), int(b // 6))
            out.append((*arm.q, *arm.qd, *arm.counts(), arm.payload))
        return out

    first = future()
    arm.set_state(snap)
    assert future() == first
