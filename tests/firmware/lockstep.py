"""Drive several firmware implementations with the same host actions and
compare their bit patterns after every tick."""

from __future__ import annotations

import numpy as np

from nsklab.firmware import PTS, VARIABLES

SCALARS = [v for v in VARIABLES if v.count == 1]
C2R = 0.00004091
TS = 0.002


def sine_tables(amp1=0.8, freq1=0.2, amp2=0.8, freq2=0.2, rows=PTS):
    """q, qd, qdd tables of the thesis's sine [rad, rad/s, rad/s^2] (float32)."""
    t = np.arange(rows) * TS
    w1, w2 = 2 * np.pi * freq1, 2 * np.pi * freq2
    tables = {
        "TF_q1": amp1 * np.sin(w1 * t),
        "TF_q2": amp2 * np.sin(w2 * t),
        "TF_dq1": amp1 * w1 * np.cos(w1 * t),
        "TF_dq2": amp2 * w2 * np.cos(w2 * t),
        "TF_ddq1": -amp1 * w1 * w1 * np.sin(w1 * t),
        "TF_ddq2": -amp2 * w2 * w2 * np.sin(w2 * t),
    }
    return {k: v.astype(np.float32) for k, v in tables.items()}


def following_positions(n, start_row=0, rows=2500, lag_counts=150, noise_counts=3.0, seed=0, amp=0.8, freq=0.2):
    """Resolver counts (n, 2) of an arm that follows the sine with a lag and a
    random walk: realistic errors, so the adaptive laws stay in range."""
    rng = np.random.default_rng(seed)
    t = ((start_row + np.arange(n)) % rows) * TS
    w = 2 * np.pi * freq
    base = amp * np.sin(w * t) / C2R - lag_counts * np.cos(w * t)
    walk = np.cumsum(rng.normal(0.0, noise_counts, size=(n, 2)), axis=0)
    return np.round(base[:, None] + walk).astype(np.int32)


def _differences(a: bytes, b: bytes, exclude):
    wa, wb = np.frombuffer(a, np.uint32), np.frombuffer(b, np.uint32)
    bad = np.nonzero(wa != wb)[0]
    out = []
    for index in bad:
        var = SCALARS[index]
        if var.name not in exclude:
            out.append(var)
    return out


def _show(var, word: int):
    arr = np.array([word], dtype=np.uint32)
    value = arr.view(np.float32)[0] if var.kind == "f" else arr.view(np.int32)[0] if var.kind == "i" else word
    return f"{value!r} (0x{word:08x})"


class Follower:
    """An implementation compared with the leader: `exclude` names scalars
    not compared (documented fixes); `output` compares TF_output too."""

    def __init__(self, fw, exclude=(), output=True):
        self.fw, self.exclude, self.output = fw, set(exclude), output


class Lockstep:
    """Implementations driven together; the leader is compared with each
    follower after every tick (TF_output every `output_every` ticks)."""

    def __init__(self, leader, *followers, output_every=1):
        self.leader = leader
        self.followers = [f if isinstance(f, Follower) else Follower(f) for f in followers]
        self.output_every = output_every
        self.ticks = 0
        self.log = []

    @property
    def impls(self):
        return [self.leader] + [f.fw for f in self.followers]

    def set(self, name, value):
        for fw in self.impls:
            fw[name] = value
        self.log.append((self.ticks, name, value))

    def load(self, tables):
        for fw in self.impls:
            for name, values in tables.items():
                fw.table(name)[:] = values
        self.log.append((self.ticks, "tables", len(tables)))

    def tick(self, pos1, pos2):
        out = self.leader.tick(int(pos1), int(pos2))
        self.ticks += 1
        lead_bytes = self.leader.scalar_bytes()
        for f in self.followers:
            f_out = f.fw.tick(int(pos1), int(pos2))
            f_bytes = f.fw.scalar_bytes()
            diff = _differences(lead_bytes, f_bytes, f.exclude)
            if diff or tuple(f_out) != tuple(out):
                self._fail(f.fw, diff, lead_bytes, f_bytes, out, f_out)
            if f.output and self.ticks % self.output_every == 0:
                self.compare_output(f.fw)
        return out

    def compare_output(self, fw):
        a = self.leader.table("TF_output").view(np.uint32)
        b = fw.table("TF_output").view(np.uint32)
        if not np.array_equal(a, b):
            first = int(np.nonzero(a != b)[0][0])
            raise AssertionError(
                f"tick {self.ticks}: TF_output[{first}] differs: {self.leader.implementation} "
                f"{a.view(np.float32)[first]!r} vs {fw.implementation} {b.view(np.float32)[first]!r}"
            )

    def run(self, positions):
        for p1, p2 in positions:
            self.tick(p1, p2)

    def _fail(self, fw, diff, a, b, out_a, out_b):
        wa, wb = np.frombuffer(a, np.uint32), np.frombuffer(b, np.uint32)
        lines = [f"tick {self.ticks}: {self.leader.implementation} and {fw.implementation} diverge"]
        if tuple(out_a) != tuple(out_b):
            lines.append(f"  (u1, u2): {out_a} vs {out_b}")
        for var in diff[:8]:
            n = SCALARS.index(var)
            lines.append(f"  {var.name}: {_show(var, int(wa[n]))} vs {_show(var, int(wb[n]))}")
        lines.append(f"  host actions so far (last 5): {self.log[-5:]}")
        raise AssertionError("\n".join(lines))
