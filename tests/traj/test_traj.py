"""Trajectories and traj.tra: against the seed's own Download_sin() compiled
from the listing, C's printf/strtof, kinematics and finite differences."""

import ctypes
import os
import subprocess

import numpy as np
import pytest

from nsklab import traj
from nsklab.firmware import Firmware
from nsklab.traj import LabFileError, TrajectoryError
from nsklab.traj.cformat import g, parse_float32
from nsklab.traj.generators import circle_phase_coefficients
from nsklab.traj.kinematics import L1, L2, forward

SEED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "seed")
libc = ctypes.CDLL(None)
libc.strtof.restype = ctypes.c_float
libc.strtof.argtypes = [ctypes.c_char_p, ctypes.c_void_p]


@pytest.fixture(scope="module")
def download_sin(tmp_path_factory):
    exe = str(tmp_path_factory.mktemp("dsin") / "download_sin")
    subprocess.run(["gcc", "-O2", "-ffp-contract=off", "-w", os.path.join(SEED, "download_sin.c"), "-o", exe, "-lm"],
                   check=True)  # fmt: skip

    def run(*args):
        out = subprocess.run([exe, *map(str, args)], check=True, capture_output=True, text=True)
        return out.stdout, int(out.stderr)

    return run


@pytest.mark.parametrize("args", [(0.8, 0.2, 0.8, 0.2), (0.6, 0.5, 0.3, 0.35), (-1.2, 0.75, 0.05, 1.3)])
def test_sine_file_is_byte_for_byte_the_seeds(download_sin, args):
    text, n_points = download_sin(*args)
    t = traj.sine(*args)
    assert t.points == n_points
    assert traj.tra_text(t) == text


def test_thesis_sine_has_2499_points():
    """0.2f is 0.20000000298...: (int)(1.0/(0.2f*0.002)) = 2499, not 2500."""
    t = traj.sine(0.8, 0.2, 0.8, 0.2)
    assert t.points == 2499
    lines = traj.tra_text(t).splitlines(keepends=True)
    assert len(lines) == 2501 and lines[2498] == lines[2499] == lines[2500]
    assert lines[0] == "0 0 1.00531 1.00531 -0 -0 \n"


CORNERS = [0.0, -0.0, 1e-5, 1.5e-5, 0.0001, 0.00012345678, 123456.0, 1234567.0, 999999.5, 1e100, -1e-300,
           float("inf"), float("-inf"), 2.5, 0.1 + 0.2, 100000.0, 1e-4999 if False else 5e-324, 3.4028235e38,
           float(np.float32(0.1)), -7.0, 0.5e-4]  # fmt: skip


@pytest.mark.parametrize("x", CORNERS)
def test_percent_g_is_cs(x):
    buf = ctypes.create_string_buffer(64)
    libc.snprintf(buf, 64, b"%g", ctypes.c_double(x))
    assert g(x) == buf.value.decode()


def test_parse_float32_is_strtof():
    rng = np.random.default_rng(5)
    texts = [g(v) for v in rng.normal(0, 10, 3000) * 10.0 ** rng.integers(-8, 8, 3000)]
    # decimals that sit exactly on float32 midpoints once rounded to double
    for base in (1.0, 3.0, 1e-3, 7e5):
        f = np.float32(base)
        mid = (float(f) + float(np.nextafter(f, np.float32(2 * base)))) / 2
        texts += [repr(mid), f"{mid:.17g}", f"{mid:.9g}"]
    texts += ["16777217", "0.1", "-0", "1e-45", "3.4028235e38"]
    expected = np.array([libc.strtof(t.encode(), None) for t in texts], dtype=np.float32)
    assert np.array_equal(parse_float32(texts).view(np.uint32), expected.view(np.uint32))


def test_generator_and_file_give_the_firmware_the_same_bits(tmp_path):
    t = traj.sine(0.8, 0.2, 0.8, 0.2)
    path = tmp_path / "traj.tra"
    traj.write_tra(path, t)
    from_file, from_generator = Firmware(), Firmware()
    n = traj.load_rows(from_file, traj.read_tra(path))
    traj.load_rows(from_generator, traj.as_loaded(t))
    assert n == 2501
    assert from_file.snapshot() == from_generator.snapshot()
    assert from_file.table("TF_q1")[2502] == from_file.table("TF_q1")[2498]  # padded with the last row


