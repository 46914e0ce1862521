"""The friction-parameter files of `rpl identify` and `rpl run`: one JSON
schema, the names of nsklab.plant.LuGreParameters per link:

    {"link1": {"fc": 1.857, "fs": 11, "ws": 0.14, "beta0": 3410, "beta1": 116.8, "beta2": 1.9291},
     "link2": {...}}

A value is a number or {"value": x, "ci95": h} (as identified.json writes
it); beta1 may be left out (then sqrt(beta0 J), the plant's convention), a
link may be left out (then the seed's).  `--true` and `--plant-friction`
read it for the plant; `--friction-params` writes it into the firmware's
friction constants (Fc, Fs, inv_vs = 1/ws^2 of each link).
"""

from __future__ import annotations

import dataclasses
import math

from nsklab.host.core.parameters import checked
from nsklab.host.identify.lab import NOMINAL_J
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, LuGreParameters
from nsklab.traj import LabFileError, safefile

NAMES = tuple(f.name for f in dataclasses.fields(LuGreParameters))
KEYS = ("link1", "link2", "method", "experiment", "noise_counts", "diagnostics", "rigid")  # what identified.json has
PARAMS_BYTES, PARAMS_DEPTH = safefile.MIB, 8  # identified.json: a few kB, its diagnostics 4 deep


def _value(where: str, x) -> float:
    if isinstance(x, dict):
        x = x.get("value")
    try:
        finite = not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(float(x))
    except OverflowError:  # a whole number beyond a float's range
        finite = False
    if not finite:
        raise LabFileError(f'{where}: a finite number, or {{"value": x, "ci95": h}}, is needed')
    return float(x)


def _check_range(path, key: str, values: dict, names) -> None:
    """The parameter table's physical range of each of `names`, named by file and key."""
    for name in names:
        try:
            checked(f"plant.lugre.{key}.{name}", values[name])
        except (TypeError, ValueError) as exc:
            raise LabFileError(f"{path}: {key}.{name}: {exc}") from None


def read_lugre(path, folder=None) -> tuple[LuGreParameters, LuGreParameters]:
    """The two links' LuGre parameters of a friction-parameter file (a
    regular file, in `folder` when given)."""
    data = safefile.read_json(path, PARAMS_BYTES, PARAMS_DEPTH, folder, "a friction-parameter file")
    if not isinstance(data, dict) or not set(data) <= set(KEYS):
        raise LabFileError(f"{path}: keys link1 and link2 (and {', '.join(KEYS[2:])}) are expected")
    if not {"link1", "link2"} & set(data):  # {}: the seed's values, unsaid -- more likely a file not written yet
        raise LabFileError(f"{path}: gives neither link1 nor link2; give the LuGre parameters of one link or both "
                           '(e.g. {"link1": {"fc": 2.0}})')  # fmt: skip
    out = []
    for n, (key, seed) in enumerate((("link1", LUGRE_LINK1), ("link2", LUGRE_LINK2))):
        given = data.get(key, {})
        if not isinstance(given, dict) or not set(given) <= set(NAMES):
            raise LabFileError(f"{path}: {key} takes {', '.join(NAMES)}")
        values = {name: _value(f"{path}: {key}.{name}", v) for name, v in given.items()}
        # the ranges before beta1 is made of beta0 (the seventh probe: the sqrt of a negative beta0, exit 70)
        _check_range(path, key, values, list(values))
        if "beta0" in values and "beta1" not in values:
            values["beta1"] = math.sqrt(values["beta0"] * NOMINAL_J[n])
            _check_range(path, key, values, ["beta1"])
        try:
            out.append(dataclasses.replace(seed, **values))
        except ValueError as exc:
            raise LabFileError(f"{path}: {key}: {exc}") from None
    return out[0], out[1]


def firmware_settings(lugre) -> list[tuple[str, float]]:
    """The firmware's friction constants of ACD and CT + LuGre from LuGre parameters."""
    out = []
    for n, p in enumerate(lugre, start=1):
        out += [(f"Fc{n}", p.fc), (f"Fs{n}", p.fs), (f"inv_vs{n}", 1.0 / (p.ws * p.ws))]
    return out


def plant_settings(lugre) -> list[tuple[str, float]]:
    """`--set plant.lugre.linkN.*` pairs of LuGre parameters."""
    return [(f"plant.lugre.link{n}.{name}", getattr(p, name)) for n, p in enumerate(lugre, start=1) for name in NAMES]
