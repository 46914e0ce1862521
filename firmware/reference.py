"""The seed's servo.c in pure Python + numpy: the reference the C is checked
against, bit for bit.

Written from the thesis listing (Appendix A.1), independently of the C: it
has its own variable layout (below) and neither reads the C's table nor calls
the C.  Every seed ``float`` is a ``numpy.float32`` here and every float
operation is a float32 operation; where the seed promotes to double (a double
literal, or math.h's double cos/sin/exp/fabs) the code converts to a Python
float, computes in double and rounds once back to float32, as C does.  Seed
``int`` / ``unsigned long`` variables are Python ints kept to 32 bits.

The deliberate differences from the seed (F1-F5) are the C's: see
firmware/README.md.  Same API as :class:`firmware.Firmware`.
"""

from __future__ import annotations

import math

import numpy as np

from nsklab.firmware._common import (
    AddressError,
    InputError,
    Variable,
    address_c_text,
    checked_count,
    checked_positions,
    checked_value,
    unknown_name,
)

F = np.float32
PTS = 2503
OUTPUT_WORDS = 0x8000
SAVE_GUARD = 0x7FF0
BASE_ADDRESS = 0x00030000  # word address of the first variable
USER_DATA_WORDS = 8

# The seed's VVFF_ defaults (restored by controlflag 99), as the seed writes them.
VVFF = {
    "VF_lamap2": 15.0, "VF_lamai2": 0.01, "VF_Fv2": 25.0,
    "VF_beta32": 0, "VF_beta02": 0, "VF_beta12": 0,
    "VF_gamma02": 5.0, "VF_gamma12": 5.0, "VF_gamma32": 5.0,
    "VF_z02": 0.0, "VF_z12": 0.0,
    "VF_lamap1": 15.0, "VF_lamai1": 0.01, "VF_Fv1": 100.0,
    "VF_beta31": 0, "VF_beta01": 0, "VF_beta11": 0,
    "VF_gamma01": 5.0, "VF_gamma11": 5.0, "VF_gamma31": 5.0,
    "VF_z01": 0.0, "VF_z11": 0.0,
    "VF_p1": 1.7, "VF_p2": 0.5, "VF_p3": 0.5,
    "VF_f1": 0.0, "VF_f2": 0.0, "VF_g1": 0.0, "VF_g2": 0.0,
    "VF_gAmmap1": 1.0, "VF_gAmmap2": 0.2, "VF_gAmmap3": 0.2,
    "VF_gAmmaf1": 1, "VF_gAmmaf2": 1, "VF_gAmmag1": 1, "VF_gAmmag2": 1,
}  # fmt: skip

