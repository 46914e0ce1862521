"""`make dist-check`, second half: run inside the fresh venv, from a folder
outside the checkout, as a user who installed the sdist would.

Imports every nsklab module, checks that the distribution installs no
top-level name but nsklab (and the rpl script), runs `rpl shell` with piped
input, `rpl run --cycles 1` and `rpl identify oneshot` (its run-time scipy),
and sends Ctrl-C in the interpreter's first 0.1 s (host/launcher/rpl).
Exits non-zero with one line per problem.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import pkgutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

problems: list[str] = []
here = Path.cwd()

import nsklab  # noqa: E402

locations = [Path(p).resolve() for p in nsklab.__path__]
venv = Path(sys.prefix).resolve()
if not locations or not all(venv in p.parents for p in locations):
    problems.append(f"nsklab was imported from {locations}, not from the venv {venv}")

modules = ["nsklab"]
for info in pkgutil.walk_packages(nsklab.__path__, "nsklab."):
    modules.append(info.name)
for name in modules:
    try:
        importlib.import_module(name)
    except Exception as exc:  # every failure is a finding
        problems.append(f"import {name}: {type(exc).__name__}: {exc}")
for room in ("firmware", "plant", "traj", "host", "host.core", "host.lab", "host.analysis", "host.shell"):
    if f"nsklab.{room}" not in modules:
        problems.append(f"nsklab.{room} is not installed")

files = importlib.metadata.files("nsk-servo-lab") or []
tops = set()
for f in files:
    parts = Path(str(f)).parts
    if parts and not parts[0].endswith((".dist-info", ".egg-info")) and parts[0] not in ("..", "bin", "Scripts"):
        tops.add(parts[0].removesuffix(".py"))
if tops != {"nsklab"}:
    problems.append(f"top-level names installed: {sorted(tops)} (only nsklab is allowed)")

rpl = Path(sys.executable).with_name("rpl")
with tempfile.TemporaryDirectory() as work:
    shell = subprocess.run([str(rpl), "shell", "--workdir", "lab", "--speed", "max"], input="status\nhelp\nquit\n",
                           capture_output=True, text=True, cwd=work, timeout=120)  # fmt: skip
    if shell.returncode != 0 or "bye:" not in shell.stdout:
        problems.append(f"rpl shell with piped input: exit {shell.returncode}: {shell.stderr.strip()[-400:]}")
    run = subprocess.run([str(rpl), "run", "--cycles", "1"], capture_output=True, text=True, cwd=work, timeout=300)
    if run.returncode != 0 or "2-norm" not in run.stdout or not os.path.exists(os.path.join(work, "aaact.c")):
        problems.append(f"rpl run --cycles 1: exit {run.returncode}: {run.stderr.strip()[-400:]}")
    else:
        print(run.stdout.strip())
    ident = subprocess.run([str(rpl), "identify", "oneshot", "--out", "id"], capture_output=True, text=True, cwd=work,
                           timeout=300)  # fmt: skip
    if ident.returncode != 0 or not os.path.exists(os.path.join(work, "id", "identified.json")):
        problems.append(f"rpl identify oneshot: exit {ident.returncode}: {ident.stderr.strip()[-400:]}")
    for delay in (0.005, 0.015, 0.03, 0.05, 0.08):  # a Ctrl-C in the interpreter's start: the launcher's blocked SIGINT
        child = subprocess.Popen([str(rpl), "run", "--cycles", "1", "--out", "cut"], cwd=work, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)  # fmt: skip
        time.sleep(delay)
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=120)
        if child.returncode not in (130, -signal.SIGINT) or "Traceback" in err or "Fatal Python error" in err:
            problems.append(f"Ctrl-C {delay} s after rpl starts: exit {child.returncode}: {err.strip()[-400:]}")

if problems:
    print("dist-check FAILED:", *problems, sep="\n  ")
    sys.exit(1)
print(f"dist-check: {len(modules)} nsklab modules import, only nsklab installed at the top level, "
      "rpl shell, rpl run and rpl identify work from outside the checkout, Ctrl-C at its start caught")  # fmt: skip
