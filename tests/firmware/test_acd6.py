"""ACD6 (flag 5): its update laws (README eq. A6.2-A6.11) recomputed in
double from the firmware's state before and after each tick, the torque of
eq. A6.1, the zero start, and the projection that keeps every estimate in
its box whatever the gains."""

import math

import numpy as np
import pytest

from nsklab.firmware import Firmware
from nsklab.firmware.reference import ACD6_BOXES, ACD6_P_BOXES
from tests.firmware.lockstep import following_positions, sine_tables

TS = 0.002
NAMES = {"b0": "VF_b0hat", "b1": "VF_b1hat", "b2": "VF_b2hat", "fc": "VF_Fchat", "fs": "VF_Fshat", "ws": "VF_wshat"}
GAINS = {"b0": "VF_gb0", "b1": "VF_gb1", "b2": "VF_gb2", "fc": "VF_gFc", "fs": "VF_gFs", "ws": "VF_gws"}


def acd6(n=600, seed=0, noise=3.0, **settings):
    fw = Firmware()
    for name, values in sine_tables().items():
        fw.table(name)[:] = values
    fw["VI_PTS"] = 2500
    fw["VF_CYCNUM"] = 3
    fw["VF_controlflag"] = 5
    fw["Host_Trigger"] = 1.0
    for name, value in settings.items():
        fw[name] = value
    for p1, p2 in following_positions(n, seed=seed, noise_counts=noise):
        before = {name: fw[name] for name in fw.names() if fw.variable(name).count == 1}
        fw.tick(int(p1), int(p2))
        yield before, fw


def test_starts_from_zero_friction():
    fw = Firmware()
    for link in (1, 2):
        for key in ("b0", "b1", "b2", "fc", "fs"):
            assert fw[f"{NAMES[key]}{link}"] == 0.0
        assert fw[f"VF_wshat{link}"] == np.float32(0.5) and fw[f"VF_what{link}"] == 0.0
    fw["VF_Fchat1"] = 3.0
    fw["VF_controlflag"] = 99
    fw.tick(0, 0)
    assert fw["VF_Fchat1"] == 0.0


def expected(before, fw, link):
    """The law in double from the state before the tick (eq. A6.2-A6.11)."""
    v, ev = fw[f"dq{link}"], fw[f"ev{link}"]
    th = {key: before[f"{NAMES[key]}{link}"] for key in NAMES}
    gain = {key: before[f"{GAINS[key]}{link}"] for key in GAINS}
    sv = math.copysign(1.0, v) if v != 0 else 0.0
    E = math.exp(-((v / th["ws"]) ** 2))
    g = th["fc"] + (th["fs"] - th["fc"]) * E
    gm = max(g, 0.01)
    wss = g * sv
    a = th["b0"] * abs(v) / gm
    decay = math.exp(-a * TS)
    w0 = before[f"VF_what{link}"]
    w = w0 + (wss - w0) * (1 - decay)
    zdot = v - abs(v) * w / gm
    phi = {"b0": (wss - w0) * decay * TS * abs(v) / gm, "b1": zdot, "b2": v, "fc": (1 - E) * sv, "fs": E * sv,
           "ws": (th["fs"] - th["fc"]) * E * 2 * v * v / th["ws"] ** 3 * sv}  # fmt: skip
    box = ACD6_BOXES[link - 1]
    new = {key: min(max(th[key] - gain[key] * phi[key] * ev * TS, box[key][0]), box[key][1]) for key in NAMES}
    return w, new, new["b1"] * zdot + new["b2"] * v + w


@pytest.mark.parametrize("link", [1, 2])
def test_update_laws_and_observer_eq_a6(link):
    moved = set()
    for before, fw in acd6(n=800, seed=link):
        w, new, fhat = expected(before, fw, link)
        assert math.isclose(fw[f"VF_what{link}"], w, rel_tol=1e-4, abs_tol=1e-5)
        for key, value in new.items():
            got = fw[f"{NAMES[key]}{link}"]
            assert math.isclose(got, value, rel_tol=1e-4, abs_tol=1e-5 * (1 + abs(value))), key
            moved |= {key} if got != before[f"{NAMES[key]}{link}"] else set()
        assert math.isclose(fw[f"VF_fhat{link}"], fhat, rel_tol=1e-3, abs_tol=1e-4)
    assert moved == set(NAMES)  # all six are estimated on line


def test_torque_eq_a6_1():
    """tau = Y p_hat - Kv s + F_hat, clamped; p_hat projected into its box."""
    for _, fw in acd6(n=300):
        y = fw["Yp11"] * fw["VF_p1"] + fw["Yp12"] * fw["VF_p2"] + fw["Yp13"] * fw["VF_p3"]
        tau1 = max(-121.0, min(121.0, y - fw["VF_Fv1"] * fw["ev1"] + fw["VF_fhat1"]))
        assert math.isclose(fw["tau1"], tau1, rel_tol=1e-4, abs_tol=1e-3)
        tau2 = fw["Yp22"] * fw["VF_p2"] + fw["Yp23"] * fw["VF_p3"] - fw["VF_Fv2"] * fw["ev2"] + fw["VF_fhat2"]
        assert math.isclose(fw["tau2"], max(-19.0, min(19.0, tau2)), rel_tol=1e-4, abs_tol=1e-3)


def test_projection_keeps_every_estimate_in_its_box():
    """Gains a million times too large and a noisy arm: every estimate hits
    its bounds and never leaves the box (p_hat too)."""
    gains = {f"{GAINS[key]}{link}": 1e12 for key in GAINS for link in (1, 2)}
    gains |= {"VF_gAmmap1": 1e9, "VF_gAmmap2": 1e9, "VF_gAmmap3": 1e9}
    at_bound = set()
    for _, fw in acd6(n=1500, noise=80.0, **gains):
        for link in (1, 2):
            for key, (lo, hi) in ACD6_BOXES[link - 1].items():
                value = np.float32(fw[f"{NAMES[key]}{link}"])
                assert lo <= value <= hi, (key, link, value)
                at_bound |= {(key, link, "lo" if value == lo else "hi")} if value in (lo, hi) else set()
        for n, (lo, hi) in enumerate(ACD6_P_BOXES):
            assert lo <= np.float32(fw[f"VF_p{n + 1}"]) <= hi
        assert fw.faults == 0
    assert {(key, link) for key, link, _ in at_bound} == {(key, link) for key in NAMES for link in (1, 2)}
