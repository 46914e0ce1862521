"""`rpl sweep SPEC.toml --out DIR`: many experiments, in lock-step batches.

The spec (TOML):

    [base]                      # an experiment: the keys of `rpl run`
    controller = "ACD"
    cycles = 2
    [grid]                      # a full factorial of lists
    controller = ["ACD", "ACS"]
    "plant.payload" = [0, 5, 10]
    "Fc1" = {scale = [0.5, 1, 2]}      # times the seed's value (the firmware's Fc1 here)
    [random]                    # n seeded draws
    n = 100
    seed = 1
    "plant.lugre.link1.fs" = {uniform = [5, 15]}
    "plant.p1" = {normal = [3.4, 0.1]}
    "Fs1" = {loguniform = [5, 20]}
    friction = {choice = ["lugre", "dahl"]}

Names are those of `rpl run --set` (`rpl run --list-parameters`), and
controller, traj, payload, friction, cycles, save_mode.  The points are the
grid's, each crossed with every random draw when both are given.  Points
are grouped into batches that share a timeline, cut into chunks of at most
`chunk` instances (memory: about 180 kB an instance, the firmware's state),
and run in-process or on `workers` local processes; every instance's figures
are those of its single run, whatever the chunking or the engine, so the CSV
is the same bit for bit.

Writes DIR/results.csv (one row a point: the axis values, then norm1 norm2
max1 max2 [rad, over the saved cycles that ran], saturated [D/A values the
drives clipped, as NSKArm.saturations counts them], VI_faults [the firmware's fault counter],
status [ok, or the tick of a safety stop]) and DIR/sweep.json (the spec,
the versions, the seeds, wall time and instance-ticks per second).
`rpl sweep --show DIR ROW` prints the `rpl run` command of one row.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import re
import shlex
import signal
import sys
import threading
import time
from concurrent.futures import CancelledError, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np

from nsklab.firmware import InputError
from nsklab.host import tomlinput
from nsklab.host.batch import outputs, placement
from nsklab.host.batch.spec_values import SweepError, axis_label, check, check_extra, check_numbers, kind_of
from nsklab.host.core.experiment import run_batch, shape_key, trajectory_rows
from nsklab.host.core.parameters import EXPERIMENT, PARAMETERS, canonical, checked
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.interrupts import InterruptedAfter, default_stop_signals, held_sigint
from nsklab.traj import LabFileError, safefile
from nsklab.traj.atomic import check_replaceable, make_folder, write_text

RESULT_COLUMNS = ("norm1", "norm2", "max1", "max2", "saturated", "VI_faults", "status")
BASE_EXTRA = ("set", "stages", "friction_params", "plant_friction")
"""[base] takes every parameter of the table (rpl run's options, by the same
names: nsklab.host.core.parameters) and these."""
DRAWS = ("uniform", "normal", "loguniform", "choice")
DEFAULT_CHUNK = 1000  # instances in flight: about 190 MB of firmware state
CHUNK_LIMIT = 10 * DEFAULT_CHUNK  # --chunk at most: about 1.9 GB a worker where every row saves


def seed_value(name: str) -> float:
    """The seed's value of a parameter, for {scale = [...]}: its default in
    the parameter table (a firmware variable's initial value, the plant's)."""
    try:
        p = PARAMETERS[canonical(name)]
    except ValueError as exc:
        raise SweepError(f"{name}: {exc}") from None
    if isinstance(p.default, bool) or not isinstance(p.default, (int, float)):
        raise SweepError(f"{name}: no seed value to scale (scale applies to numeric parameters)")
    return float(p.default)


def _linked(name: str) -> list[str]:
    """The names of a linked axis: "Fc1 Fs1 inv_vs1" scales the three together."""
    return name.split()


def _factors(name: str, scale: list, where: str) -> list[float]:
    """The factors of {scale = [...]}: numbers, at least one (none: no points),
    for names that have a seed value."""
    label = f"{where}: [grid] {axis_label(name)}"
    if not scale:
        raise SweepError(f"{label}: an empty list (scale = [] gives no points)")
    check_numbers(scale, label, "scale takes numbers")
    for single in _linked(name):
        try:
            seed_value(single)
        except SweepError as exc:
            raise SweepError(f"{where}: [grid] {exc}") from None
    return [float(k) for k in scale]


def _axis(name: str, value, where: str = "sweep") -> list:
    label = f"{where}: [grid] {axis_label(name)}"
    scaled = isinstance(value, dict) and set(value) == {"scale"} and isinstance(value["scale"], list)
    if len(_linked(name)) > 1:  # a linked axis: one factor for several names
        if not scaled:
            raise SweepError(f"{label}: names linked in one axis take {{scale = [...]}}")
        return _factors(name, value["scale"], where)
    if isinstance(value, list):
        if not value:
            raise SweepError(f"{label}: an empty list")
        for v in value:
            check(name, v, label, in_list=True)
        return value
    if scaled:
        return [seed_value(name) * k for k in _factors(name, value["scale"], where)]
    raise SweepError(f"{label}: give a list of values, or {{scale = [...]}}")


def _draw(name: str, how: dict, rng: np.random.Generator, n: int, where: str = "sweep") -> list:
    label = f"{where}: [random] {name}"
    if not isinstance(how, dict) or len(how) != 1 or next(iter(how)) not in DRAWS:
        raise SweepError(f"{label}: give one of {', '.join(f'{{{d} = [...]}}' for d in DRAWS)}")
    kind, args = next(iter(how.items()))
    if not isinstance(args, list) or (kind != "choice" and len(args) != 2) or (kind == "choice" and not args):
        raise SweepError(f"{label}: {kind} takes {'a list of choices' if kind == 'choice' else '[a, b]'}")
    if kind == "choice":
        for v in args:
            check(name, v, label, in_list=True)
    else:
        check_numbers(args, label, f"{kind} takes two numbers")
    if kind in ("uniform", "normal"):
        a, b = float(args[0]), float(args[1])
        wide = kind == "uniform" and not math.isfinite(b - a)  # numpy's draw overflows
        if not (math.isfinite(a) and math.isfinite(b)) or (a > b if kind == "uniform" else b < 0) or wide:
            need = (
                "uniform needs finite a <= b, b - a finite"
                if kind == "uniform"
                else "normal needs a finite mean and sigma >= 0"
            )
            raise SweepError(f"{label}: {need}, got {args}")
        return (rng.uniform(a, b, n) if kind == "uniform" else rng.normal(a, b, n)).tolist()
    if kind == "loguniform":
        lo, hi = float(args[0]), float(args[1])
        if not 0 < lo < hi < math.inf:  # log(inf) would reach numpy's uniform as an overflow
            raise SweepError(f"{label}: loguniform needs finite 0 < a < b, got {args}")
        return np.exp(rng.uniform(math.log(lo), math.log(hi), n)).tolist()
    return [args[int(k)] for k in rng.integers(0, len(args), n)]


SPEC_BYTES = safefile.MIB  # a spec is a few lines; its [grid] lists a few thousand values at most


def _refuse_huge_ints(spec: dict, where) -> dict:
    """`spec`, unless it holds a whole number beyond a float's range (TOML
    reads up to 4300 digits; every value of a spec is used as a float
    somewhere): refused naming its key, for every key alike."""
    stack = [(spec, "")]
    while stack:  # iterative: a spec may nest deep
        item, key = stack.pop()
        if isinstance(item, dict):
            stack += [(v, f"{key}.{k}" if key else str(k)) for k, v in item.items()]
        elif isinstance(item, list):
            stack += [(v, f"{key}[{n}]") for n, v in enumerate(item)]
        elif isinstance(item, int) and not isinstance(item, bool) and abs(item) > 10**308:
            raise SweepError(f"{where}: {key}: a whole number of {len(str(abs(item)))} digits, beyond a float's range")
    return spec


def load_spec(path) -> dict:
    """The TOML spec at `path`: a regular file of at most SPEC_BYTES."""
    try:
        text = safefile.read_text(path, SPEC_BYTES, what="a sweep spec")
    except LabFileError as exc:
        raise SweepError(str(exc)) from None
    spec = tomlinput.loads(text, path, "spec", SweepError)
    return _refuse_huge_ints(spec, path)


def _table(section, name: str, where: str) -> dict:
    if not isinstance(section, dict):
        raise SweepError(f"{where}: [{name}]: takes a table ([{name}] or {name} = {{...}}), got {kind_of(section)}")
    return section


def base_of(keys: dict, where: str = "sweep", workdir=".") -> ExperimentSpec:
    """The [base] table as an ExperimentSpec: rpl run's parameters by their
    names, `set = {NAME = VALUE}`, `stages = [...]`, and `friction_params`,
    `plant_friction` (files, as rpl run's options)."""
    keys = {k.replace("-", "_"): v for k, v in _table(keys, "base", where).items()}
    extra = {k: keys.pop(k) for k in BASE_EXTRA if k in keys}
    for key, value in extra.items():
        check_extra(key, value, f"{where}: [base]")
    pairs = []
    for name, value in keys.items():
        try:
            name = canonical(name)
        except ValueError:
            raise SweepError(
                f"{where}: [base] {name} is not a key of rpl run (the parameters of rpl run "
                "--list-parameters, and set, stages, friction_params, plant_friction)"
            ) from None
        check(name, value, f"{where}: [base] {name}")
        pairs.append((name, value))
    for key in ("traj", *FILE_KEYS[1:]):  # a file a spec names is in --workdir: no absolute path, no '..'
        name = keys.get(key) if key == "traj" else extra.get(key)
        if (
            isinstance(name, str)
            and name not in ("sin", "circle")
            and (os.path.isabs(name) or ".." in Path(name).parts)
        ):
            raise SweepError(
                f"{where}: [base] {key} = {name!r}: name a file inside --workdir (no absolute path, no '..')"
            )
    sets = extra.get("set", {})
    for name, value in sets.items():
        check(name, value, f"{where}: [base.set] {name}")
    stages = extra.get("stages", [])
    if not isinstance(stages, list) or not all(isinstance(x, str) for x in stages):
        raise SweepError(f'{where}: [base] stages is a list of declarations, e.g. ["ResolverOffset(link=1, counts=9)"]')
    from nsklab.host.identify.files import firmware_settings, plant_settings, read_lugre

    def lugre(key):  # a file of --workdir, a symlink out of it refused as '..' is
        try:
            return read_lugre(safefile.named_input(str(extra[key]), workdir, f"{where}: [base] {key} ="), workdir)
        except LabFileError as exc:  # the ninth probe: "rpl: ./pf.json:1: not valid JSON", naming no spec
            said = str(exc)
            named = f"{where}: [base] {key} = "
            raise SweepError(said if said.startswith(named) else named + said) from None

    files = []
    if "plant_friction" in extra:
        files += plant_settings(lugre("plant_friction"))
    if "friction_params" in extra:
        files += firmware_settings(lugre("friction_params"))
    try:
        spec = ExperimentSpec(stages=tuple(stages)).with_settings(pairs + files + list(sets.items()))
    except (TypeError, ValueError) as exc:
        raise SweepError(f"{where}: [base]: {' '.join(str(exc).split())}") from None
    return spec


def points_of(spec: dict, where: str = "sweep", workdir=".") -> tuple[ExperimentSpec, list[str], list[tuple]]:
    """(the base experiment, the axis names, one tuple of values a point);
    every value checked as the parameter table takes it, before any point runs."""
    unknown = set(spec) - {"base", "grid", "random"}
    if unknown:
        raise SweepError(f"{where}: unknown section(s) {sorted(unknown)}: use [base], [grid], [random]")
    base = base_of(spec.get("base", {}), where, workdir)
    grid = _table(spec.get("grid", {}), "grid", where)
    random = dict(_table(spec.get("random", {}), "random", where))
    n_draws = random.pop("n", 0 if not random else None)
    seed = random.pop("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"{where}: [random] seed: takes a whole number >= 0, got {kind_of(seed)}")
    varied: dict = {}  # canonical name -> where the spec varies it
    for name, place in (*[(n, f"[grid] {key!r}") for key in grid for n in _linked(key)],
                        *[(n, f"[random] {n}") for n in random]):  # fmt: skip
        try:
            known = canonical(name)
        except ValueError:
            raise SweepError(f"{where}: {name} is not a parameter (rpl run --list-parameters lists them)") from None
        if known in varied:  # the fourth probe: in [grid] and [random], the grid's values went unused, silently
            raise SweepError(f"{where}: {name} is varied twice ({varied[known]} and {place}): each parameter takes "
                             "its values from one place")  # fmt: skip
        varied[known] = place
    axes = list(grid)
    try:
        values = [_axis(name, grid[name], where) for name in axes]
    except SweepError:
        raise
    except (TypeError, ValueError) as exc:
        raise SweepError(f"{where}: [grid]: {' '.join(str(exc).split())}") from None
    for name, vs in zip(axes, values):
        _check_values(name, vs, where)
    grid_points = list(itertools.product(*values)) if axes else [()]
    if not random and n_draws:  # n (or a seed) with nothing to draw: said, not run as one point
        raise SweepError(f"{where}: [random] n = {n_draws} but no parameter to draw: add one (e.g. Fc1 = "
                         "{uniform = [0.5, 2.0]}) or leave [random] out")  # fmt: skip
    if random:
        if n_draws is None:
            raise SweepError(f"{where}: [random] needs n, a whole number of draws >= 1")
        if not isinstance(n_draws, int) or isinstance(n_draws, bool) or n_draws < 1:
            raise SweepError(f"{where}: [random] n: takes a whole number of draws >= 1, got {kind_of(n_draws)}")
        rng = np.random.default_rng(seed)
        try:
            columns = [_draw(name, random[name], rng, n_draws, where) for name in random]
        except SweepError:
            raise
        except (TypeError, ValueError, OverflowError) as exc:
            raise SweepError(f"{where}: [random]: {' '.join(str(exc).split())}") from None
        for name, vs in zip(random, columns):
            _check_values(name, vs, where)
        draws = list(zip(*columns))
        axes += list(random)
        grid_points = [g + d for g in grid_points for d in draws]
    return base, axes, grid_points


def _check_values(axis: str, values, where: str) -> None:
    """Each value of an axis as the parameter table takes it (NaN, inf, out of range refused)."""
    names = _linked(axis)
    for value in set(v for v in values if not isinstance(v, (list, dict))):
        for name in names:
            try:
                checked(name, seed_value(name) * float(value) if len(names) > 1 else value)
            except (TypeError, ValueError) as exc:
                raise SweepError(f"{where}: {axis} = {value!r}: {exc}") from None


def spec_of(base: ExperimentSpec, axes: list[str], point: tuple) -> ExperimentSpec:
    pairs = []
    for axis, value in zip(axes, point):
        names = _linked(axis)
        if len(names) > 1:  # the factor times each name's seed value
            pairs += [(name, seed_value(name) * float(value)) for name in names]
        elif axis == "faults":  # an axis of faults adds to [base]'s, it does not replace them
            pairs.append(("faults", tuple(base.faults) + tuple(checked("faults", value))))
        else:
            pairs.append((axis, value))
    return base.with_settings(pairs)


def _run_chunk(payload) -> tuple[list[tuple], dict]:
    """One chunk (in this process, a worker or a Dask worker): its rows, in
    order; with a records folder, each row's upload set (aaact.c, aaaref.c,
    the sidecar, the record) in records/row-NNNNN/, replayable with rpl replay."""
    base, axes, points, workdir, records, rows = payload
    kill_once = os.environ.get("NSKLAB_SWEEP_KILL_ONCE")  # tests: this worker dies the first time, mid-sweep
    if kill_once and not os.path.exists(kill_once):
        with open(kill_once, "w"):
            pass
        os._exit(1)
    files = records is not None  # a row without files reads nothing saved: no save buffers then
    results, timing = run_batch([spec_of(base, axes, p) for p in points], workdir, records=files, keep_saved=files)
    if any(r.interrupted for r in results):  # Ctrl-C in this process: the chunk is not done, nor kept as done
        raise KeyboardInterrupt
    if records is not None:
        from nsklab.host.lab.pc import write_run_files

        for n, result in zip(rows, results):
            folder = Path(records) / record_folder(n)
            for place in (Path(records), folder):  # never written through a symlink, never outside DIR/records
                safefile.check_folder_for_writing(place, inside_of=Path(records).parent)
            make_folder(records)
            outputs.write_row(folder, lambda staging, r=result: write_run_files(r, staging / "aaact.c"))  # one set
    return [tuple(r.row[c] for c in RESULT_COLUMNS) for r in results], timing


def record_folder(row: int) -> str:
    """The folder of row `row`'s record under DIR/records."""
    return f"row-{row:05d}"


def _point_label(axes: list[str], point: tuple) -> str:
    """A point as a refusal names it: `axis = value, ...`, or [base] for a sweep of one point."""
    return ", ".join(f"{axis_label(a)} = {v!r}" for a, v in zip(axes, point)) or "[base]"


def _checked_point(base: ExperimentSpec, axes: list[str], point: tuple, where) -> ExperimentSpec:
    """The point's spec, checked as one experiment before anything runs: an
    experiment at all, its plant an arm, the sine's shape only with the sine."""
    spec = _point_spec(base, axes, point, where)
    return _shape_checked(_plant_checked(spec, axes, point, where), axes, point, where)


def _plant_checked(spec: ExperimentSpec, axes: list[str], point: tuple, where) -> ExperimentSpec:
    """`spec`, its plant buildable (each plant value is checked alone by the
    parameter table; an arm is also one whose M(q) is positive definite for
    every q, a rule of p1, p2, p3 together) -- else one line naming the
    point, before anything runs."""
    if spec.plant_settings():
        try:
            spec.arm_kwargs()
        except (InputError, ValueError) as exc:
            raise SweepError(
                f"{where}: the point {_point_label(axes, point)} is no arm: {' '.join(str(exc).split())}"
            ) from None
    return spec


def _point_spec(base: ExperimentSpec, axes: list[str], point: tuple, where) -> ExperimentSpec:
    """spec_of the point, or one line naming the spec and the point (a value
    the table takes that makes no experiment: a controller flag of no law)."""
    try:
        return spec_of(base, axes, point)
    except ValueError as exc:
        raise SweepError(
            f"{where}: the point {_point_label(axes, point)} is not an experiment: {' '.join(str(exc).split())}"
        ) from None


def _shape_checked(spec: ExperimentSpec, axes: list[str], point: tuple, where) -> ExperimentSpec:
    """`spec`, unless it gives amp or freq (the sine's shape) with another
    trajectory -- refused, as rpl run refuses them, not ignored: the row's
    --show would be a command rpl run refuses."""
    if spec.traj != "sin":
        given = [p.name for p in EXPERIMENT if p.name in ("amp", "freq") and getattr(spec, p.field) != p.default]
        if given:
            raise SweepError(f"{where}: the point {_point_label(axes, point)}: {' and '.join(given)} shape the sine "
                             f"(traj = \"sin\"); traj = {spec.traj!r} has its own shape: leave them out")  # fmt: skip
    return spec


def _row_facts(spec) -> tuple:
    """What the parent keeps of a point's spec: its timeline shape, faults and
    stages (not the spec: a sweep may have millions of points)."""
    return shape_key(spec), spec.faults, spec.stages


def _chunks(facts, chunk: int) -> list[list[int]]:
    """Indices of the points grouped by timeline shape (`facts`: _row_facts
    of each), then cut into chunks (the same list for the same spec and
    chunk size: chunk files are named by their place in it)."""
    groups: dict = {}
    for i, f in enumerate(facts):
        groups.setdefault(f[0], []).append(i)
    out = []
    for indices in groups.values():
        out += [indices[at : at + chunk] for at in range(0, len(indices), chunk)]
    return out


FILE_KEYS = ("traj", "friction_params", "plant_friction")  # spec keys whose values name files (relative to workdir)
FILE_BYTES = safefile.GIB  # a file a spec names, hashed in pieces


def _named_files(spec, workdir) -> dict[str, str]:
    """The sha256 of every file the spec names (traj files and the
    traj.tra.json beside them, friction parameters), by name; "missing"
    for one that is not there (the run itself refuses it)."""
    from nsklab.traj.tra import points_name

    names: set[str] = set()

    def walk(node, key=None):
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, key if k in (*DRAWS, "scale") else k)
        elif isinstance(node, list):
            for v in node:
                walk(v, key)
        elif isinstance(node, str) and key in FILE_KEYS and not (key == "traj" and node in ("sin", "circle")):
            names.add(node)

    walk(spec)
    digests = {}
    for name in sorted(names):
        for member, where in ((name, Path(workdir) / name), (points_name(name), Path(workdir) / points_name(name))):
            if os.path.lexists(where):
                try:
                    digests[member] = safefile.sha256_of(safefile.named_input(member, workdir, "the sweep spec's"),
                                                         FILE_BYTES, workdir, "a file a sweep names")  # fmt: skip
                except LabFileError as exc:
                    raise SweepError(f"{exc} (named by the sweep spec)") from None
            elif member == name:
                digests[member] = "missing"
    return digests


def _spec_hash(spec: dict, chunk: int, workdir=".") -> str:
    """The key of a sweep's chunks: the spec, the chunk size, the sha256 of
    every file the spec names, and the emulator's version and firmware
    source: a chunk of any other is not this sweep's."""
    from nsklab.firmware import build_info
    from nsklab.host.lab.record import emulator_version

    text = json.dumps({"spec": spec, "chunk": chunk, "files": _named_files(spec, workdir),
                       "emulator": emulator_version(), "firmware": build_info()["source_sha256"]},
                      sort_keys=True, default=str)  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _chunk_digest(key: str, n: int, rows, timing) -> str:
    """A chunk file's own sha256: its sweep's key, its place `n` in the
    sweep's chunk list (a chunk moved to another's name is not that chunk:
    the final probe swapped 00000.json and 00001.json, and --resume put each
    one's rows on the other's points), its rows and timing."""
    body = {"key": key, "chunk": n, "rows": rows, "timing": timing}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


_STOPPED = re.compile(r"stopped at tick [0-9]{1,12}")
ROW_FIGURE_LIMIT = 1e12  # rad: a 2-norm of errors within pi (the safety rule) over 10^20 ticks; a max within pi


def _row_fault(row) -> str | None:
    """What makes `row` (a chunk file's list) no row a run gives, or None:
    RESULT_COLUMNS in order, the four figures numbers (finite and >= 0 unless
    the run stopped: a safety stop may leave a non-finite one), the two
    counts whole numbers >= 0, the status 'ok' or 'stopped at tick N'.  A
    chunk whose sha256 matches may still hold anything (its digest is
    integrity, not authentication): its rows are checked before reuse."""
    if not isinstance(row, list) or len(row) != len(RESULT_COLUMNS):
        return f"{len(row) if isinstance(row, list) else 'not a list of'} values, not {len(RESULT_COLUMNS)}"
    *figures, saturated, faults, status = row
    if not isinstance(status, str) or not (status == "ok" or _STOPPED.fullmatch(status)):
        return f"status {status!r}"
    for name, value in zip(RESULT_COLUMNS, figures):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{name} {value!r} is no number"
        if isinstance(value, int) and abs(value) > ROW_FIGURE_LIMIT:
            return f"{name} {value!r} is beyond any run's"
        if math.isfinite(value) and not 0 <= value <= ROW_FIGURE_LIMIT:
            return f"{name} {value!r} is beyond any run's (0 to {ROW_FIGURE_LIMIT:g} rad)"
        if status == "ok" and not math.isfinite(value):
            return f"{name} {value!r} in a run that did not stop"
    for name, value in (("saturated", saturated), ("VI_faults", faults)):
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**63:
            return f"{name} {value!r} is no count"
    return None


def _is_file_not_link(path: Path) -> bool:
    return os.path.lexists(path) and not os.path.islink(path) and not os.path.isdir(path)


def _is_chunk_file(path: Path, folder: Path) -> bool:
    """Whether `path` is a chunk file as _Chunks writes them (a JSON object of
    its four keys; read with a chunk's bound), whatever its sweep."""
    try:
        data = safefile.read_json(path, 64 * safefile.KIB + 512 * CHUNK_LIMIT, 4, folder, "a chunk file")
    except LabFileError:
        return False
    return isinstance(data, dict) and set(data) == {"key", "rows", "timing", "sha256"}


CHUNK_START = b'{"key": "'  # how every chunk file _Chunks.write writes begins


def _begins_as_a_chunk(path: Path) -> bool:
    """Whether `path` (a regular file) begins as a chunk file does, or is
    empty: a chunk written but cut short (a full disk, a crash before its
    data reached the disk), which --resume recomputes."""
    try:
        return safefile.read_head(path, len(CHUNK_START), path.parent) in (CHUNK_START, b"")
    except (OSError, LabFileError):
        return False


class _Chunks:
    """DIR/chunks/NNNNN.json: a finished chunk's rows, written atomically as
    it finishes (Ctrl-C or a lost worker keeps it), with the sweep's key and
    the sha256 of its own content, read back by --resume only when both
    match: a truncated, edited or foreign chunk is recomputed, and said so
    (`stale`).  A chunks folder that is a symlink, or holds one, is refused:
    nothing is deleted or written through a link."""

    def __init__(self, out: Path, key: str, resume: bool):
        self.folder = out / "chunks"
        self.key = key
        self.stale: list[str] = []
        try:
            safefile.check_folder_for_writing(self.folder)
        except LabFileError as exc:
            raise SweepError(str(exc)) from None
        if self.folder.exists():
            links = sorted(p.name for p in self.folder.iterdir() if p.is_symlink())
            if links:
                raise SweepError(f"{self.folder / links[0]}: is a symlink; a sweep's chunks are its own files "
                                 "(remove the link, or give another --out)")  # fmt: skip
        if not resume and self.folder.exists():
            # chunk files only (placement.check_own_files refused any other name), and each one a chunk: a user's
            # file under a chunk's name (even the spec being read) is refused, never deleted (the fifth probe)
            olds = [old for old in self.folder.iterdir() if placement.own_chunk_name(old.name)]
            for old in olds:
                if not _is_chunk_file(old, self.folder):
                    raise SweepError(f"{old}: is no chunk of a sweep (a sweep replaces only its own chunks): move it, "
                                     "or give another --out")  # fmt: skip
            for old in olds:
                old.unlink()
        elif resume and self.folder.exists():  # a chunk cut short is recomputed; a user's file is never replaced
            for old in sorted(self.folder.iterdir()):  # (the eighth probe: "my notes" there were, as "truncated")
                if placement.own_chunk_name(old.name) and not _is_chunk_file(old, self.folder) and not (
                        _begins_as_a_chunk(old)):  # fmt: skip
                    raise SweepError(f"{old}: is no chunk of a sweep (a sweep replaces only its own chunks): move "
                                     "it, or give another --out")  # fmt: skip
        make_folder(self.folder)

    def path(self, n: int) -> Path:
        return self.folder / f"{n:05d}.json"

    def done(self, n: int, size: int):
        path = self.path(n)
        if not os.path.lexists(path):
            return None
        try:
            data = safefile.read_json(path, 64 * safefile.KIB + 512 * size, 4, self.folder, "a chunk file")
        except LabFileError:
            self.stale.append(f"{path.name} unreadable or truncated")
            return None
        if not isinstance(data, dict) or set(data) != {"key", "rows", "timing", "sha256"}:
            self.stale.append(f"{path.name} not a chunk file")
            return None
        if data["sha256"] != _chunk_digest(data["key"], n, data["rows"], data["timing"]):
            self.stale.append(f"{path.name} edited, truncated or another chunk's (its sha256 differs)")
            return None
        if data["key"] != self.key:
            self.stale.append(f"{path.name} from another spec, chunk size, emulator or version of a file it names")
            return None
        rows = data["rows"]
        if not isinstance(rows, list) or len(rows) != size:
            self.stale.append(f"{path.name} holds {len(rows) if isinstance(rows, list) else 'no'} rows, not {size}")
            return None
        for n, row in enumerate(rows):
            wrong = _row_fault(row)
            if wrong:
                self.stale.append(f"{path.name}: its row {n} is no run's row ({wrong})")
                return None
        return [tuple(r) for r in rows], data["timing"]

    def write(self, n: int, rows, timing) -> None:
        rows = [list(r) for r in rows]
        digest = _chunk_digest(self.key, n, rows, timing)
        write_text(self.path(n), json.dumps({"key": self.key, "rows": rows, "timing": timing, "sha256": digest}) + "\n")

    def report(self) -> str | None:
        """One line on the chunks --resume did not trust, or None."""
        if not self.stale:
            return None
        shown = "; ".join(self.stale[:3]) + (f"; and {len(self.stale) - 3} more" if len(self.stale) > 3 else "")
        return f"rpl sweep: --resume recomputes {len(self.stale)} chunk(s) of {self.folder}: {shown}"


def _what_is_kept(finished: int, folder) -> str:
    """What a lost sweep keeps, and the command that goes on (the ninth
    probe: "the 0 points finished are kept in o/chunks", a folder the sweep
    had just removed)."""
    if finished == 0:
        return "no point had finished, nothing is kept: the same command starts the sweep again"
    points = "the 1 point finished is" if finished == 1 else f"the {finished} points finished are"
    return (f"{points} kept in {folder}: the same command with --resume added (every other option as it was) goes "
            "on from them")  # fmt: skip


class WorkerLost(Exception):
    """A local worker process ended abruptly: the sweep stops, its finished
    chunks kept (`rpl sweep` says it in one line, exit 130 as an interrupted
    run; the fifth probe: `kill` of one worker was an internal error, exit 70)."""


def _worker_ignores_sigint() -> None:
    """A local worker's start: Ctrl-C is the parent's to answer (it ends the
    workers at once, _engine's close).  A worker that took it itself printed
    its own traceback, and one that died of a second Ctrl-C deadlocked the
    pool's shutdown (the final probe: rpl: interrupted, then no exit).
    SIGTERM and SIGHUP end it at once (the parent answers them as Ctrl-C; one
    the command was started ignoring, nohup's SIGHUP, stays ignored), and
    a worker whose parent is gone (`kill -9 PID`) ends itself within a
    second: the fourth probe's orphans ran on, wrote rows no results.csv
    named, then blocked for ever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    default_stop_signals()
    parent = os.getppid()

    def watch_parent() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)  # nobody takes this worker's rows now; a row half-written is a staging folder, cleared later

    threading.Thread(target=watch_parent, name="rpl-parent-watch", daemon=True).start()


DASK_WORKER_WAIT = 30.0  # s: a scheduler without a worker this long is said (at the start: refused; later: ended)
DASK_POLL = 1.0  # s between looks at a Dask sweep's futures and workers


class DaskLost(Exception):
    """A --dask sweep cannot go on: its scheduler is gone, or has had no worker for DASK_WORKER_WAIT."""


def _wait_for_a_worker(client, address: str) -> None:
    """A SweepError unless the scheduler has a worker within
    DASK_WORKER_WAIT (the seventh probe: with none, the sweep waited for
    ever without a word)."""
    try:
        client.wait_for_workers(1, timeout=DASK_WORKER_WAIT)
    except (TimeoutError, OSError) as exc:
        client.close()
        why = "has no worker" if isinstance(exc, TimeoutError) else f"did not answer ({type(exc).__name__})"
        raise SweepError(f"--dask {address}: the scheduler {why} (none joined within {DASK_WORKER_WAIT:g} s): start "
                         f"one (dask worker {address}), then run the sweep again") from None  # fmt: skip


def _dask_results(client, address: str, payloads):
    """(index, outcome) of each chunk as it finishes on the cluster; DaskLost
    once the scheduler has had no worker for DASK_WORKER_WAIT (Dask would
    wait for one for ever: the seventh probe, its workers killed)."""
    from distributed import wait

    def lost(exc: BaseException) -> DaskLost:  # the scheduler's connection lost (its process killed): the seventh
        # probe's FutureCancelledError 'scheduler-connection-lost', exit 70
        return DaskLost(f"the Dask scheduler at {address} was lost ({type(exc).__name__})")

    futures = client.map(_run_chunk, payloads, retries=3, pure=False)
    index = {f.key: n for n, f in enumerate(futures)}
    pending, alone_since = set(futures), None
    while pending:
        try:
            done = wait(pending, timeout=DASK_POLL, return_when="FIRST_COMPLETED").done
        except TimeoutError:
            done = set()
        except (CancelledError, OSError) as exc:  # the client's own calls only: a chunk's error is its own
            raise lost(exc) from None
        for future in done:
            pending.discard(future)
            try:
                outcome = future.result()  # a chunk's own error (a full disk where it writes rows) as it is
            except CancelledError as exc:
                raise lost(exc) from None
            except OSError as exc:  # a chunk's own error has the future's status 'error'; fetching a finished
                # chunk's rows over a connection the scheduler's death closed (CommClosedError, an OSError:
                # CI of stop 28, exit 5 'could not write or read a file') is the cluster lost
                if future.status == "error":
                    raise
                raise lost(exc) from None
            yield index[future.key], outcome
        if done:
            alone_since = None
            continue
        try:
            workers = client.scheduler_info().get("workers")
        except OSError as exc:
            raise lost(exc) from None
        if workers:
            alone_since = None
            continue
        alone_since = alone_since or time.monotonic()
        if time.monotonic() - alone_since >= DASK_WORKER_WAIT:
            raise DaskLost(f"the Dask scheduler at {address} has had no worker for {DASK_WORKER_WAIT:g} s")


def _engine(workers: int, dask: str | None):
    """(run_all(payloads) -> iterator of (index, outcome) as they finish, close)."""
    if dask:
        try:
            with held_sigint():  # a Ctrl-C swallowed by an extension's import would read as 'needs Dask'
                from distributed import Client, LocalCluster
        except ImportError:
            raise SweepError("--dask needs Dask: pip install 'nsk-servo-lab[dask]'") from None
        if dask == "local":
            cluster = LocalCluster(n_workers=max(workers, 2), threads_per_worker=1, processes=True,
                                   dashboard_address=None)  # fmt: skip
            client = Client(cluster)
        else:
            from nsklab.host.batch.scheduler import connect_client

            cluster, client = None, connect_client(dask)  # bounded in time; Dask's own errors one line
            _wait_for_a_worker(client, dask)  # before DIR changes: a scheduler with none is refused

        def run_all(payloads):
            yield from _dask_results(client, dask, payloads)

        import logging

        logging.disable(logging.CRITICAL)  # Dask's own tracebacks (a scheduler lost: its reconnection's) stay out of
        # the sweep's stderr, which says what happened in one line (DaskLost, the seventh probe)

        def close(abandon: bool = False):  # a cluster's workers are the cluster's: the client only goes
            try:
                client.close()
                if cluster is not None:
                    cluster.close()
            finally:
                logging.disable(logging.NOTSET)

        return run_all, close
    if workers > 1:
        from concurrent.futures import as_completed as done

        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_ignores_sigint)

        def run_all(payloads):
            with held_sigint():  # the workers fork here: none gets a Ctrl-C before it ignores them
                futures = {pool.submit(_run_chunk, p): n for n, p in enumerate(payloads)}
            for future in done(futures):
                yield futures[future], future.result()

        def close(abandon: bool = False):
            with held_sigint():  # a second Ctrl-C while the workers are ended: noted, raised after
                if abandon:  # Ctrl-C or a failed chunk: the running chunks are not waited for (one may take minutes)
                    for process in list(
                        (getattr(pool, "_processes", None) or {}).values()
                    ):  # 3.11: no terminate_workers
                        process.kill()  # SIGKILL: no handler of the parent's, inherited at the fork, stands in the way
                pool.shutdown(wait=True, cancel_futures=True)

        return run_all, close

    def run_all(payloads):
        for n, p in enumerate(payloads):
            yield n, _run_chunk(p)

    return run_all, lambda abandon=False: None


POINT_LIMIT = 10**6  # more points run only with --yes (hours on a small machine)
POINT_MEMORY_LIMIT = 10**7  # never more: every point is built in memory first (a few hundred bytes each)


def count_points(spec: dict) -> int:
    """The number of points of `spec` from its grid's list lengths and its
    [random] n, before any point is built (a value of the wrong kind counts
    as 1: points_of names it)."""
    grid, random = spec.get("grid", {}), spec.get("random", {})
    count = 1
    for value in grid.values() if isinstance(grid, dict) else ():
        values = value.get("scale") if isinstance(value, dict) else value
        count *= len(values) if isinstance(values, list) else 1
    if isinstance(random, dict) and set(random) - {"n", "seed"}:
        n = random.get("n")
        count *= n if isinstance(n, int) and not isinstance(n, bool) and n > 0 else 1
    return count


def check_size(spec: dict, where: str, yes: bool) -> int:
    """The point count, or a SweepError above the limits (POINT_LIMIT
    without `yes`, POINT_MEMORY_LIMIT ever), before anything is built."""
    count = count_points(spec)
    if count > POINT_MEMORY_LIMIT:
        raise SweepError(f"{where}: {count:,} points; a sweep holds at most {POINT_MEMORY_LIMIT:,} (its points are "
                         "built in memory first): split it, or lower [random] n")  # fmt: skip
    if count > POINT_LIMIT and not yes:
        raise SweepError(f"{where}: {count:,} points, more than {POINT_LIMIT:,}; give --yes to run them all")
    return count


def capped_workers(workers: int) -> int:
    """`workers`, at most the processors this machine has (said on stderr when capped)."""
    cpus = os.cpu_count() or 1
    if workers > cpus:
        sys.stderr.write(f"rpl sweep: --workers {workers} capped at {cpus}, the processors this machine has\n")
        return cpus
    return workers


def _precheck(base, axes, points, facts, chunks, workdir, where: str) -> None:
    """Each row's timeline-bound values (a payload step, stages' starts, the
    faults' windows) checked against its timeline before anything is written
    or deleted: a refusal names the spec and the row."""
    from nsklab.host.core.faults import check_windows
    from nsklab.host.core.spec import section_5_2_gains
    from nsklab.host.core.stages import parse_stage
    from nsklab.host.core.timeline import compile_spec

    for idx in chunks:
        first = spec_of(base, axes, points[idx[0]])
        rows, npts, _ = trajectory_rows(first, workdir)
        try:
            timeline = compile_spec(first, rows, npts, section_5_2_gains() if first.gains is None else first.gains)
        except ValueError as exc:
            raise SweepError(f"{where}: row {idx[0]}: {exc}") from None
        saved, end = timeline.windows["saved"][0], timeline.ticks
        from nsklab.host.core.overwrites import check_not_overwritten

        check_not_overwritten(timeline, first.firmware_settings(), f"{where}: row {idx[0]}: ")  # not lost unsaid
        for i in idx:
            _, faults, stages = facts[i]
            try:
                check_windows(faults, saved, end)
                for text in stages:
                    if getattr(parse_stage(text), "start", 0) >= end:
                        raise SweepError(f"stage {text!r} would start after the run's last tick ({end - 1})")
            except ValueError as exc:
                raise SweepError(f"{where}: row {i}: {exc}") from None


def balanced_chunk(points: int, workers: int) -> int:
    """The chunk size that gives every worker work: the points split evenly
    over the workers, at most DEFAULT_CHUNK (memory), at least one."""
    return max(1, min(DEFAULT_CHUNK, -(-points // max(1, workers))))


def run_sweep(spec_path, out, workers: int | None = None, chunk: int | None = None, progress=None, workdir=".",
              dask: str | None = None, resume: bool = False, records: bool = False,
              yes: bool = False) -> dict:  # fmt: skip
    """Run the sweep of `spec_path` into folder `out`; returns the summary.
    Above POINT_LIMIT points only with `yes`.  `workers` None: every core
    of this machine (1: in this process); `chunk` None: the points split so
    that every worker has work (balanced_chunk).  The CSV is the same bit for
    bit whatever the workers and the chunks."""
    spec = load_spec(spec_path)
    check_size(spec, os.fspath(spec_path), yes)
    base, axes, points = points_of(spec, os.fspath(spec_path), workdir)  # its files are in workdir, as traj files
    for p in points[:1] + points[-1:]:
        try:
            spec_of(base, axes, p)
        except ValueError as exc:
            raise SweepError(f"{spec_path}: a point is not an experiment: {exc}") from None
    if workers is None:
        workers = os.cpu_count() or 1  # every core by default
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f"--workers must be a whole number >= 1, got {workers!r}")
    workers = capped_workers(workers)
    if dask is not None and not dask.strip():
        raise SweepError("--dask '': give the scheduler's ADDRESS (host:port), or local for a LocalCluster")
    if dask and dask != "local":  # a peer that is no scheduler, or says nothing: refused before Dask reads it
        from nsklab.host.batch.scheduler import check_scheduler

        check_scheduler(dask)
    if chunk is None:
        chunk = balanced_chunk(len(points), workers)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise SweepError(f"--chunk must be a whole number >= 1, got {chunk!r}")
    if chunk > CHUNK_LIMIT:  # instances in flight a worker: memory, said up front
        raise SweepError(f"--chunk {chunk}: at most {CHUNK_LIMIT} instances a batch (each worker holds one "
                         f"batch: about 190 MB a {DEFAULT_CHUNK}); give a smaller --chunk, or leave it to the "
                         "default")  # fmt: skip
    seen = set()
    for p in points[:1] + points[-1:]:  # each trajectory file read before DIR is made: a refusal writes nothing
        s = spec_of(base, axes, p)
        if (s.traj, s.points) not in seen:
            seen.add((s.traj, s.points))
            try:
                trajectory_rows(s, workdir)
            except InputError as exc:  # named by its spec (the seventh probe: "nosuch.tra: no such file" alone)
                raise SweepError(f"{spec_path}: traj {s.traj!r}: {' '.join(str(exc).split())}") from None
    facts = [_row_facts(_checked_point(base, axes, p, spec_path)) for p in points]  # made once here
    chunks = _chunks(facts, chunk)
    _precheck(base, axes, points, facts, chunks, workdir, os.fspath(spec_path))  # every row, before DIR is touched
    del facts
    out = Path(out)
    placement.check_out(out)  # not inside another sweep's folder; no folder in a chunk file's place
    for name in ("results.csv", "sweep.json", *outputs.FIGURES):  # a folder or FIFO there: refused before any chunk
        check_replaceable(out / name)  # runs (the fourth probe: a user's folder heatmap.png/ was removed as a figure)
    record_dir = os.fspath(out / "records") if records else None
    if record_dir is not None:  # not a symlink out of DIR, nor a file: refused before anything in DIR is touched
        safefile.check_folder_for_writing(record_dir, inside_of=out)
    elif _is_file_not_link(out / "records"):  # a link (removed as a link) or a folder of rows is the sweep's
        raise SweepError(f"{out / 'records'}: is a file, no sweep's records folder (a sweep without --records removes "
                         "an earlier sweep's): move it, or give another --out")  # fmt: skip
    # every refusal above and the scheduler's answer come before DIR changes: the fourth probe's refused sweeps
    # (a records/ link, a --dask peer failing after its greeting) had deleted the earlier sweep's chunks and results
    made = not os.path.lexists(out)  # a folder this sweep makes: not left empty by a Ctrl-C before any chunk
    drawn_before = outputs.earlier_figures(out)  # read before this sweep replaces sweep.json
    store = close = None
    finished = 0  # points done or reused: said when the sweep is cut (a Ctrl-C in the set-up too, the twelfth probe)
    try:
        if dask:
            run_all, close = _engine(workers, dask)
        make_folder(out)
        key = _spec_hash(spec, chunk, workdir) + ("-records" if records else "")  # records: rows with files
        store = _Chunks(out, key, resume)
        for place in (out, out / "records"):  # what a killed sweep left half-removed or half-written
            outputs.clear_leftovers(place)
        if records and not resume and os.path.isdir(out / "records"):
            # this sweep's rows replace the earlier sweep's row folders as its chunks finish: the earlier
            # results.csv, sweep.json and figures go first, so that a cut sweep never leaves them naming this one's
            # records (the third probe: a Ctrl-C left the earlier results.csv row 0, PD, beside this sweep's
            # row-00000, ACD)
            for name in ("results.csv", "sweep.json", *drawn_before):
                outputs.retire(out / name)
        rows: list = [None] * len(points)
        started, instance_ticks, finished, reused = time.perf_counter(), 0, 0, 0
        todo = []
        for n, idx in enumerate(chunks):
            kept = store.done(n, len(idx)) if resume else None
            if kept is None:
                todo.append(n)
                continue
            for i, r in zip(idx, kept[0]):
                rows[i] = r
            finished, reused = finished + len(idx), reused + len(idx)
        if store.report():
            sys.stderr.write(store.report() + "\n")
        payloads = [(base, axes, [points[i] for i in chunks[n]], os.fspath(workdir), record_dir, chunks[n])
                    for n in todo]  # fmt: skip
        workers = min(workers, max(1, len(payloads)))  # never more processes than chunks to run
        if close is None:
            run_all, close = _engine(workers, dask)
        for k, (chunk_rows, timing) in run_all(payloads):
            n = todo[k]
            store.write(n, chunk_rows, timing)
            for i, r in zip(chunks[n], chunk_rows):
                rows[i] = r
            finished += len(chunks[n])
            instance_ticks += timing["instance_ticks"]
            if progress is not None:
                progress(finished, len(points), instance_ticks, time.perf_counter() - started)
    except BaseException as exc:  # Ctrl-C (exit 130 at once, the chunks finished are kept), or a failing chunk
        if close is not None:
            close(abandon=True)
            outputs.clear_leftovers(out / "records")  # a staging folder of a worker ended mid-row
        if (
            made
            and store is not None
            and not any(store.folder.iterdir())
            and sorted(p.name for p in out.iterdir()) == ["chunks"]
        ):
            store.folder.rmdir()
            out.rmdir()
        elif made and store is None and os.path.isdir(out) and not any(out.iterdir()):
            out.rmdir()
        kept = store.folder if store else out
        if isinstance(exc, DaskLost):  # the cluster went away under the sweep: the chunks done are kept
            raise WorkerLost(f"{exc}; {_what_is_kept(finished, kept)} once the cluster is back") from None
        if isinstance(exc, BrokenProcessPool):  # a worker killed (a signal, the kernel's OOM killer), not a bug
            raise WorkerLost("a sweep worker ended abruptly (killed by a signal or for memory); "
                             + _what_is_kept(finished, kept)) from None  # fmt: skip
        if isinstance(exc, KeyboardInterrupt) and not isinstance(exc, InterruptedAfter) and finished:
            # what a Ctrl-C keeps, said (the eleventh probe: only "rpl: interrupted", the chunks kept unsaid)
            raise InterruptedAfter(f"{finished} of {len(points)} points; {_what_is_kept(finished, kept)}") from None
        raise
    close()
    wall = time.perf_counter() - started
    # the outputs as one generation: a Ctrl-C from here on lands after them (the third probe: one during the
    # figures left a new results.csv beside the earlier sweep's records)
    with held_sigint(f"the sweep was done: {out / 'results.csv'} and sweep.json written whole"):
        write_text(out / "results.csv", results_csv(axes, points, rows))
        from nsklab.host.lab.record import emulator_version

        summary = {
            "spec": spec, "axes": axes, "points": len(points), "chunks": len(chunks), "chunk": chunk,
            "engine": f"dask {dask}" if dask else (f"{workers} local workers" if workers > 1 else "in-process"),
            "resumed_points": reused, "wall_s": wall, "instance_ticks": instance_ticks,
            "instance_ticks_per_s": instance_ticks / wall if wall > 0 and instance_ticks else None,
            "seeds": {"random": spec.get("random", {}).get("seed", 0), "resolver_noise": base.seed},
            "versions": {"nsk-servo-lab": emulator_version(), "numpy": np.__version__},
            "workdir": os.path.abspath(workdir),  # where --show finds the spec's files
            "files": _named_files(spec, workdir),  # their sha256: --show refuses a command that would run others
        }  # fmt: skip
        from nsklab.host.batch.figures import sweep_figures

        summary["figures"] = sweep_figures(out, axes, points, rows, spec)  # listed in sweep.json: the next sweep
        # removes only these as this one's (outputs.earlier_figures)
        # not sort_keys: the spec's key order is its points' order (--show regenerates them from it)
        write_text(out / "sweep.json", json.dumps(summary, indent=2, default=str) + "\n")
        summary["removed"] = outputs.retire_stale(out, len(points), records, summary["figures"], drawn_before)
        if summary["removed"]:
            sys.stderr.write(f"rpl sweep: removed the earlier sweep's {', '.join(summary['removed'])} from {out}: "
                             "they no longer matched results.csv\n")  # fmt: skip
    return summary


def _cell(value) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def results_csv(axes, points, rows) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["row", *axes, *RESULT_COLUMNS])
    for n, (point, row) in enumerate(zip(points, rows)):
        writer.writerow([n, *(_cell(v) for v in point), *(_cell(v) for v in row)])
    return buffer.getvalue()


def show(out, row: int) -> str:
    """The `rpl run` command that reproduces row `row` of DIR/results.csv."""
    out = Path(out)
    if not os.path.lexists(out / "sweep.json"):
        raise SweepError(f"{out}: no sweep.json: run rpl sweep SPEC.toml --out {out} first") from None
    try:  # a regular file, bounded: the spec and the run's figures
        summary = safefile.read_json(out / "sweep.json", 8 * SPEC_BYTES, 64, out, "a sweep's sweep.json")
    except LabFileError as exc:
        raise SweepError(str(exc)) from None
    if not isinstance(summary, dict) or not isinstance(summary.get("spec"), dict):
        raise SweepError(f"{out}/sweep.json: not a sweep's summary (no 'spec' table); run the sweep again")
    where = os.fspath(out / "sweep.json")
    check_size(summary["spec"], where, yes=True)  # an edited sweep.json: never more points than a sweep may build
    workdir = summary.get("workdir", ".")  # the spec's files are the sweep's working folder's, not the current one
    if not isinstance(workdir, str) or not os.path.isdir(workdir):
        raise SweepError(f"{where}: its working folder {workdir!r} is gone; run the sweep again")
    base, axes, points = points_of(summary["spec"], where, workdir)
    if axes != summary.get("axes", axes):
        raise SweepError(f"{out}/sweep.json: its spec no longer gives the sweep's axes {summary['axes']}")
    if not 0 <= row < len(points):
        raise SweepError(f"{out}: row {row} is not in this sweep (0-{len(points) - 1})")
    files = summary.get("files")  # the sha256 of the files the spec names, as the sweep ran them
    if isinstance(files, dict):
        now = _named_files(summary["spec"], workdir)
        changed = sorted(name for name in set(files) | set(now) if files.get(name) != now.get(name))
        if changed:  # the seventh probe: a rewritten A.tra made the command run another experiment, unsaid
            raise SweepError(f"{where}: {', '.join(changed)} changed since the sweep (sha256 differs): the command "
                             "would run another experiment; put it back, or run the sweep again")  # fmt: skip
    command = run_command(_as_the_sweep_ran(spec_of(base, axes, points[row]), workdir))
    if os.path.realpath(workdir) != os.path.realpath("."):  # its files are there (the sixth probe: without it, the
        command += ["--workdir", workdir]  # command pasted here ran the current folder's A.tra, another experiment)
    return pasteable(command)


def pasteable(words: list[str]) -> str:
    """`words` as one line a shell reads back as them: shlex-quoted, and a
    word holding a byte that is not UTF-8 (a surrogate escape of a file
    name) or a character that is not printable (a newline, a terminal
    escape) as bash's $'...' with \\xHH escapes -- never a raw control
    byte on the screen (the ninth probe: `'w\\udcff<ESC>[31m'`, a word no
    shell gives back as the folder's name)."""

    def escaped(char: str) -> str:
        if "\udc80" <= char <= "\udcff":
            return f"\\x{ord(char) - 0xDC00:02x}"
        if char in "\\'":
            return "\\" + char
        if char.isprintable() and char.isascii():
            return char
        return "".join(f"\\x{byte:02x}" for byte in char.encode("utf-8", "surrogatepass"))

    return " ".join(shlex.quote(w) if w.isprintable() else "$'" + "".join(map(escaped, w)) + "'" for w in words)


def _as_the_sweep_ran(spec: ExperimentSpec, workdir) -> ExperimentSpec:
    """`spec` for `rpl run` in `workdir`: a sweep writes Section 5.2's gains
    when its spec gives none, where `rpl run` would write the working
    folder's addresss.c -- so the gains it would write otherwise are spelled
    out as --set, before the spec's own (the seventh probe: an edited
    addresss.c made --show's command give other figures, unsaid)."""
    import dataclasses

    from nsklab.firmware import Firmware
    from nsklab.host.core.spec import section_5_2_gains
    from nsklab.host.lab.pc import workdir_gains

    if spec.gains is not None:
        return spec
    try:
        there = workdir_gains(workdir)
    except LabFileError as exc:  # rpl run would refuse it: said now, naming it
        raise SweepError(f"{exc} (rpl run reads it in the sweep's working folder {workdir})") from None
    if there is None:
        return spec
    used, given = dict(section_5_2_gains()), dict(there)
    fw = Firmware()  # a name one of them lacks keeps the firmware's own value there
    restore = []
    for name in dict.fromkeys([*given, *used]):
        swept, run = used.get(name, float(fw[name])), given.get(name, float(fw[name]))
        if swept != run:
            restore.append((name, swept))
    return dataclasses.replace(spec, settings=tuple(restore) + tuple(spec.settings)) if restore else spec


def run_command(spec: ExperimentSpec) -> list[str]:
    """The words of the `rpl run` that runs `spec` (every parameter of the
    table spelled out, shell-safe once shlex-joined)."""
    words = ["rpl", "run"]

    def option(name: str, value: str) -> None:  # a value starting with '-' (a file -n.tra) joined: --traj=-n.tra
        words.extend([f"{name}={value}"] if value.startswith("-") else [name, value])

    for p in EXPERIMENT:
        if not p.option:
            continue
        value = getattr(spec, p.field)
        if value is None:
            if p.name == "speed":
                option("--speed", "max")
            continue
        option(f"--{p.name.replace('_', '-')}", repr(value) if isinstance(value, float) else str(value))
    for name, value in spec.settings:
        option("--set", f"{name}={value!r}")
    for text in spec.stages:
        option("--stage", text)
    for text in spec.faults:
        option("--fault", text)
    return [*words, "--no-upload"]


__all__ = ["LabFileError", "SweepError", "load_spec", "points_of", "run_sweep", "show"]