# The word layout: kind, name, count or initial value, in address order.
# Executive variables first, then servo.c's scalars in declaration order, the
# emulator's fault counter, then the arrays (count given as "[n]").
_LAYOUT = f"""
i pos1 0
i pos2 0
i u1 0
i u2 0
f ref1 0
f ref2 0
f Host_Trigger 0
f User1 0
f User2 0
f VF_tau2max 19
f VF_tau1max 121
f VF_csaveflag 99
f VF_abs_err1 0
f VF_abs_err2 0
f abs_err1 0
f abs_err2 0
f tau2max 19
f tau1max 121
f c2r 0.00004091
f t2c_1 8.3551
f t2c_2 51.75
f pi 3.1415927
f v2c 204.8
f Ts 0.002
f alpha 0.0
f l1 {14.5 * 0.0254!r}
f l2 {9.5 * 0.0254!r}
f c2 0
f s2 0
f c12 0
f s12 0
i iSave 0
i iDisplay 0
f tau1 0
f tau2 0
f p1 3.4
f p2 0.4
f p3 0.3
f kp1 {85 * 24}
f kp2 {18 * 4}
f kd1 {1.9 * 24!r}
f kd2 {1.9 * 4!r}
f ki1 0
f ki2 0
f VF_kp1 {85 * 24}
f VF_kp2 {18 * 4}
f VF_kd1 {1.9 * 24!r}
f VF_kd2 {1.9 * 4!r}
f VF_u1 0
f VF_u2 0
f VF_q1 0
f VF_q2 0
f VF_display 0
f VF_controlflag 10.0
f VF_controlflag1 0
f VF_csaveflag1 0
i controlflag 0
f VF_lamap2 15
f VF_lamai2 0
f VF_lamap1 20
f VF_lamai1 0
f VF_Fv1 100.0
f VF_Fv2 25.0
f VF_beta32 0
f VF_beta02 0
f VF_beta12 0
f VF_gamma02 5
f VF_gamma12 5
f VF_gamma32 5
f Fc2 0.7805
f Fs2 1.6
f inv_vs2 {(1.0 / 0.096) * (1.0 / 0.096)!r}
f VF_z02 0
f VF_z12 0
f varphi2 0
f VF_beta31 0
f VF_beta01 0
f VF_beta11 0
f VF_gamma01 5
f VF_gamma11 5
f VF_gamma31 5
f Fc1 1.857
f Fs1 11
f inv_vs1 {(1.0 / 0.14) * (1.0 / 0.14)!r}
f VF_z01 0
f VF_z11 0
f varphi1 0
f oldp1 0
f oldp2 0
f oldp3 0
f oldf1 0
f oldf2 0
f oldg1 0
f oldg2 0
f VF_p1 1.7
f VF_p2 0.5
f VF_p3 0.5
f VF_f1 0.0
f VF_f2 0.0
f VF_g1 0.0
f VF_g2 0.0
f VF_gAmmap1 1
f VF_gAmmap2 .2
f VF_gAmmap3 .2
f VF_gAmmaf1 0
f VF_gAmmaf2 0
f VF_gAmmag1 0
f VF_gAmmag2 0
i VI_PTS {PTS}
i pts 0
f VF_CYCNUM 0.0
f serr1 0
f serr2 0
f rate_fv 1.0
f err1 0
f err2 0
f olderr1 0
f olderr2 0
f derr1 0
f derr2 0
f ev1 0
f ev2 0
i i 0
i j 0
u k 0
f r1 0
f r2 0
f qq1 0
f qq2 0
f q1d 0
f q2d 0
f dq1d 0
f dq2d 0
f ddq1d 0
f ddq2d 0
f dq1r 0
f dq2r 0
f ddq1r 0
f ddq2r 0
f oldq1 0
f oldq2 0
f dq1 0
f dq2 0
f olddq1 0
f olddq2 0
f ddq1 0
f ddq2 0
f tmp1 0
f tmp2 0
f tmp3 0
f Yp11 0
f Yp12 0
f Yp13 0
f Yp21 0
f Yp22 0
f Yp23 0
i VI_faults 0
f User_Data [{USER_DATA_WORDS}]
f ft_data [3]
f TF_q1 [{PTS}]
f TF_q2 [{PTS}]
f TF_dq1 [{PTS}]
f TF_dq2 [{PTS}]
f TF_ddq1 [{PTS}]
f TF_ddq2 [{PTS}]
f TF_output [{OUTPUT_WORDS}]
"""


def _parse_layout(text: str) -> tuple[Variable, ...]:
    rows, offset = [], 0
    for line in text.strip().splitlines():
        kind, name, spec = line.split()
        if spec.startswith("["):
            count, initial = int(spec[1:-1]), 0.0
        else:
            count, initial = 1, float(spec)
        rows.append(Variable(name, kind, count, offset, initial, BASE_ADDRESS + offset))
        offset += count
    return tuple(rows)


VARIABLES = _parse_layout(_LAYOUT)
_BY_NAME = {v.name: v for v in VARIABLES}
_WORDS = VARIABLES[-1].offset + VARIABLES[-1].count
_SCALARS = [v for v in VARIABLES if v.count == 1]
_ARRAYS = [v for v in VARIABLES if v.count != 1]
_N_SCALARS = len(_SCALARS)
assert all(v.offset == n for n, v in enumerate(_SCALARS)), "scalars come first"
assert all(a.offset + a.count == b.offset for a, b in zip(_ARRAYS, _ARRAYS[1:]))
_F_NAMES = [v.name for v in _SCALARS if v.kind == "f"]
_I_NAMES = [v.name for v in _SCALARS if v.kind == "i"]
_U_NAMES = [v.name for v in _SCALARS if v.kind == "u"]
_F_OFFSETS = np.array([v.offset for v in _SCALARS if v.kind == "f"])
_I_OFFSETS = np.array([v.offset for v in _SCALARS if v.kind == "i"])
_U_OFFSETS = np.array([v.offset for v in _SCALARS if v.kind == "u"])


def _wrap32(n: int) -> int:
    """n as a 32-bit two's-complement register (the C's F4)."""
    return (n + 2**31) % 2**32 - 2**31


class _State:
    """Plain attribute bag: one attribute per seed variable."""


