"""The control laws against the thesis's equations, recomputed in double
from the firmware's own state before and after a tick."""

import math

import numpy as np
import pytest

from nsklab.firmware import Firmware
from tests.firmware.lockstep import C2R, following_positions, sine_tables

TS = 0.002


def tracking(flag, n=800, seed=0, **settings):
    fw = Firmware()
    for name, values in sine_tables().items():
        fw.table(name)[:] = values
    fw["VI_PTS"] = 2500
    fw["VF_CYCNUM"] = 3
    fw["VF_controlflag"] = flag
    fw["Host_Trigger"] = 1.0
    for name, value in settings.items():
        fw[name] = value
    pos = following_positions(n, seed=seed)
    for p1, p2 in pos:
        before = {
            name: fw[name]
            for name in fw.names()
            if not name.startswith("TF_") and name != "User_Data" and name != "ft_data"
        }
        fw.tick(int(p1), int(p2))
        yield before, fw


def close(a, b, rel=2e-5, abs_=1e-6):
    return math.isclose(a, b, rel_tol=rel, abs_tol=abs_)


def test_pd_law_eq_3_1():
    """tau = -(Kp e + Kd edot), e = q - q_d (eq. 3.1 with the seed's sign)."""
    for before, fw in tracking(10, n=300):
        e = C2R * fw["qq1"] - fw["q1d"]
        edot = (e - before["err1"]) / TS
        tau = -(fw["VF_kp1"] * e + fw["VF_kd1"] * edot)
        tau = max(-121.0, min(121.0, tau))
        assert close(fw["tau1"], tau, rel=1e-4, abs_=1e-3)
        assert abs(fw["u1"] - tau * 8.3551) <= 1.0 + 1e-3 * abs(tau * 8.3551)


def test_regressor_eq_3_12_is_M_qddr_plus_C_qdr():
    """Y p = M(q) qdd_r + C(q, qd) qd_r for any p (eq. 3.10-3.12, with the
    sign of the 2*qdd_r1 + qdd_r2 term as Christoffel symbols of M give it)."""
    rng = np.random.default_rng(4)
    for _, fw in tracking(4, n=200):
        q2 = fw["qq2"] * C2R
        c2, s2 = math.cos(q2), math.sin(q2)
        qd = np.array([fw["dq1"], fw["dq2"]])
        qdr = np.array([fw["dq1r"], fw["dq2r"]])
        qddr = np.array([fw["ddq1r"], fw["ddq2r"]])
        p1, p2, p3 = rng.uniform(0.1, 4.0, size=3)
        M = np.array([[p1 + 2 * p3 * c2, p2 + p3 * c2], [p2 + p3 * c2, p2]])  # eq. 4.14
        C = p3 * s2 * np.array([[-qd[1], -(qd[0] + qd[1])], [qd[0], 0.0]])  # eq. 4.13 repaired
        expected = M @ qddr + C @ qdr
        Y = np.array([[fw["Yp11"], fw["Yp12"], fw["Yp13"]], [fw["Yp21"], fw["Yp22"], fw["Yp23"]]])
        got = Y @ np.array([p1, p2, p3])
        scale = np.abs(M @ np.abs(qddr)).max() + np.abs(C).max() * np.abs(qdr).max() + 1.0
        assert np.allclose(got, expected, rtol=1e-5, atol=1e-5 * scale)


def test_reference_velocity_eq_3_5():
    for _, fw in tracking(4, n=100, VF_lamai1=0.5):
        assert close(fw["dq1r"], fw["dq1d"] - (fw["VF_lamap1"] * fw["err1"] + fw["VF_lamai1"] * fw["serr1"]))
        assert close(fw["ev1"], fw["dq1"] - fw["dq1r"])


