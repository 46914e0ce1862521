"""N firmware instances in one contiguous array, ticked by one C call.

>>> from nsklab.firmware.batch import FirmwareBatch
>>> fb = FirmwareBatch(1000)                    # 1000 servo_states, each servo_init()
>>> fb["VF_kp1"] = np.linspace(1000, 3000, 1000) # a variable per instance, shape (N,)
>>> u = fb.tick(pos)                             # pos (N, 2) counts -> u (N, 2) D/A counts

Each instance's bits equal those of a separate :class:`Firmware` given the
same inputs (servo_tick_batch() calls servo_tick() on each in turn; the tests
compare them).  Python owns the memory (``ffi.new("servo_state[]", n)``);
variables are numpy views of shape (N,), tables (N, count) views that can
be written per instance or shared (a (count,) array broadcasts).
"""

from __future__ import annotations

import numbers

import numpy as np

from nsklab.firmware import Firmware, ffi, lib
from nsklab.firmware._common import INT32_MAX, INT32_MIN, UINT32_MAX, InputError

_WORDS = ffi.sizeof("servo_state") // 4
_TABLES = ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2")


class FirmwareBatch:
    """`n` independent firmware instances (units as :class:`Firmware`'s)."""

    implementation = "c-batch"

    def __init__(self, n: int):
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise InputError(f"a batch needs a whole number of instances >= 1, got {n!r}")
        self.n = int(n)
        self._states = ffi.new("servo_state[]", self.n)
        lib.servo_init_batch(self._states, self.n)
        buffer = ffi.buffer(self._states)
        self._views = {
            "f": np.frombuffer(buffer, dtype=np.float32).reshape(self.n, _WORDS),
            "i": np.frombuffer(buffer, dtype=np.int32).reshape(self.n, _WORDS),
            "u": np.frombuffer(buffer, dtype=np.uint32).reshape(self.n, _WORDS),
        }
        self._pos = np.zeros((self.n, 2), dtype=np.int32)
        self._u = np.zeros((self.n, 2), dtype=np.int32)
        self._pos_c = ffi.from_buffer("int32_t[]", self._pos)
        self._u_c = ffi.from_buffer("int32_t[]", self._u)

    # -- ticks -----------------------------------------------------------------------
    def tick(self, pos) -> np.ndarray:
        """One control() call of every instance: `pos` (N, 2) resolver counts
        -> (N, 2) int32 D/A counts (a view, valid until the next tick)."""
        self._pos[:] = pos  # int64 counts outside int32 would wrap: the plant's counts fit
        lib.servo_tick_batch(self._states, self.n, self._pos_c, self._u_c)
        return self._u

    # -- variables ---------------------------------------------------------------------
    variable = staticmethod(Firmware.variable)  # the one table, as a single Firmware reads it
    names = staticmethod(Firmware.names)

    def view(self, name: str) -> np.ndarray:
        """A writable (N,) view of a scalar, or (N, count) of a table, in its kind."""
        var = self.variable(name)
        return self._views[var.kind][:, var.offset : var.offset + var.count].reshape(
            (self.n,) if var.count == 1 else (self.n, var.count)
        )

    def __getitem__(self, name: str) -> np.ndarray:
        """(N,) copy of a scalar (float32, int32 or uint32), (N, count) of a table."""
        return self.view(name).copy()

    def __setitem__(self, name: str, value) -> None:
        """Write a value to every instance, or (N,) values one each (a table:
        a shared (count,) row or (N, count)); stored as servo_poke() stores
        them (a float32, or an integral value within 32 bits)."""
        var = self.variable(name)
        target = self.view(name)
        x = np.broadcast_to(np.asarray(value), target.shape)
        if x.dtype.kind not in "iuf":
            raise TypeError(f"{name} takes numbers, not {x.dtype}")
        if var.kind == "f":
            x = x.astype(np.float64)
            with np.errstate(over="ignore"):
                stored = x.astype(np.float32)  # double -> float, as servo_poke() casts
            if np.any(np.isfinite(x) & ~np.isfinite(stored)):
                raise InputError(f"{name} is a float32: a value is out of its range")
            target[...] = stored
            return
        xf = x.astype(np.float64)
        if not np.all(np.isfinite(xf)) or np.any(xf != np.floor(xf)):
            raise InputError(f"{name} is an integer variable: every value must be a whole number")
        lo, hi = (INT32_MIN, INT32_MAX) if var.kind == "i" else (0, UINT32_MAX)
        if np.any(xf < lo) or np.any(xf > hi):
            raise InputError(f"{name} is a 32-bit {'int' if var.kind == 'i' else 'unsigned'}: a value is out of range")
        target[...] = x.astype(np.int64).astype(target.dtype)

    def get(self, name: str) -> np.ndarray:
        """(N,) copy of a scalar (the engine's call, as FirmwareGroup's)."""
        return self.view(name).copy()

    def set(self, name: str, values, mask=None) -> None:
        """Write `values` (one, or (N,)) to the instances in `mask` (all: None),
        checked as __setitem__ checks them; the others keep theirs."""
        if mask is None:
            self[name] = values
            return
        view = self.view(name)
        keep = view.copy()
        self[name] = values
        view[~mask] = keep[~mask]

    def copy_scalar(self, target: str, source: str, mask=None) -> None:
        """target = source in each instance (in mask), converted as a host's
        PutFloat(target, GetFloat(source)) converts it."""
        src = self.view(source).astype(np.float64)
        self.set(target, src, mask)

    def instance(self, j: int) -> Firmware:
        """Instance j as a Firmware of its own (a copy of its state now)."""
        fw = Firmware()
        fw.restore(self.snapshot(j))
        return fw

    def load_rows(self, rows, mask=None) -> None:
        """Trajectory rows into TF_q1 ... TF_ddq2 of every instance (in
        `mask`): (m, 6) shared or (N, m, 6) one each; rows past m repeat row
        m-1 (as nsklab.traj.load_rows does for one firmware)."""
        if mask is not None:
            keep = {name: self.view(name)[~mask].copy() for name in _TABLES}
            self.load_rows(rows)
            for name, old in keep.items():
                self.view(name)[~mask] = old
            return
        rows = np.asarray(rows, dtype=np.float32)
        if rows.ndim == 2:
            rows = np.broadcast_to(rows, (self.n, *rows.shape))
        if rows.ndim != 3 or rows.shape[0] != self.n or rows.shape[2] != 6 or rows.shape[1] < 1:
            raise InputError(f"rows must be (m, 6) or ({self.n}, m, 6); got {rows.shape}")
        count = self.variable("TF_q1").count
        m = min(rows.shape[1], count)
        for column, name in enumerate(_TABLES):
            table = self.view(name)
            table[:, :m] = rows[:, :m, column]
            table[:, m:] = rows[:, m - 1 : m, column]

    # -- whole instances -----------------------------------------------------------------
    def snapshot(self, j: int) -> bytes:
        """Instance j's whole state, as Firmware.snapshot() gives it."""
        return self._views["u"][j].tobytes()

    def restore(self, j: int, data: bytes) -> None:
        """Load a Firmware (or batch instance) snapshot into instance j."""
        if len(data) != 4 * _WORDS:
            raise InputError(f"a firmware snapshot is {4 * _WORDS} bytes; got {len(data)}")
        self._views["u"][j] = np.frombuffer(data, dtype=np.uint32)

    @property
    def faults(self) -> np.ndarray:
        """(N,) VI_faults of each instance."""
        return self["VI_faults"].astype(np.int64)

    @property
    def bytes_per_instance(self) -> int:
        return 4 * _WORDS