class ReferenceFirmware:
    """Pure-Python servo.c with the API of :class:`firmware.Firmware`."""

    implementation = "reference"

    def __init__(self) -> None:
        self.reset()

    # -- init ------------------------------------------------------------
    def reset(self) -> None:
        """Static initial values (double constants rounded once), then
        init_control()."""
        s = _State()
        for var in _SCALARS:
            setattr(s, var.name, F(var.initial) if var.kind == "f" else int(var.initial))
        for var in _ARRAYS:
            setattr(s, var.name, np.zeros(var.count, dtype=np.float32))
        self._s = s
        self.init_control()

    def init_control(self) -> None:
        """init_control() of the seed."""
        s = self._s
        s.i = 0
        s.k = 0
        s.VI_PTS = 1300
        s.Ts = F(0.002)
        s.r1 = F(0)
        s.r2 = F(0)
        s.User_Data[0] = 0
        s.VF_CYCNUM = F(1)
        s.serr1 = F(0)
        s.serr2 = F(0)

    # -- helpers -----------------------------------------------------------
    def _int(self, x) -> int:
        """The seed's (int)x of a float; NaN, inf, out of int32 -> 0 and a fault."""
        if -2147483648.0 <= x < 2147483648.0:
            return int(x)
        self._s.VI_faults += 1
        return 0

    def _neg_int(self, x) -> int:
        """The seed's -(int)x."""
        n = self._int(x)
        if n == -(2**31):
            self._s.VI_faults += 1
            return 0
        return -n

    # -- control() ---------------------------------------------------------
    def tick(self, pos1: int, pos2: int) -> tuple[int, int]:
        """One control() with resolver counts (pos1, pos2) -> (u1, u2)."""
        s = self._s
        s.pos1 = checked_count("pos1", pos1)
        s.pos2 = checked_count("pos2", pos2)
        with np.errstate(all="ignore"):
            self._control()
        return s.u1, s.u2

    def run(self, pos) -> np.ndarray:
        """n ticks: `pos` int array (n, 2) -> u int32 array (n, 2)."""
        pos32 = checked_positions(pos)
        out = np.empty_like(pos32)
        s = self._s
        with np.errstate(all="ignore"):
            for t in range(pos32.shape[0]):
                s.pos1 = int(pos32[t, 0])
                s.pos2 = int(pos32[t, 1])
                self._control()
                out[t, 0] = s.u1
                out[t, 1] = s.u2
        return out

    def _control(self) -> None:
        s = self._s
        s.qq1 = F(s.pos1)
        s.qq2 = F(s.pos2)
        s.kp1 = s.VF_kp1
        s.kp2 = s.VF_kp2
        s.kd1 = s.VF_kd1
        s.kd2 = s.VF_kd2
        s.controlflag = self._int(s.VF_controlflag)
        s.pts = s.VI_PTS
        s.tau2max = s.VF_tau2max
        s.tau1max = s.VF_tau1max

        cf = s.controlflag
        if cf == 100 or cf == 98:  # inactive / stay
            self._stop(F(s.pos1), F(s.pos2))
        elif cf == 97:  # zero
            self._stop(F(0), F(0))
        elif cf == 99:
            for name, value in VVFF.items():
                setattr(s, name, F(value))
            s.VF_controlflag = F(0)
        elif cf == 7:
            self._home()
        elif s.Host_Trigger == F(1.0):
            if s.i < s.pts:
                self._track()
            else:
                self._hold(s.r1, s.r2)
        else:
            s.i = 0
            s.k = 0
            self._hold(s.ref1, s.ref2)
        self._display()

    def _stop(self, hold1, hold2) -> None:
        s = self._s
        s.i = 0
        s.k = 0
        s.u1 = 0
        s.u2 = 0
        s.ref1 = hold1
        s.ref2 = hold2
        s.Host_Trigger = F(0.0)

    def _home(self) -> None:
        """controlflag 7: PID to (VF_q1, VF_q2)."""
        s = self._s
        s.olderr1 = s.err1
        s.olderr2 = s.err2
        s.err1 = s.c2r * s.qq1 - s.VF_q1
        s.err2 = s.c2r * s.qq2 - s.VF_q2
        s.derr1 = (s.err1 - s.olderr1) / s.Ts
        s.derr2 = (s.err2 - s.olderr2) / s.Ts
        s.serr1 = s.serr1 + s.err1 * s.Ts
        s.serr2 = s.serr2 + s.err2 * s.Ts
        s.dq1 = s.c2r * (s.qq1 - s.oldq1) / s.Ts
        s.dq2 = s.c2r * (s.qq2 - s.oldq2) / s.Ts
        s.ddq1 = (s.dq1 - s.olddq1) / s.Ts  # F1 (the seed: c2r*(dq1-olddq1)/Ts)
        s.ddq2 = (s.dq2 - s.olddq2) / s.Ts
        s.oldq1 = s.qq1
        s.oldq2 = s.qq2
        s.olddq1 = s.dq1
        s.olddq2 = s.dq2
        s.tmp1 = s.kp1 * s.err1 + s.kd1 * s.derr1 + s.ki1 * s.serr1
        s.tmp2 = s.kp2 * s.err2 + s.kd2 * s.derr2 + s.ki2 * s.serr2
        if s.tmp2 > s.tau2max:
            s.tmp2 = s.tau2max
        elif s.tmp2 < -s.tau2max:
            s.tmp2 = -s.tau2max
        if s.tmp1 > s.tau1max:
            s.tmp1 = s.tau1max
        elif s.tmp1 < -s.tau1max:
            s.tmp1 = -s.tau1max
        s.u1 = self._neg_int(s.tmp1 * s.t2c_1)
        s.u2 = self._neg_int(s.tmp2 * s.t2c_2)

    def _hold(self, h1, h2) -> None:
        """PID hold at (h1, h2) counts."""
        s = self._s
        s.olderr1 = s.err1
        s.olderr2 = s.err2
        s.err1 = s.c2r * (s.qq1 - h1)
        s.err2 = s.c2r * (s.qq2 - h2)
        s.derr1 = (s.err1 - s.olderr1) / s.Ts
        s.derr2 = (s.err2 - s.olderr2) / s.Ts
        s.serr1 = s.serr1 + s.err1 * s.Ts
        s.serr2 = s.serr2 + s.err2 * s.Ts
        s.oldq1 = s.qq1
        s.oldq2 = s.qq2
        s.tmp1 = s.kp1 * s.err1 + s.kd1 * s.derr1 + s.ki1 * s.serr1
        s.tmp2 = s.kp2 * s.err2 + s.kd2 * s.derr2 + s.ki2 * s.serr2
        s.tmp1 = s.tau1max if s.tmp1 > s.tau1max else s.tmp1
        s.tmp1 = -s.tau1max if s.tmp1 < -s.tau1max else s.tmp1
        s.tmp2 = s.tau2max if s.tmp2 > s.tau2max else s.tmp2
        s.tmp2 = -s.tau2max if s.tmp2 < -s.tau2max else s.tmp2
        s.u1 = self._neg_int(s.tmp1 * s.t2c_1)
        s.u2 = self._neg_int(s.tmp2 * s.t2c_2)

    def _track(self) -> None:
        """Host_Trigger == 1 and i < pts: one row of the tables."""
        s = self._s
        row = min(max(s.i, 0), PTS - 1)  # F3
        s.q1d = s.TF_q1[row]
        s.q2d = s.TF_q2[row]
        s.dq1d = s.TF_dq1[row]
        s.dq2d = s.TF_dq2[row]
        s.ddq1d = s.TF_ddq1[row]
        s.ddq2d = s.TF_ddq2[row]

        s.olderr1 = s.err1
        s.olderr2 = s.err2
        s.err1 = s.c2r * s.qq1 - s.q1d
        s.err2 = s.c2r * s.qq2 - s.q2d
        s.derr1 = (s.err1 - s.olderr1) / s.Ts
        s.derr2 = (s.err2 - s.olderr2) / s.Ts
        s.serr1 = s.serr1 + s.err1 * s.Ts
        s.serr2 = s.serr2 + s.err2 * s.Ts
        s.abs_err1 = s.abs_err1 + s.err1 if s.err1 > 0 else s.abs_err1 - s.err1
        s.abs_err2 = s.abs_err2 + s.err2 if s.err2 > 0 else s.abs_err2 - s.err2
        s.dq1 = s.c2r * (s.qq1 - s.oldq1) / s.Ts
        s.dq2 = s.c2r * (s.qq2 - s.oldq2) / s.Ts
        s.ddq1 = (s.dq1 - s.olddq1) / s.Ts  # F1: the seed never updates these here
        s.ddq2 = (s.dq2 - s.olddq2) / s.Ts
        s.olddq1 = s.dq1
        s.olddq2 = s.dq2
        s.oldq1 = s.qq1
        s.oldq2 = s.qq2

        s.rate_fv = F(1.0)
        s.c2 = F(math.cos(float(s.qq2 * s.c2r)))  # double cos of a float product
        s.s2 = F(math.sin(float(s.qq2 * s.c2r)))
        s.tmp2 = F(100.0)

        cf = s.controlflag
        if cf == 10:  # PD
            s.tau1 = -(s.kp1 * s.err1 + s.kd1 * s.derr1)
            s.tau2 = -(s.kp2 * s.err2 + s.kd2 * s.derr2)
        elif cf == 1:  # ACS
            self._common()
            self._adapt()
            s.tau1 = (s.Yp11 * s.VF_p1 + s.Yp12 * s.VF_p2 + s.Yp13 * s.VF_p3) - s.VF_Fv1 * s.rate_fv * s.ev1
            if s.dq1r > 0:
                s.tau1 = s.tau1 + (s.VF_f1 * s.dq1r + s.VF_g1)
            else:
                s.tau1 = s.tau1 + (s.VF_f1 * s.dq1r - s.VF_g1)
            s.tau2 = (s.Yp22 * s.VF_p2 + s.Yp23 * s.VF_p3) - s.VF_Fv2 * s.rate_fv * s.ev2
            if s.dq2r > 0:
                s.tau2 = s.tau2 + (s.VF_f2 * s.dq2r + s.VF_g2)
            else:
                s.tau2 = s.tau2 + (s.VF_f2 * s.dq2r - s.VF_g2)
        elif cf == 4:  # AC
            self._common()
            self._adapt()
            s.tau1 = (s.Yp11 * s.VF_p1 + s.Yp12 * s.VF_p2 + s.Yp13 * s.VF_p3) - s.VF_Fv1 * s.rate_fv * s.ev1
            s.tau2 = (s.Yp22 * s.VF_p2 + s.Yp23 * s.VF_p3) - s.VF_Fv2 * s.rate_fv * s.ev2
        elif cf == 2:  # ACD
            self._common()
            self._lugre()
            self._adapt()
            s.tau1 = (s.Yp11 * s.VF_p1 + s.Yp12 * s.VF_p2 + s.Yp13 * s.VF_p3) - s.VF_Fv1 * s.rate_fv * s.ev1
            s.tau1 = s.tau1 + s.VF_beta31 * s.dq1 + s.VF_beta01 * s.VF_z01 - s.varphi1 * s.VF_beta11 * s.VF_z11
            s.tau2 = (s.Yp22 * s.VF_p2 + s.Yp23 * s.VF_p3) - s.VF_Fv2 * s.rate_fv * s.ev2
            s.tau2 = s.tau2 + s.VF_beta32 * s.dq2 + s.VF_beta02 * s.VF_z02 - s.varphi2 * s.VF_beta12 * s.VF_z12
        elif cf == 8:  # CT + LuGre
            self._common()
            self._lugre()
            s.tau2 = (
                s.Yp22 * s.p2 + s.Yp23 * s.p3 - s.VF_Fv2 * s.ev2 + s.VF_beta32 * s.dq2
                + s.VF_beta02 * s.VF_z02 - s.varphi2 * s.VF_beta12 * s.VF_z12
            )  # fmt: skip
            s.tau1 = (
                s.ddq1r * s.p1 + s.ddq2r * s.p2 + s.Yp13 * s.p3 - s.VF_Fv1 * s.ev1
                + s.VF_beta31 * s.dq1 + s.VF_beta01 * s.VF_z01 - s.varphi1 * s.VF_beta11 * s.VF_z11
            )  # fmt: skip
        elif cf == 3:  # CT
            self._common()
            s.tau2 = s.Yp22 * s.p2 + s.Yp23 * s.p3 - s.VF_Fv2 * s.ev2
            s.tau1 = s.ddq1r * s.p1 + s.ddq2r * s.p2 + s.Yp13 * s.p3 - s.VF_Fv1 * s.ev1
        else:
            s.tau1 = F(0.0)
            s.tau2 = F(0.0)

        s.tau1 = s.tau1max if s.tau1 > s.tau1max else s.tau1
        s.tau1 = -s.tau1max if s.tau1 < -s.tau1max else s.tau1
        s.tau2 = s.tau2max if s.tau2 > s.tau2max else s.tau2
        s.tau2 = -s.tau2max if s.tau2 < -s.tau2max else s.tau2
        s.u1 = self._int(s.tau1 * s.t2c_1)
        s.u2 = self._int(s.tau2 * s.t2c_2)

        if s.i == _wrap32(s.VI_PTS - 1):
            self._cycle_end()
        s.i = _wrap32(s.i + 1)
        if s.k < SAVE_GUARD:
            self._savedata()

    def _cycle_end(self) -> None:
        s = self._s
        s.r1 = s.qq1
        s.r2 = s.qq2
        s.VF_CYCNUM = s.VF_CYCNUM - F(1)
        s.VF_abs_err1 = s.abs_err1
        s.VF_abs_err2 = s.abs_err2
        s.abs_err1 = F(0)
        s.abs_err2 = F(0)
        s.iSave = self._int(s.VF_csaveflag)
        if s.iSave == 100:
            s.iSave = self._int(s.VF_controlflag1)
            s.VF_controlflag = F(s.iSave)
            s.k = 0
            s.VF_CYCNUM = F(7)
            s.iSave = self._int(s.VF_csaveflag1)
            s.VF_csaveflag = F(s.iSave)
        if s.VF_CYCNUM > 0:
            s.i = -1
        else:
            s.i = _wrap32(s.VI_PTS + 10)

    def _common(self) -> None:
        """Common_part()."""
        s = self._s
        s.dq1r = s.dq1d - s.rate_fv * (s.VF_lamap1 * s.err1 + s.VF_lamai1 * s.serr1)
        s.dq2r = s.dq2d - s.rate_fv * (s.VF_lamap2 * s.err2 + s.VF_lamai2 * s.serr2)
        s.ddq1r = s.ddq1d - s.rate_fv * (s.VF_lamap1 * s.derr1 + s.VF_lamai1 * s.err1)
        s.ddq2r = s.ddq2d - s.rate_fv * (s.VF_lamap2 * s.derr2 + s.VF_lamai2 * s.err2)
        s.ev1 = s.dq1 - s.dq1r
        s.ev2 = s.dq2 - s.dq2r
        # 2.0 is a double literal: c2*(2.0*ddq1r+ddq2r) is double, the rest float
        float_part = (s.dq2 * s.dq1r + (s.dq1 + s.dq2) * s.dq2r) * s.s2
        s.Yp13 = F(float(s.c2) * (2.0 * float(s.ddq1r) + float(s.ddq2r)) - float(float_part))
        s.Yp11 = s.ddq1r
        s.Yp12 = s.ddq2r
        s.Yp21 = F(0)
        s.Yp22 = s.ddq1r + s.ddq2r
        s.Yp23 = s.c2 * s.ddq1r + s.s2 * s.dq1 * s.dq1r

    def _lugre(self) -> None:
        """LuGre_part()."""
        s = self._s
        g1 = float(s.Fc1) + float(s.Fs1 - s.Fc1) * math.exp(float(-s.dq1 * s.dq1 * s.inv_vs1))
        s.varphi1 = F(abs(float(s.dq1)) / g1) if g1 != 0.0 else _float_div(abs(float(s.dq1)), g1)
        s.VF_z01 = s.VF_z01 + (s.dq1 - s.varphi1 * s.VF_z01 - s.ev1) * s.Ts
        s.VF_z11 = s.VF_z11 + (s.dq1 - s.varphi1 * (s.VF_z11 - s.ev1)) * s.Ts
        s.VF_beta01 = s.VF_beta01 - (s.VF_gamma01 * s.ev1 * s.VF_z01) * s.Ts
        s.VF_beta11 = s.VF_beta11 + (s.VF_gamma11 * s.ev1 * s.varphi1 * s.VF_z11) * s.Ts
        s.VF_beta31 = s.VF_beta31 - (s.VF_gamma31 * s.ev1 * s.dq1r) * s.Ts

        g2 = float(s.Fc2) + float(s.Fs2 - s.Fc2) * math.exp(float(-s.dq2 * s.dq2 * s.inv_vs2))
        s.varphi2 = F(abs(float(s.dq2)) / g2) if g2 != 0.0 else _float_div(abs(float(s.dq2)), g2)
        s.VF_z02 = s.VF_z02 + (s.dq2 - s.varphi2 * s.VF_z02 - s.ev2) * s.Ts
        s.VF_z12 = s.VF_z12 + (s.dq2 - s.varphi2 * (s.VF_z12 - s.ev2)) * s.Ts
        s.VF_beta02 = s.VF_beta02 - (s.VF_gamma02 * s.ev2 * s.VF_z02) * s.Ts
        s.VF_beta12 = s.VF_beta12 + (s.VF_gamma12 * s.ev2 * s.varphi2 * s.VF_z12) * s.Ts
        s.VF_beta32 = s.VF_beta32 - (s.VF_gamma32 * s.ev2 * s.dq2r) * s.Ts

    def _adapt(self) -> None:
        """adaptive_part()."""
        s = self._s
        s.tmp3 = s.VF_gAmmap1 * s.Yp11 * s.ev1 * s.Ts
        s.VF_p1 = s.VF_p1 - s.tmp3
        s.tmp3 = s.VF_gAmmap2 * (s.Yp12 * s.ev1 + s.Yp22 * s.ev2) * s.Ts
        s.VF_p2 = s.VF_p2 - s.tmp3
        s.tmp3 = s.VF_gAmmap3 * (s.Yp13 * s.ev1 + s.Yp23 * s.ev2) * s.Ts
        s.VF_p3 = s.VF_p3 - s.tmp3
        s.tmp3 = s.VF_gAmmaf1 * s.dq1r * s.ev1 * s.Ts
        s.VF_f1 = s.VF_f1 - s.tmp3
        s.tmp3 = s.VF_gAmmaf2 * s.dq2r * s.ev2 * s.Ts
        s.VF_f2 = s.VF_f2 - s.tmp3
        if s.dq1r > 0:
            s.tmp3 = s.VF_gAmmag1 * s.ev1 * s.Ts
        else:
            s.tmp3 = -s.VF_gAmmag1 * s.ev1 * s.Ts
        s.VF_g1 = s.VF_g1 - s.tmp3
        if s.dq2r > 0:
            s.tmp3 = s.VF_gAmmag2 * s.ev2 * s.Ts
        else:
            s.tmp3 = -s.VF_gAmmag2 * s.ev2 * s.Ts
        s.VF_g2 = s.VF_g2 - s.tmp3

    def _savedata(self) -> None:
        """savedata(): the values of save mode iSave appended at k."""
        s = self._s
        layout = SAVE_LAYOUTS.get(s.iSave)
        if layout is None:
            return
        for name in layout:
            value = s.u1 if name == "u1" else s.u2 if name == "u2" else getattr(s, name)
            s.TF_output[s.k] = value
            s.k += 1

    def _display(self) -> None:
        """display(): User1, User2 of display mode VF_display."""
        s = self._s
        s.iDisplay = self._int(s.VF_display)
        mode = s.iDisplay
        if mode == 0:
            s.User1 = s.err1 * F(50)
            s.User2 = s.err2 * F(50)
        elif mode == 1:
            s.User1 = F(s.u1) / s.t2c_1
            s.User2 = F(s.u2) / s.t2c_2
        elif mode in DISPLAY_CHANNELS:
            a, b = DISPLAY_CHANNELS[mode]
            s.User1 = getattr(s, a)
            s.User2 = getattr(s, b)

    # -- variables -----------------------------------------------------------
    @staticmethod
    def names() -> list[str]:
        return [v.name for v in VARIABLES]

    @staticmethod
    def variable(name: str) -> Variable:
        try:
            return _BY_NAME[name]
        except KeyError:
            raise unknown_name(name, _BY_NAME) from None

    def __getitem__(self, name: str):
        var = self.variable(name)
        value = getattr(self._s, name)
        if var.count != 1:
            return value.copy()
        return float(value) if var.kind == "f" else int(value)

    def __setitem__(self, name: str, value) -> None:
        var = self.variable(name)
        if var.count != 1:
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != (var.count,):
                raise InputError(f"{name} holds {var.count} values; got shape {arr.shape}")
            getattr(self._s, name)[:] = arr
            return
        x = checked_value(var, value)
        setattr(self._s, name, F(x) if var.kind == "f" else x)

    def table(self, name: str) -> np.ndarray:
        var = self.variable(name)
        if var.count == 1:
            raise InputError(f"{name} is a scalar; read it as fw[{name!r}]")
        return getattr(self._s, name)

    @staticmethod
    def address(name: str) -> int:
        return ReferenceFirmware.variable(name).address

    @staticmethod
    def _at(address: int) -> tuple[Variable, int]:
        offset = int(address) - BASE_ADDRESS
        for var in VARIABLES:
            if var.offset <= offset < var.offset + var.count:
                return var, offset - var.offset
        raise AddressError(f"no firmware variable at address 0x{int(address):08X}")

    def peek(self, address: int):
        var, element = self._at(address)
        if var.count != 1:
            return float(getattr(self._s, var.name)[element])
        return self[var.name]

    def poke(self, address: int, value) -> None:
        var, element = self._at(address)
        x = checked_value(var, value)
        if var.count != 1:
            getattr(self._s, var.name)[element] = x
        else:
            setattr(self._s, var.name, F(x) if var.kind == "f" else x)

    def scalar_bytes(self) -> bytes:
        """The scalar words of :meth:`snapshot` (everything before the first
        array): cheap enough to compare after every tick."""
        s = self._s
        words = np.empty(_N_SCALARS, dtype=np.uint32)
        words.view(np.float32)[_F_OFFSETS] = [getattr(s, n) for n in _F_NAMES]
        words.view(np.int32)[_I_OFFSETS] = [getattr(s, n) for n in _I_NAMES]
        words[_U_OFFSETS] = [getattr(s, n) for n in _U_NAMES]
        return words.astype("<u4").tobytes()

    def snapshot(self) -> bytes:
        """The whole state as bytes, in the same word layout as the C's."""
        s = self._s
        parts = [np.frombuffer(self.scalar_bytes(), dtype="<u4")]
        parts += [getattr(s, var.name).view(np.uint32) for var in _ARRAYS]
        return np.concatenate(parts).astype("<u4").tobytes()

    def restore(self, data: bytes) -> None:
        if len(data) != 4 * _WORDS:
            raise InputError(f"a firmware snapshot is {4 * _WORDS} bytes; got {len(data)}")
        words = np.frombuffer(data, dtype="<u4").astype(np.uint32)
        f32, i32 = words.view(np.float32), words.view(np.int32)
        s = self._s
        for var in _SCALARS:
            if var.kind == "f":
                setattr(s, var.name, f32[var.offset])
            elif var.kind == "i":
                setattr(s, var.name, int(i32[var.offset]))
            else:
                setattr(s, var.name, int(words[var.offset]))
        for var in _ARRAYS:
            getattr(s, var.name)[:] = f32[var.offset : var.offset + var.count]

    @property
    def faults(self) -> int:
        return int(self._s.VI_faults)


