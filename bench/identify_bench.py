"""Identification: the time of `rpl identify` (both links, each method) and
the accuracy of each method on thirty random plants (the tests' three draws
of ten, within x0.5-x2 of the seed's, resolver quantisation on), with and
without 1 count of resolver noise: the worst relative error of each
parameter over the plants and links."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from nsklab.host.identify import joint, oneshot
from nsklab.host.identify.plants import random_plants
from nsklab.host.identify.report import identify, identify_oneshot
from nsklab.host.identify.thesis import identify_link

SEED = joint.SEED


def timings() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        identify((1, 2), SEED, 0.0, Path(tmp) / "thesis")
        middle = time.perf_counter()
        identify_oneshot((1, 2), SEED, 0.0, Path(tmp) / "oneshot")
        end = time.perf_counter()
    return {"rpl identify thesis, both links, figures [s]": middle - start,
            "rpl identify oneshot, both links, experiment + figures [s]": end - middle}  # fmt: skip


def _worst(errors: list[dict]) -> dict[str, float]:
    return {name: 100 * max(abs(e[name]) for e in errors) for name in errors[0]}


DRAWS = (11, 23, 37)  # the tests' three draws of ten plants


def accuracy() -> dict[str, float]:
    out = {}
    plants = [p for draw in DRAWS for p in random_plants(10, seed=draw)]
    for noise in (0.0, 1.0):
        thesis, shot = [], []
        with tempfile.TemporaryDirectory() as tmp:
            for n, lugre in enumerate(plants):
                log = oneshot.run_experiment(Path(tmp) / str(n), lugre, noise, seed=n)
                result = joint.estimate(*oneshot.read_log(log)[:2])
                for link in (1, 2):
                    true = lugre[link - 1]
                    t = identify_link(link, lugre, noise, seed=n).estimates
                    thesis.append({k: (t[k].value - getattr(true, k)) / getattr(true, k) for k in t})
                    e = result.estimates[f"link{link}"]
                    shot.append({k: (e[k].value - getattr(true, k)) / getattr(true, k) for k in joint.NAMES})
        for method, errors in (("thesis", thesis), ("oneshot", shot)):
            for name, worst in _worst(errors).items():
                out[f"{method}, noise {noise:g} count: worst |error| of {name} over {len(plants)} plants [%]"] = worst
    return out


def run() -> dict[str, float]:
    return {**timings(), **accuracy()}
