"""N firmware instances in one compact array, ticked by one C call.

>>> from nsklab.firmware.batch import FirmwareBatch
>>> fb = FirmwareBatch(1000)                    # 1000 instances, each servo_init()
>>> fb["VF_kp1"] = np.linspace(1000, 3000, 1000) # a variable per instance, shape (N,)
>>> fb.load_rows(rows)                           # one table set, shared by all 1000
>>> u = fb.tick(pos)                             # pos (N, 2) counts -> u (N, 2) D/A counts

Memory (issue 22).  An instance is a ``servo_core`` (servo.h): its variables,
every word of the map but the big arrays, about 1 kB, packed one after the
other; and two pointers:

- to a **table set** (TF_q1 ... TF_ddq2, 6 x 2503 float32, 60 kB), shared by
  every instance that loaded the same rows (load_rows() keys the sets by
  their content), so a sweep's instances of one trajectory hold it once;
- to a **save buffer** (TF_output, 128 kB) only where the batch keeps what
  savedata() writes (``keep_saved``).  Without one, savedata() counts k as
  ever and stores nothing: every other bit, the torques included, is the same
  (nothing in control() reads TF_output back; tested).

A write into a table (by name, by address: a host's download of one word)
is copy-on-write: an instance whose set others share gets a copy of its own
first, so no other instance's table changes.  Each instance's bits equal
those of a separate :class:`Firmware` given the same inputs (the tests
compare them); :meth:`snapshot` gives its whole servo_state (TF_output all
zero where no buffer is kept).
"""

from __future__ import annotations

import hashlib
import numbers

import numpy as np

from nsklab.firmware import OUTPUT_WORDS, PTS, Firmware, FirmwareError, ffi, lib
from nsklab.firmware._common import FLT_MAX, INT32_MAX, INT32_MIN, UINT32_MAX, InputError, checked_value

_WORDS = ffi.sizeof("servo_state") // 4
_TABLES = ("TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2")
_TABLE_WORDS = int(lib.SERVO_TABLE_WORDS)
_FIRST_TABLE = Firmware.variable("TF_q1").offset  # map word of TF_q1[0]; the six tables follow it
_OUTPUT = Firmware.variable("TF_output").offset  # map word of TF_output[0]
_TAIL = _OUTPUT + OUTPUT_WORDS  # map word of the first variable after the big arrays
_CORE_WORDS = int(lib.servo_core_words())  # the variables of a core: map words [0, _FIRST_TABLE) and [_TAIL, end)
_CORE_STRIDE = ffi.sizeof("servo_core") // 4  # words from one core to the next (the variables, then pointers)
assert _CORE_WORDS == _FIRST_TABLE + _WORDS - _TAIL and ffi.sizeof("servo_core") % 4 == 0


class _TableSet:
    """One set of the six trajectory tables (float32 words in the map's
    order) and the number of instances bound to it; `key` its content's
    digest while load_rows() may hand it to others (None once written)."""

    __slots__ = ("words", "pointer", "users", "key")

    def __init__(self, words: np.ndarray, key: bytes | None):
        self.words = words
        self.pointer = ffi.cast("float *", ffi.from_buffer("float[]", words))
        self.users = 0
        self.key = key


def _digest(words: np.ndarray) -> bytes:
    return hashlib.blake2b(words.tobytes(), digest_size=20).digest()


