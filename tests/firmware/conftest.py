import pytest

from nsklab.firmware import Firmware
from nsklab.firmware.reference import ReferenceFirmware
from tests.firmware import seed_oracle
from tests.firmware.lockstep import Follower, Lockstep


@pytest.fixture(scope="session")
def seed_session(tmp_path_factory):
    return seed_oracle.SeedFirmware(*seed_oracle.build(str(tmp_path_factory.mktemp("seed"))))


@pytest.fixture
def seed(seed_session):
    """The seed's own servo.c (one per process), reset to its load-time state."""
    seed_session.reset()
    return seed_session


@pytest.fixture
def trio(seed):
    """C firmware, Python reference and the seed's servo.c in lockstep."""
    return Lockstep(
        Firmware(),
        ReferenceFirmware(),
        Follower(seed, exclude=seed_oracle.EMULATOR_ONLY | seed_oracle.FIXED_IN_EMULATOR),
    )


@pytest.fixture
def pair():
    """C firmware and Python reference in lockstep (every variable compared)."""
    return Lockstep(Firmware(), ReferenceFirmware())