def test_adaptation_laws_eq_3_31_3_32():
    """p_hat' = -Gamma Y^T e_v; f_hat' = -gamma_f qd_r e_v; g_hat' = -gamma_g sgn(qd_r) e_v."""
    gains = dict(VF_gAmmaf1=2.0, VF_gAmmaf2=1.0, VF_gAmmag1=3.0, VF_gAmmag2=1.5)
    for before, fw in tracking(1, n=400, **gains):
        ev = np.array([fw["ev1"], fw["ev2"]])
        Y = np.array([[fw["Yp11"], fw["Yp12"], fw["Yp13"]], [fw["Yp21"], fw["Yp22"], fw["Yp23"]]])
        gamma = np.array([fw["VF_gAmmap1"], fw["VF_gAmmap2"], fw["VF_gAmmap3"]])
        dp = -gamma * (Y.T @ ev) * TS
        for n, name in enumerate(("VF_p1", "VF_p2", "VF_p3")):
            assert close(fw[name] - before[name], dp[n], rel=1e-3, abs_=1e-6 * (1 + abs(before[name])))
        df1 = -gains["VF_gAmmaf1"] * fw["dq1r"] * ev[0] * TS
        dg1 = -gains["VF_gAmmag1"] * math.copysign(1.0, fw["dq1r"] if fw["dq1r"] > 0 else -1.0) * ev[0] * TS
        assert close(fw["VF_f1"] - before["VF_f1"], df1, rel=1e-3, abs_=1e-6 * (1 + abs(before["VF_f1"])))
        assert close(fw["VF_g1"] - before["VF_g1"], dg1, rel=1e-3, abs_=1e-6 * (1 + abs(before["VF_g1"])))


def test_lugre_observer_eq_3_36_3_37():
    """z0' = qd - Psi z0 - e_v; z1' = qd - Psi (z1 - e_v), Psi = |qd| / g(qd),
    g = Fc + (Fs - Fc) exp(-(qd/vs)^2), by forward Euler at Ts."""
    for before, fw in tracking(2, n=400):
        for joint, fc, fs, vs in ((1, 1.857, 11.0, 0.14), (2, 0.7805, 1.6, 0.096)):
            qd = fw[f"dq{joint}"]
            ev = fw[f"ev{joint}"]
            psi = abs(qd) / (fc + (fs - fc) * math.exp(-((qd / vs) ** 2)))
            assert close(fw[f"varphi{joint}"], psi, rel=1e-5)
            z0 = before[f"VF_z0{joint}"] + (qd - psi * before[f"VF_z0{joint}"] - ev) * TS
            z1 = before[f"VF_z1{joint}"] + (qd - psi * (before[f"VF_z1{joint}"] - ev)) * TS
            assert close(fw[f"VF_z0{joint}"], z0, rel=1e-4, abs_=1e-7)
            assert close(fw[f"VF_z1{joint}"], z1, rel=1e-4, abs_=1e-7)


def test_acd_torque_eq_3_35():
    """tau = Y p_hat - Lv e_v + beta3 qd + beta0 z0 - Psi beta1 z1, clamped."""
    for _, fw in tracking(2, n=300):
        y = fw["Yp11"] * fw["VF_p1"] + fw["Yp12"] * fw["VF_p2"] + fw["Yp13"] * fw["VF_p3"]
        tau = (
            y - fw["VF_Fv1"] * fw["ev1"] + fw["VF_beta31"] * fw["dq1"] + fw["VF_beta01"] * fw["VF_z01"]
            - fw["varphi1"] * fw["VF_beta11"] * fw["VF_z11"]
        )  # fmt: skip
        tau = max(-121.0, min(121.0, tau))
        assert close(fw["tau1"], tau, rel=1e-4, abs_=1e-3)


@pytest.mark.parametrize("flag", [3, 8])
def test_computed_torque_uses_nominal_parameters(flag):
    for _, fw in tracking(flag, n=200):
        tau2 = fw["Yp22"] * fw["p2"] + fw["Yp23"] * fw["p3"] - fw["VF_Fv2"] * fw["ev2"]
        if flag == 8:
            tau2 += fw["VF_beta32"] * fw["dq2"] + fw["VF_beta02"] * fw["VF_z02"]
            tau2 -= fw["varphi2"] * fw["VF_beta12"] * fw["VF_z12"]
        assert close(fw["tau2"], max(-19.0, min(19.0, tau2)), rel=1e-4, abs_=1e-3)
        assert fw["VF_p1"] == np.float32(1.7)  # not adapted