class FirmwareBatch:
    """`n` independent firmware instances (units as :class:`Firmware`'s).

    `keep_saved`: keep a save buffer (TF_output) for every instance (True),
    none (False), or per instance ((N,) booleans)."""

    implementation = "c-batch"

    def __init__(self, n: int, keep_saved=True):
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise InputError(f"a batch needs a whole number of instances >= 1, got {n!r}")
        self.n = int(n)
        keep = np.broadcast_to(np.asarray(keep_saved, dtype=bool), (self.n,))
        self._cores = ffi.new("servo_core[]", self.n)
        buffer = ffi.buffer(self._cores)
        self._views = {
            "f": np.frombuffer(buffer, dtype=np.float32).reshape(self.n, _CORE_STRIDE),
            "i": np.frombuffer(buffer, dtype=np.int32).reshape(self.n, _CORE_STRIDE),
            "u": np.frombuffer(buffer, dtype=np.uint32).reshape(self.n, _CORE_STRIDE),
        }
        self._by_key: dict[bytes, _TableSet] = {}
        zero = self._set_of(np.zeros(_TABLE_WORDS, dtype=np.float32))
        self._sets: list[_TableSet] = [zero] * self.n
        zero.users = self.n
        self._outputs: list[np.ndarray | None] = [
            np.zeros(OUTPUT_WORDS, dtype=np.float32) if keep[j] else None for j in range(self.n)
        ]
        for j in range(self.n):
            lib.servo_core_init(self._cores + j)
            self._bind(j)
        self._pos = np.zeros((self.n, 2), dtype=np.int32)
        self._u = np.zeros((self.n, 2), dtype=np.int32)
        self._pos_c = ffi.from_buffer("int32_t[]", self._pos)
        self._u_c = ffi.from_buffer("int32_t[]", self._u)

    # -- ticks -----------------------------------------------------------------------
    def tick(self, pos) -> np.ndarray:
        """One control() call of every instance: `pos` (N, 2) resolver counts
        -> (N, 2) int32 D/A counts (a view, valid until the next tick)."""
        self._pos[:] = pos  # int64 counts outside int32 would wrap: the plant's counts fit
        lib.servo_tick_cores(self._cores, self.n, self._pos_c, self._u_c)
        return self._u

    # -- tables and buffers ------------------------------------------------------------
    def _bind(self, j: int) -> None:
        """Point instance j's core at its table set and its buffer (or NULL)."""
        out = self._outputs[j]
        out_c = ffi.NULL if out is None else ffi.cast("float *", ffi.from_buffer("float[]", out))
        lib.servo_core_bind(self._cores + j, self._sets[j].pointer, out_c)

    def _set_of(self, words: np.ndarray) -> _TableSet:
        """The shared set holding exactly `words` (a new one if none does)."""
        key = _digest(words)
        found = self._by_key.get(key)
        if found is None:
            found = self._by_key[key] = _TableSet(words, key)
        return found

    def _rebind(self, j: int, new: _TableSet) -> None:
        old = self._sets[j]
        if old is new:
            return
        old.users -= 1
        if old.users == 0 and old.key is not None:
            del self._by_key[old.key]  # nobody holds it: freed
        new.users += 1
        self._sets[j] = new
        self._bind(j)

    def _own_set(self, j: int) -> _TableSet:
        """Instance j's set, made its own before a write (copy-on-write): a
        copy if another instance shares it; taken out of the shared sets."""
        current = self._sets[j]
        if current.users > 1:
            self._rebind(j, _TableSet(current.words.copy(), None))
        elif current.key is not None:
            del self._by_key[current.key]
            current.key = None
        return self._sets[j]

    def _write_tables(self, start: int, values: np.ndarray, instances) -> None:
        """values (N, w) float32 into words [start, start + w) of the sets of
        `instances`: each instance's own copy if it shares, the result shared
        again by content (instances that end up with the same tables share them)."""
        made: dict[tuple, _TableSet] = {}  # (set before, values written) -> set after
        for j in instances:
            key = (id(self._sets[j]), values[j].tobytes())
            if key not in made:
                words = self._sets[j].words.copy()
                words[start : start + values.shape[1]] = values[j]
                made[key] = self._set_of(words)
            self._rebind(j, made[key])

    def load_rows(self, rows, mask=None) -> None:
        """Trajectory rows into TF_q1 ... TF_ddq2 of every instance (in
        `mask`): (m, 6) shared or (N, m, 6) one each; rows past m repeat row
        m-1 (as nsklab.traj.load_rows does for one firmware).  Instances given
        the same rows share one table set."""
        rows = np.asarray(rows, dtype=np.float32)
        if rows.ndim not in (2, 3) or rows.shape[-1] != 6 or rows.shape[-2] < 1 or (
                rows.ndim == 3 and rows.shape[0] != self.n):  # fmt: skip
            raise InputError(f"rows must be (m, 6) or ({self.n}, m, 6); got {rows.shape}")
        instances = range(self.n) if mask is None else np.flatnonzero(mask)
        if rows.ndim == 2:
            table = self._set_of(_table_words(rows))
            for j in instances:
                self._rebind(j, table)
            return
        made: dict[bytes, _TableSet] = {}
        for j in instances:
            key = rows[j].tobytes()
            if key not in made:
                made[key] = self._set_of(_table_words(rows[j]))
            self._rebind(j, made[key])

    def table(self, j: int, name: str) -> np.ndarray:
        """Instance j's table `name` (TF_q1 ... TF_ddq2, TF_output), read-only:
        write through batch[name] = ..., load_rows() or poke()."""
        var = self.variable(name)
        if name == "TF_output":
            out = self._output(j)
        elif name in _TABLES:
            start = var.offset - _FIRST_TABLE
            out = self._sets[j].words[start : start + var.count]
        else:
            raise InputError(f"{name} is not a table: read it as batch[{name!r}]")
        view = out.view()
        view.flags.writeable = False
        return view

    def _output(self, j: int) -> np.ndarray:
        out = self._outputs[j]
        if out is None:
            raise FirmwareError(f"instance {j} of the batch keeps no save buffer (keep_saved): TF_output was not kept")
        return out

    def keeps_saved(self, j: int) -> bool:
        """Whether instance j keeps what savedata() writes (a TF_output of its own)."""
        return self._outputs[j] is not None

    def table_sets(self) -> int:
        """How many distinct table sets the instances hold."""
        return len({id(s) for s in self._sets})

    # -- variables ---------------------------------------------------------------------
    variable = staticmethod(Firmware.variable)  # the one table, as a single Firmware reads it
    names = staticmethod(Firmware.names)

    def view(self, name: str) -> np.ndarray:
        """A writable (N,) view of a scalar (or (N, count) of User_Data,
        ft_data), in its kind.  The big arrays have none: see table()."""
        var = self.variable(name)
        at = lib.servo_core_word(var.offset)
        if at < 0:
            raise InputError(f"{name} is a table of the batch, shared or kept apart: read batch[{name!r}] "
                             f"or batch.table(j, {name!r})")  # fmt: skip
        view = self._views[var.kind][:, at : at + var.count]
        return view.reshape(self.n) if var.count == 1 else view

    def __getitem__(self, name: str) -> np.ndarray:
        """(N,) copy of a scalar (float32, int32 or uint32), (N, count) of a table."""
        if name in _TABLES or name == "TF_output":
            return np.stack([self.table(j, name) for j in range(self.n)])
        return self.view(name).copy()

    def _stored(self, name: str, value, shape) -> np.ndarray:
        """`value` broadcast to `shape` as servo_poke() stores it in `name`
        (a float32, or an integral value within 32 bits), or a clear error."""
        var = self.variable(name)
        x = np.broadcast_to(np.asarray(value), shape)
        if x.dtype.kind not in "iuf":
            raise TypeError(f"{name} takes numbers, not {x.dtype}")
        if var.kind == "f":
            x = x.astype(np.float64)
            with np.errstate(over="ignore"):
                stored = x.astype(np.float32)  # double -> float, as servo_poke() casts
            if np.any(np.isfinite(x) & (np.abs(x) > FLT_MAX)):  # as servo_poke() judges: the double (|x| <= FLT_MAX)
                raise InputError(f"{name} is a float32: a value is out of its range (|x| <= {FLT_MAX!r}, FLT_MAX)")
            return stored
        xf = x.astype(np.float64)
        if not np.all(np.isfinite(xf)) or np.any(xf != np.floor(xf)):
            raise InputError(f"{name} is an integer variable: every value must be a whole number")
        lo, hi = (INT32_MIN, INT32_MAX) if var.kind == "i" else (0, UINT32_MAX)
        if np.any(xf < lo) or np.any(xf > hi):
            raise InputError(f"{name} is a 32-bit {'int' if var.kind == 'i' else 'unsigned'}: a value is out of range")
        return x.astype(np.int64).astype(np.int32 if var.kind == "i" else np.uint32)

    def __setitem__(self, name: str, value) -> None:
        """Write a value to every instance, or (N,) values one each (a table:
        a shared (count,) row or (N, count)); stored as servo_poke() stores
        them (a float32, or an integral value within 32 bits)."""
        self.set(name, value)

    def get(self, name: str) -> np.ndarray:
        """(N,) copy of a scalar (the engine's call, as FirmwareGroup's)."""
        return self.view(name).copy()

    def set(self, name: str, values, mask=None) -> None:
        """Write `values` (one, or (N,); a table: (count,) or (N, count)) to
        the instances in `mask` (all: None), checked as servo_poke() checks
        them; the others keep theirs."""
        var = self.variable(name)
        shape = (self.n,) if var.count == 1 else (self.n, var.count)
        stored = self._stored(name, values, shape)
        instances = range(self.n) if mask is None else np.flatnonzero(mask)
        if name in _TABLES:
            self._write_tables(var.offset - _FIRST_TABLE, stored, instances)
        elif name == "TF_output":
            for j in instances:
                self._output(j)[:] = stored[j]
        elif mask is None:
            self.view(name)[...] = stored
        else:
            self.view(name)[mask] = stored[mask]

    def copy_scalar(self, target: str, source: str, mask=None) -> None:
        """target = source in each instance (in mask), converted as a host's
        PutFloat(target, GetFloat(source)) converts it."""
        src = self.view(source).astype(np.float64)
        self.set(target, src, mask)

    def instance_scalar(self, j: int, name: str):
        """Instance j's scalar `name` (a Python number)."""
        return self.view(name)[j].item()

    def instance(self, j: int, later: bool = False):
        """Instance j as a Firmware of its own (a copy of its state now).
        `later`: made on first use instead (a sweep's rows read none of it,
        so its results hold no 187 kB state each) from the variables as they
        are now and the tables and buffer as they are then: for a batch
        that is done (run_batch's)."""
        if later:
            return _FirmwareLater(self, j)
        fw = Firmware()
        fw.restore(self.snapshot(j))
        return fw

    # -- variables by word address (GetFloat / PutFloat / PutInt) -------------------------
    def peek(self, j: int, address: int) -> float | int:
        """Instance j's value at word `address` (GetFloat)."""
        var = Firmware._variable_at(int(address))  # AddressError outside the map
        element = int(address) - Firmware.address(var.name)
        if var.name in _TABLES:
            value = self._sets[j].words[var.offset - _FIRST_TABLE + element]
        elif var.name == "TF_output":
            value = self._output(j)[element]
        else:
            value = self._views[var.kind][j, lib.servo_core_word(var.offset + element)]
        return float(value) if var.kind == "f" else int(value)

    def poke(self, j: int, address: int, value) -> None:
        """Write `value` at instance j's word `address`, in that variable's
        kind (PutFloat, PutInt).  A table word is copy-on-write: no other
        instance's table changes.  Outside the map: AddressError, nothing written."""
        var = Firmware._variable_at(int(address))
        element = int(address) - Firmware.address(var.name)
        stored = self._stored(var.name, checked_value(var, value), (1,))[0]
        if var.name in _TABLES:
            self._own_set(j).words[var.offset - _FIRST_TABLE + element] = stored
        elif var.name == "TF_output":
            self._output(j)[element] = stored
        else:
            self._views[var.kind][j, lib.servo_core_word(var.offset + element)] = stored

    # -- whole instances -----------------------------------------------------------------
    def snapshot(self, j: int, core=None) -> bytes:
        """Instance j's whole state, as Firmware.snapshot() gives it (TF_output
        all zero where the instance keeps no buffer); `core`: its variables'
        words taken earlier."""
        words = np.zeros(_WORDS, dtype=np.uint32)
        core = self._views["u"][j] if core is None else core
        words[:_FIRST_TABLE] = core[:_FIRST_TABLE]
        words[_TAIL:] = core[_FIRST_TABLE:_CORE_WORDS]
        words[_FIRST_TABLE:_OUTPUT] = self._sets[j].words.view(np.uint32)
        if self._outputs[j] is not None:
            words[_OUTPUT:_TAIL] = self._outputs[j].view(np.uint32)
        return words.tobytes()

    def restore(self, j: int, data: bytes) -> None:
        """Load a Firmware (or batch instance) snapshot into instance j: its
        tables shared with the instances that hold the same; a buffer made
        for it if the snapshot saved something and it kept none."""
        if len(data) != 4 * _WORDS:
            raise InputError(f"a firmware snapshot is {4 * _WORDS} bytes; got {len(data)}")
        words = np.frombuffer(data, dtype=np.uint32)
        core = self._views["u"][j]
        core[:_FIRST_TABLE] = words[:_FIRST_TABLE]
        core[_FIRST_TABLE:_CORE_WORDS] = words[_TAIL:]
        tables = words[_FIRST_TABLE:_OUTPUT]
        if not np.array_equal(tables, self._sets[j].words.view(np.uint32)):
            self._rebind(j, self._set_of(tables.view(np.float32).copy()))
        saved = words[_OUTPUT:_TAIL]
        if self._outputs[j] is None and saved.any():
            self._outputs[j] = np.zeros(OUTPUT_WORDS, dtype=np.float32)
            self._bind(j)
        if self._outputs[j] is not None:
            self._outputs[j].view(np.uint32)[:] = saved

    @property
    def faults(self) -> np.ndarray:
        """(N,) VI_faults of each instance."""
        return self["VI_faults"].astype(np.int64)

    @property
    def bytes_per_instance(self) -> float:
        """Bytes of the batch's firmware state per instance [B]: the cores,
        every distinct table set once, the buffers kept, over N."""
        sets = {id(s): s.words.nbytes for s in self._sets}
        buffers = sum(out.nbytes for out in self._outputs if out is not None)
        return (ffi.sizeof(self._cores) + sum(sets.values()) + buffers) / self.n


class _FirmwareLater:
    """FirmwareBatch.instance(j, later=True): a Firmware made on first use."""

    implementation = Firmware.implementation

    def __init__(self, batch: FirmwareBatch, j: int):
        self._source = (batch, j, batch._views["u"][j, :_CORE_WORDS].copy())
        self._fw: Firmware | None = None

    def _firmware(self) -> Firmware:
        if self._fw is None:
            batch, j, core = self._source
            self._fw = Firmware()
            self._fw.restore(batch.snapshot(j, core))
            self._source = None
        return self._fw

    def __getattr__(self, name: str):
        return getattr(self._firmware(), name)

    def __getitem__(self, name: str):
        return self._firmware()[name]

    def __setitem__(self, name: str, value) -> None:
        self._firmware()[name] = value


def _table_words(rows: np.ndarray) -> np.ndarray:
    """The six tables' words of (m, 6) float32 rows: column c in TF_c's
    first m rows, its last row repeated to the end (nsklab.traj.load_rows)."""
    m = min(rows.shape[0], PTS)
    words = np.empty((6, PTS), dtype=np.float32)
    words[:, :m] = rows[:m].T
    words[:, m:] = rows[m - 1 : m].T
    return words.reshape(-1)
