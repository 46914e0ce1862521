"""Host speed: the headless 6-cycle ACD sine experiment, and a real-time
shell session with the toolbar and strip chart drawn to a terminal."""

from __future__ import annotations

import os
import sys
import tempfile
import threading
import time

from nsklab.host.core.spec import ExperimentSpec
from nsklab.host.lab.pc import run_in_workdir


def headless() -> dict[str, float]:
    from bench.firmware_bench import seed_loop_ns

    with tempfile.TemporaryDirectory() as tmp:
        results = [run_in_workdir(tmp, ExperimentSpec(controller="ACD", cycles=6)) for _ in range(3)]
    best = min(results, key=lambda r: r.loop_s)
    per_tick = best.loop_s / best.ticks
    return {
        "rpl run: 6-cycle ACD sine, 15 000 ticks, the tick loop [s]": best.loop_s,
        "rpl run: loop_s / ticks [us]": per_tick * 1e6,
        "rpl run: loop_s / ticks [x seed loop]": per_tick * 1e9 / seed_loop_ns(),
    }


def realtime(seconds: float = 60.0) -> dict[str, float]:
    """`rpl shell` at real time for `seconds`, drawing to a real VT100 output
    (into /dev/null) five times a second, running test() with F2 and F12."""
    from prompt_toolkit.data_structures import Size
    from prompt_toolkit.input import create_pipe_input
    from prompt_toolkit.output.vt100 import Vt100_Output

    from nsklab.host.lab.pc import LabPC as Session
    from nsklab.host.lab.pc import init_workdir
    from nsklab.host.shell import build_app

    sys.setswitchinterval(0.0002)  # as run_shell() sets it
    with tempfile.TemporaryDirectory() as tmp, open(os.devnull, "w") as sink, create_pipe_input() as pipe:
        init_workdir(tmp)
        session = Session(tmp, speed=1.0)
        session.background_uploads = True
        output = Vt100_Output(sink, lambda: Size(rows=40, columns=130))
        app = build_app(session, input=pipe, output=output)
        session.ex.put("VF_CYCNUM", 3.0)
        session.runner.start_program(session.test(), "test")
        import gc

        gc.collect()
        gc.freeze()  # as run_shell() does
        session.runner.start()

        def keys():
            time.sleep(8)
            pipe.send_text("\x1bOQ")  # F2
            time.sleep(0.5)
            pipe.send_text("\x1b[24~")  # F12
            time.sleep(seconds - 8.5)
            pipe.send_text("quit\r")

        threading.Thread(target=keys, daemon=True).start()
        app.run()
        session.runner.stop()
        rep = session.runner.pacer.report()
    return {
        f"shell, real time, {seconds:g} s: ticks": rep["ticks"],
        "shell: ticks late by more than one tick": rep["late"],
        "shell: late ticks [%]": 100.0 * rep["late"] / max(1, rep["ticks"]),
        "shell: worst lag [ms]": rep["worst_ms"],
        "shell: 99th-percentile lag [ms]": rep["p99_ms"],
    }


def baseline(seconds: float = 20.0) -> dict[str, float]:
    """The machine's own scheduling noise: a bare 2 ms loop, nothing else."""
    from nsklab.host.core.executive import Pacer

    pacer = Pacer(1.0)
    for n in range(int(seconds / 0.002)):
        pacer.wait_for_tick(n)
    rep = pacer.report()
    return {
        f"bare 2 ms sleep loop, {seconds:g} s: late ticks [%]": 100.0 * rep["late"] / rep["ticks"],
        "bare loop: worst lag [ms]": rep["worst_ms"],
    }


def run() -> dict[str, float]:
    return {**headless(), **realtime(), **baseline()}


if __name__ == "__main__":
    for name, value in run().items():
        sys.stdout.write(f"{name:60s} {value:10.3f}\n")
