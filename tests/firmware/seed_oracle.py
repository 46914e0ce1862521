"""The seed's servo.c (tests/seed/servo_seed.c), compiled through cffi as a
test oracle: one process-wide instance, its globals reached by name.

The declarations are generated from the firmware's variable table, so a
variable the C table names but the seed lacks fails the build loudly.
"""

from __future__ import annotations

import os
import sys

import numpy as np
from cffi import FFI

from nsklab.firmware import LAWS, VARIABLES

HERE = os.path.dirname(os.path.abspath(__file__))
SEED_DIR = os.path.join(os.path.dirname(HERE), "seed")

# Variables the emulator has and the seed does not: the fault counter and the
# variables only the laws the seed lacks own (any other unknown name fails the build).
_SEED_LAWS_OWN = {name for law in LAWS if law.from_seed for name, _ in law.owns}
EMULATOR_ONLY = {"VI_faults"} | {name for law in LAWS if not law.from_seed for name, _ in law.owns} - _SEED_LAWS_OWN
# Variables the emulator computes differently on purpose (firmware/README.md, F1).
FIXED_IN_EMULATOR = {"ddq1", "ddq2", "olddq1", "olddq2"}

_C_TYPES = {"f": "float", "i": "int", "u": "unsigned long"}  # the seed's types; cntrl.h: int32_t == int here
SEED_FLAGS = ["-std=gnu89", "-O2", "-ffp-contract=off", "-fno-fast-math", "-w"]


def _declarations() -> str:
    lines = []
    for var in VARIABLES:
        if var.name in EMULATOR_ONLY:
            continue
        ctype = _C_TYPES[var.kind]
        dims = f"[{var.count}]" if var.count != 1 else ""
        lines.append(f"extern {ctype} {var.name}{dims};")
    return "\n".join(lines)


def build(tmpdir: str):
    """Compile the oracle into `tmpdir` and import it; returns (ffi, lib)."""
    ffi = FFI()
    ffi.cdef(_declarations() + "\nint init_control(void);\nint control(void);\n")
    ffi.set_source(
        "_servo_seed",
        _declarations() + "\nint init_control();\nint control();\n",
        sources=[os.path.join(SEED_DIR, "servo_seed.c")],
        include_dirs=[SEED_DIR],
        extra_compile_args=SEED_FLAGS,
        libraries=["m"],
    )
    ffi.compile(tmpdir=tmpdir)
    sys.path.insert(0, tmpdir)
    try:
        import _servo_seed
    finally:
        sys.path.remove(tmpdir)
    return _servo_seed.ffi, _servo_seed.lib


class SeedFirmware:
    """The seed's globals with the firmware's get/set/tick API (one instance)."""

    implementation = "seed"

    def __init__(self, ffi, lib) -> None:
        self._ffi, self._lib = ffi, lib
        self._vars = [v for v in VARIABLES if v.name not in EMULATOR_ONLY]
        self._scalars = [v for v in self._vars if v.count == 1]
        self._initial = {v.name: getattr(lib, v.name) for v in self._scalars}
        self.reset()

    def reset(self) -> None:
        """The static initial values (as loaded), then init_control()."""
        for name, value in self._initial.items():
            setattr(self._lib, name, value)
        for var in self._vars:
            if var.count != 1:
                self.table(var.name)[:] = 0
        self._lib.init_control()

    def tick(self, pos1: int, pos2: int):
        self._lib.pos1 = pos1
        self._lib.pos2 = pos2
        self._lib.control()
        return self._lib.u1, self._lib.u2

    def __getitem__(self, name: str):
        return getattr(self._lib, name)

    def __setitem__(self, name: str, value) -> None:
        setattr(self._lib, name, value)

    def table(self, name: str) -> np.ndarray:
        arr = getattr(self._lib, name)
        return np.frombuffer(self._ffi.buffer(arr), dtype=np.float32)


def _seed_scalar_bytes(self) -> bytes:
    """The seed's scalars packed in the emulator's word layout (VI_faults 0)."""
    words = np.zeros(len(SCALARS), dtype=np.uint32)
    lib = self._lib
    for n, var in enumerate(SCALARS):
        if var.name in EMULATOR_ONLY:
            continue
        value = getattr(lib, var.name)
        if var.kind == "f":
            words.view(np.float32)[n] = value
        elif var.kind == "i":
            words.view(np.int32)[n] = value
        else:
            words[n] = value & 0xFFFFFFFF
    return words.tobytes()


SCALARS = [v for v in VARIABLES if v.count == 1]
SeedFirmware.scalar_bytes = _seed_scalar_bytes
