"""Replay speed: a 16 000-record log (the thesis sine, ACD, 7 cycles in save
mode 5: 16 376 records, the buffer full) replayed and diffed on the C
firmware -- from its record, as a lab log (no record), and two records
compared (`rpl diff`: word by word from the first tick their data differ)."""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from nsklab.host.analysis import replay
from nsklab.host.analysis.lab_replay import check_lab, lab_report
from nsklab.host.analysis.logdiff import diff_logs
from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab.pc import run_in_workdir


def _best(f, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - start)
    return best


def run() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        a = Path(tmp) / "a"
        run_in_workdir(a, ExperimentSpec(controller="ACD", cycles=7, save_mode=5))
        log = a / "aaact.c"
        records = replay.read_record(a / "aaact.c.rec.npz")
        n = len(records.saved)
        shutil.copytree(a, Path(tmp) / "b")
        lab = Path(tmp) / "lab"
        lab.mkdir()
        for name in ("aaact.c", "aaaref.c", "aaa.c", "addresss.c"):
            shutil.copy(a / name, lab / name)
        return {
            f"rpl replay (record, C): {n} records [s]": _best(lambda: replay.check(log, "c")),
            f"rpl replay --diff --json (record, C): {n} records [s]": _best(
                lambda: replay.record_report(log, "c", 50).json_text()
            ),
            f"rpl replay --lab --diff --json (no record, C): {n} records [s]": _best(
                lambda: lab_report(check_lab(lab / "aaact.c"), 50).json_text()
            ),
            f"rpl diff A B (two records of the same data, C): {len(records.positions)} ticks [s]": _best(
                lambda: diff_logs(log, Path(tmp) / "b" / "aaact.c").json_text()
            ),
        }


if __name__ == "__main__":
    for name, value in run().items():
        print(f"  {name:66s} {value:10.3f}")