def _float_div(num: float, den: float):
    """num / den in double with C's IEEE result for den == 0 (Python raises)."""
    if math.isnan(num) or num == 0.0:
        return F(math.nan)
    return F(math.copysign(math.inf, num) * math.copysign(1.0, den))


# savedata(): the values each save mode appends, in order (the seed's cases).
SAVE_LAYOUTS = {
    0: ("err1", "err2", "dq1", "dq2", "u1", "u2", "VF_z01", "VF_z02",
        "VF_beta02", "VF_beta12", "VF_beta32", "VF_beta01", "VF_beta11", "VF_beta31"),
    1: ("dq1", "dq2"),
    2: ("VF_beta02", "VF_beta12", "VF_beta32"),
    3: ("ddq1", "ddq2"),
    4: ("VF_beta01", "VF_beta11", "VF_beta31"),
    5: ("err1", "err2"),
    6: ("err1", "err2", "dq1", "dq2", "u1", "u2", "VF_p1", "VF_p2", "VF_p3",
        "VF_f1", "VF_f2", "VF_g1", "VF_g2"),
    7: ("VF_p1", "VF_p2", "VF_p3"),
    8: ("VF_f1", "VF_f2"),
    9: ("VF_g1", "VF_g2"),
    10: ("VF_f1", "VF_g1"),
    11: ("VF_f2", "VF_g2"),
    12: ("VF_beta02", "VF_beta12"),
    13: ("VF_beta32", "VF_beta01"),
    14: ("VF_beta11", "VF_beta31"),
    15: ("VF_p1", "VF_p2"),
    16: ("VF_p2", "VF_p3"),
    17: ("VF_z01", "VF_z11"),
    18: ("VF_z02", "VF_z12"),
}  # fmt: skip

# display(): the channels of display modes 2-19 (0 and 1 compute theirs).
DISPLAY_CHANNELS = {
    2: ("VF_z02", "VF_z12"), 3: ("VF_z01", "VF_z11"),
    4: ("VF_beta02", "VF_beta12"), 5: ("VF_beta02", "VF_beta32"),
    6: ("VF_beta12", "VF_beta32"), 7: ("VF_beta01", "VF_beta11"),
    8: ("VF_beta01", "VF_beta31"), 9: ("VF_beta11", "VF_beta31"),
    10: ("VF_p1", "VF_p2"), 11: ("VF_p2", "VF_p3"), 12: ("VF_p1", "VF_p3"),
    13: ("VF_f1", "VF_f2"), 14: ("VF_g1", "VF_g2"),
    15: ("VF_f1", "VF_g1"), 16: ("VF_f2", "VF_g2"),
    17: ("q1d", "q2d"), 18: ("dq1d", "dq2d"), 19: ("ddq1d", "ddq2d"),
}  # fmt: skip


def address_c() -> str:
    """The reference's own address map, in the lab's address.c form."""
    return address_c_text(VARIABLES)
