"""The plant's integrator against solve_ivp, and the physics it must keep."""

import numpy as np
import pytest

from nsklab.plant import NSKArm
from nsklab.plant.reference import simulate, varied_torques


@pytest.fixture(scope="module")
def torques():
    return varied_torques(1000)


@pytest.mark.slow
@pytest.mark.parametrize("friction, substeps", [("none", 4), ("lugre", 4), ("dahl", 16)])
def test_within_a_fortieth_of_a_count_of_solve_ivp(torques, friction, substeps):
    """2 s of a varied torque sequence: |q - q_ref| < 1e-6 rad.  (Dahl, with
    no bristle damping, rings at every reversal and needs finer steps.)"""
    reference = simulate(torques, friction)
    arm = NSKArm(friction=friction, substeps=substeps)
    for u1, u2 in torques:
        arm.step(int(u1), int(u2))
    assert np.abs(arm.q - reference[:2]).max() < 1e-6
    assert np.abs(arm.qd - reference[2:4]).max() < 1e-4


@pytest.mark.slow
def test_default_setting_within_a_quarter_of_a_count(torques):
    reference = simulate(torques, "lugre")
    arm = NSKArm()
    for u1, u2 in torques:
        arm.step(int(u1), int(u2))
    assert np.abs(arm.q - reference[:2]).max() < 0.00004091 / 4


@pytest.mark.slow
def test_more_substeps_converge(torques):
    short = torques[:300]
    reference = simulate(short, "lugre")
    errors = []
    for n in (1, 2, 4):
        arm = NSKArm(substeps=n)
        for u1, u2 in short:
            arm.step(int(u1), int(u2))
        errors.append(np.abs(arm.q - reference[:2]).max())
    assert errors[2] < errors[0]


def test_energy_conserved_without_friction_and_torque():
    arm = NSKArm(friction="none")
    arm.reset(q=(0.3, 1.0), qd=(2.0, -3.0))
    e0 = arm.kinetic_energy()
    for _ in range(1000):
        arm.step(0, 0)
    assert abs(arm.kinetic_energy() - e0) / e0 < 1e-9
    assert np.abs(arm.qd).max() > 0.5  # it kept moving


def test_friction_dissipates():
    arm = NSKArm(friction="lugre")
    arm.reset(qd=(1.0, 1.0))
    e0 = arm.kinetic_energy()
    energies = []
    for _ in range(500):
        arm.step(0, 0)
        energies.append(arm.kinetic_energy())
    assert energies[-1] < 0.3 * e0
    assert all(b <= a * (1 + 1e-9) for a, b in zip(energies[::10], energies[10::10]))