def test_circle_start_and_closure():
    t = traj.circle()
    x, y = forward(t.q[:, 0], t.q[:, 1])
    assert (x[0], y[0]) == pytest.approx((0.58, 0.0), abs=1e-12)
    assert t.points == 2000 and t.t[-1] == pytest.approx(4.0 - 0.002)
    a = circle_phase_coefficients(4.0)
    tf_powers = 4.0 ** np.arange(8)
    assert tf_powers @ a == pytest.approx(2 * np.pi)  # phi(tf) = 2 pi: back at the start
    assert np.allclose(t.qd[0], 0.0) and np.allclose(t.qdd[0], 0.0)
    assert np.hypot(x[-1] - 0.58, y[-1]) < 1e-6  # the last sample is within a hair of closing
    assert np.abs(np.hypot(x - 0.48, y) - 0.1).max() < 1e-9  # IK against FK (eq. 4.1)


def test_phase_polynomial_is_the_closed_form():
    tf = 3.0
    a = circle_phase_coefficients(tf)
    s = np.linspace(0, 1, 7)
    closed = 2 * np.pi * (35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7)
    assert np.allclose(np.vander(s * tf, 8, increasing=True) @ a, closed, atol=1e-12)


@pytest.mark.parametrize("elbow", ["up", "down"])
def test_circle_derivatives_match_finite_differences(elbow):
    t = traj.circle(r=0.12, xc=0.4, yc=0.1, tf=4.0, elbow=elbow)
    h = 0.002
    fd_qd = (t.q[2:] - t.q[:-2]) / (2 * h)
    fd_qdd = (t.qd[2:] - t.qd[:-2]) / (2 * h)
    assert np.abs(fd_qd - t.qd[1:-1]).max() < 1e-4
    assert np.abs(fd_qdd - t.qdd[1:-1]).max() < 1e-3
    assert (t.q[:, 1] > 0).all() == (elbow == "down")
    x, y = forward(t.q[:, 0], t.q[:, 1], L1, L2)
    assert np.abs(np.hypot(x - 0.4, y - 0.1) - 0.12).max() < 1e-9


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: traj.sine(0.8, 0.0, 0.8, 0.2), "freq1 must be a positive"),
        (lambda: traj.sine(0.8, 0.2, 0.8, -1), "freq2 must be a positive"),
        (lambda: traj.sine(0.8, 0.1, 0.8, 0.2), "needs 4999 rows"),
        (lambda: traj.sine(float("nan"), 0.2, 0.8, 0.2), "amp1"),
        (lambda: traj.circle(r=0.0), "radius"),
        (lambda: traj.circle(tf=-4), "duration"),
        (lambda: traj.circle(tf=6.0), "needs 3000 rows"),
        (lambda: traj.circle(r=0.2, xc=0.5), r"leaves the workspace at t = \d+\.\d+ s, point \("),
        (lambda: traj.circle(r=0.0095, xc=0.6), r"near a singularity at t = "),
        (lambda: traj.circle(elbow="sideways"), "elbow"),
    ],
)
def test_bad_trajectories_are_refused(make, message):
    with pytest.raises(TrajectoryError if "elbow" not in message else ValueError, match=message):
        make()


@pytest.mark.parametrize(
    "text, message",
    [
        ("1 2 3 4 5\n", r"traj.tra:1: 5 columns, need 6"),
        ("1 2 3 4 5 6\n1 2 x 4 5 6\n", r"traj.tra:2: 'x' is not a number"),
        ("1 2 3 4 5 nan\n", r"traj.tra:1: nan is not a finite"),
        ("1 2 3 4 5 inf\n", r"traj.tra:1: inf is not a finite"),
        ("1 2 3 4 5 6\n" * 2502, r"traj.tra:2502: more than 2501 rows"),
        ("\n\n", r"traj.tra: no rows"),
    ],
)
def test_bad_tra_files(text, message):
    with pytest.raises(LabFileError, match=message):
        traj.parse_tra(text)


def test_missing_tra_file(tmp_path):
    with pytest.raises(LabFileError, match="no such file"):
        traj.read_tra(tmp_path / "nope.tra")


def test_short_file_loads_and_pads():
    rows = traj.parse_tra("0.1 0.2 0 0 0 0\n0.3 0.4 0 0 0 0 \n")
    fw = Firmware()
    assert traj.load_rows(fw, rows) == 2
    assert fw.table("TF_q2")[1] == np.float32(0.4) and fw.table("TF_q2")[2502] == np.float32(0.4)


def test_write_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "traj.tra"
    path.write_text("old\n")

    def broken(*args):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError, match="disk full"):
        traj.write_tra(path, traj.sine())
    assert path.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["traj.tra"]
