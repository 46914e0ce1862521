"""The seed's DSP servo firmware, compiled C driven through cffi.

>>> from firmware import Firmware
>>> fw = Firmware()                 # static initial values, then init_control()
>>> u1, u2 = fw.tick(0, 0)          # one control() call; resolver counts in
>>> fw["VF_controlflag"]            # any variable by its seed name
10.0

One :class:`Firmware` owns one ``servo_state`` struct (allocated by Python,
``ffi.new``); instances are independent.  The host-visible variables, their
word addresses and kinds come from the C's own table (firmware/servo_vars.h).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os

import numpy as np

from nsklab.firmware._common import (
    AddressError,
    FirmwareError,
    FirmwareLike,
    InputError,
    NSKLabError,
    Variable,
    address_c_text,
    checked_count,
    checked_input,
    checked_positions,
    checked_value,
    unknown_name,
    write_atomically,
)


def _load_extension():
    """The compiled module; SERVO_EXTENSION=path/to/_servo*.so picks another
    build of it (``make sanitize`` uses this for its ASan/UBSan build)."""
    path = os.environ.get("SERVO_EXTENSION")
    if not path:
        from nsklab.firmware import _servo

        return _servo
    spec = importlib.util.spec_from_file_location("nsklab.firmware._servo", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_ext = _load_extension()
ffi, lib = _ext.ffi, _ext.lib

# The firmware's constants, read from the C (servo.h); the reference keeps
# its own copies and tests/firmware/test_api.py compares the two.
PTS = int(lib.SERVO_PTS)
"""Rows of the trajectory tables TF_q1 ... TF_ddq2 (the seed's PTS)."""
OUTPUT_WORDS = int(lib.SERVO_OUTPUT_WORDS)
"""Words of TF_output, the save buffer."""
SAVE_GUARD = int(lib.SERVO_SAVE_GUARD)
"""savedata() runs only while k < SAVE_GUARD (0x7ff0)."""
BASE_ADDRESS = int(lib.SERVO_BASE_ADDRESS)
"""Word address of the first firmware variable."""

_KINDS = {0: "f", 1: "i", 2: "u"}
_STATUS = {lib.SERVO_E_NO_VARIABLE: "no firmware variable at address", lib.SERVO_E_BAD_VALUE: "value not representable"}


def _read_table() -> tuple[Variable, ...]:
    rows = []
    for index in range(lib.servo_var_count()):
        row = lib.servo_var_at(index)
        rows.append(
            Variable(
                name=ffi.string(row.name).decode(),
                kind=_KINDS[row.kind],
                count=int(row.count),
                offset=int(row.offset),
                initial=float(row.initial),
                address=int(lib.servo_base_address()) + int(row.offset),
            )
        )
    return tuple(rows)


VARIABLES = _read_table()
"""Every host-visible variable, in word-address order."""

_BY_NAME = {v.name: v for v in VARIABLES}
_N_SCALARS = sum(1 for v in VARIABLES if v.count == 1)
_BY_OFFSET = {v.offset: v.name for v in VARIABLES if v.count == 1}

TS = _BY_NAME["Ts"].initial
LINK_LENGTHS = (_BY_NAME["l1"].initial, _BY_NAME["l2"].initial)
"""m: servo.c's l1 = 14.5 in, l2 = 9.5 in (the arm's geometry, one source for the plant and the kinematics)."""
"""Sample time [s]: servo.c's Ts (0.002), the tick of the whole emulator."""
C2R = _BY_NAME["c2r"].initial
"""Resolver resolution [rad per count]: servo.c's c2r."""
T2C = (_BY_NAME["t2c_1"].initial, _BY_NAME["t2c_2"].initial)
"""Torque gains [D/A counts per N m]: servo.c's t2c_1, t2c_2."""
V2C = _BY_NAME["v2c"].initial
"""D/A counts per volt: servo.c's v2c."""


def _read_save_layouts() -> dict[int, tuple[str, ...]]:
    layouts = {}
    for mode in range(lib.SERVO_SAVE_MODES):
        words = [lib.servo_save_word(mode, n) for n in range(lib.servo_save_width(mode))]
        layouts[mode] = tuple(_BY_OFFSET[w] for w in words)
    return layouts


SAVE_LAYOUTS = _read_save_layouts()
"""savedata()'s values of each save mode, in order, from the C's own table."""


def _check(status: int, address: int) -> None:
    """The one place a C status code becomes a Python exception."""
    if status == lib.SERVO_OK:
        return
    if status == lib.SERVO_E_NO_VARIABLE:
        raise AddressError(f"no firmware variable at address 0x{address:08X} (map: {map_bounds()})")
    raise FirmwareError(f"{_STATUS.get(status, 'error')} (status {status}) at 0x{address:08X}")


def build_info() -> dict:
    """The firmware's source hash and build flags (what a replay must match)."""
    from nsklab.firmware._build import COMPILE_FLAGS

    here = os.path.dirname(os.path.abspath(__file__))
    digest = hashlib.sha256()
    for name in ("servo.c", "servo.h", "servo_vars.h"):
        path = os.path.join(here, name)
        if os.path.exists(path):
            with open(path, "rb") as f:
                digest.update(f.read())
    return {"source_sha256": digest.hexdigest(), "flags": COMPILE_FLAGS}


def map_bounds() -> str:
    last = VARIABLES[-1]
    return f"0x{BASE_ADDRESS:08X}..0x{last.address + last.count - 1:08X}"


def address_c() -> str:
    """The address map in the lab's ``address.c`` form."""
    return address_c_text(VARIABLES)


def write_address_c(path) -> None:
    """Write :func:`address_c` to `path` atomically."""
    write_atomically(path, address_c())


class Firmware:
    """One instance of the C firmware.

    Attributes are the seed's variables, reached by name (``fw["err1"]``), by
    word address (:meth:`peek`, :meth:`poke`) or, for tables, as numpy views
    (:meth:`table`).  Units are the seed's: positions in resolver counts
    (``c2r`` rad per count), outputs in D/A counts (``t2c_1``, ``t2c_2``
    counts per N m), errors in rad.
    """

    implementation = "c"

    def __init__(self) -> None:
        self._state = ffi.new("servo_state *")
        lib.servo_init(self._state)
        buffer = ffi.buffer(self._state)
        self._f32 = np.frombuffer(buffer, dtype=np.float32)
        self._i32 = np.frombuffer(buffer, dtype=np.int32)
        self._u32 = np.frombuffer(buffer, dtype=np.uint32)
        self._views = {"f": self._f32, "i": self._i32, "u": self._u32}

    # -- ticks ---------------------------------------------------------
    def tick(self, pos1: int, pos2: int) -> tuple[int, int]:
        """One ``control()`` call with the resolver counts (pos1, pos2);
        returns the D/A counts (u1, u2) it leaves."""
        state = self._state
        try:
            lib.servo_tick(state, pos1, pos2)
        except (TypeError, OverflowError):
            checked_count("pos1", pos1)
            checked_count("pos2", pos2)
            lib.servo_tick(state, int(pos1), int(pos2))
        return state.u1, state.u2

    def run(self, pos) -> np.ndarray:
        """n ticks in one C call: `pos` int array (n, 2) -> u int32 array (n, 2)."""
        pos32 = checked_positions(pos)
        out = np.empty_like(pos32)
        n = pos32.shape[0]
        if n:
            lib.servo_run(self._state, ffi.from_buffer("int32_t[]", pos32), ffi.from_buffer("int32_t[]", out), n)
        return out

    def reset(self) -> None:
        """Back to a fresh instance (static values, then init_control())."""
        lib.servo_init(self._state)

    def init_control(self) -> None:
        """The seed's init_control() alone."""
        lib.servo_init_control(self._state)

    # -- variables by name -----------------------------------------------
    @staticmethod
    def names() -> list[str]:
        """Every host-visible name, in address order."""
        return [v.name for v in VARIABLES]

    @staticmethod
    def variable(name: str) -> Variable:
        try:
            return _BY_NAME[name]
        except KeyError:
            raise unknown_name(name, _BY_NAME) from None

    def __getitem__(self, name: str):
        var = self.variable(name)
        view = self._views[var.kind]
        if var.count != 1:
            return view[var.offset : var.offset + var.count].copy()
        value = view[var.offset]
        return float(value) if var.kind == "f" else int(value)

    def __setitem__(self, name: str, value) -> None:
        var = self.variable(name)
        if var.count != 1:
            self.table(name)[:] = self._checked_table(var, value)
            return
        _check(lib.servo_poke(self._state, var.address, checked_value(var, value)), var.address)

    @staticmethod
    def _checked_table(var: Variable, value) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (var.count,):
            raise InputError(f"{var.name} holds {var.count} values; got shape {arr.shape}")
        return arr

    def table(self, name: str) -> np.ndarray:
        """A writable numpy view of the table `name` (TF_q1, TF_output, ...)."""
        var = self.variable(name)
        if var.count == 1:
            raise InputError(f"{name} is a scalar; read it as fw[{name!r}]")
        return self._views[var.kind][var.offset : var.offset + var.count]

    # -- variables by word address (GetFloat / PutFloat / PutInt) ---------
    @staticmethod
    def address(name: str) -> int:
        """The 32-bit word address of `name` (its first element)."""
        return Firmware.variable(name).address

    def peek(self, address: int) -> float | int:
        """The value at word `address` (GetFloat)."""
        out = ffi.new("double *")
        _check(lib.servo_peek(self._state, int(address), out), int(address))
        var = self._variable_at(int(address))
        return float(out[0]) if var.kind == "f" else int(out[0])

    def poke(self, address: int, value) -> None:
        """Write `value` at word `address`, in that variable's kind (PutFloat,
        PutInt).  An address outside the map raises AddressError and writes
        nothing."""
        address = int(address)
        var = self._variable_at(address)
        _check(lib.servo_poke(self._state, address, checked_value(var, value)), address)

    @staticmethod
    def _variable_at(address: int) -> Variable:
        offset = address - BASE_ADDRESS
        for var in VARIABLES:
            if var.offset <= offset < var.offset + var.count:
                return var
        raise AddressError(f"no firmware variable at address 0x{address:08X} (map: {map_bounds()})")

    # -- whole state ---------------------------------------------------
    def snapshot(self) -> bytes:
        """The whole state as bytes (little-endian words in address order)."""
        return bytes(ffi.buffer(self._state))

    def scalar_bytes(self) -> bytes:
        """The scalar words of :meth:`snapshot` (everything before the first
        array): cheap enough to compare after every tick."""
        return bytes(ffi.buffer(self._state, 4 * _N_SCALARS))

    def restore(self, data: bytes) -> None:
        """Load a :meth:`snapshot` (of this or the reference implementation)."""
        size = ffi.sizeof("servo_state")
        if len(data) != size:
            raise InputError(f"a firmware snapshot is {size} bytes; got {len(data)}")
        ffi.memmove(self._state, data, size)

    @property
    def faults(self) -> int:
        """Count of non-finite or out-of-range (int) conversions (VI_faults)."""
        return int(self._state.VI_faults)


__all__ = [
    "AddressError",
    "BASE_ADDRESS",
    "C2R",
    "Firmware",
    "FirmwareError",
    "LINK_LENGTHS",
    "InputError",
    "NSKLabError",
    "FirmwareLike",
    "OUTPUT_WORDS",
    "PTS",
    "SAVE_GUARD",
    "SAVE_LAYOUTS",
    "T2C",
    "TS",
    "V2C",
    "build_info",
    "checked_input",
    "VARIABLES",
    "Variable",
    "address_c",
    "write_address_c",
]
