"""`rpl plot LOG`: figures like the thesis's from an upload.

Joint position (from aaaref.c and the logged error, q = q_d + e), velocity and
tracking error per link for the save modes that log them; the estimates
(p_hat, F_v hat, F_c hat, Q0 Q1 Q3 hat, z hat) for the save modes that log
them.  PNG files by default (matplotlib's Agg backend); a window with --show
when a display exists.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from nsklab.host.lab import files as labfiles
from nsklab.host.lab.record import RecordError, check_save_mode, read_record, read_sidecar, record_name, sidecar_name
from nsklab.traj.atomic import check_own_outputs, drawn_by_matplotlib, make_folder, write_figure

GROUPS = {  # figure name -> (title, y label, columns)
    "p": ("estimated parameters p_hat", "kg m^2", ("VF_p1", "VF_p2", "VF_p3")),
    "fv": ("estimated viscous friction F_v hat", "N m s/rad", ("VF_f1", "VF_f2")),
    "fc": ("estimated Coulomb friction F_c hat", "N m", ("VF_g1", "VF_g2")),
    "q1": ("estimated LuGre parameters, link 1 (Q0, Q1, Q3)", "", ("VF_beta01", "VF_beta11", "VF_beta31")),
    "q2": ("estimated LuGre parameters, link 2 (Q0, Q1, Q3)", "", ("VF_beta02", "VF_beta12", "VF_beta32")),
    "z": (
        "estimated bristle states z_hat",
        "rad",
        ("VF_z01", "VF_z11", "VF_z02", "VF_z12", "VF_z01/t2c_1", "VF_z02/t2c_2"),
    ),  # fmt: skip
}


NO_WINDOW_BACKENDS = ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template")  # matplotlib's file-only backends


def _pyplot(show: bool):
    from nsklab.host.interrupts import held_sigint, pyplot

    if not show or not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return pyplot()
    with held_sigint():  # a Ctrl-C while matplotlib loads its C extensions (host/interrupts.py)
        import matplotlib.pyplot as plt
    return plt


def load_log(log, mode: int | None = None) -> tuple[int, dict, dict | None]:
    """(save mode, named columns, reference table or None) of an upload."""
    log = Path(log)
    if mode is None and os.path.lexists(sidecar_name(log)):  # a sidecar that is there is read or refused
        info = read_sidecar(sidecar_name(log))
        if info.get("record_sha256") is not None and os.path.lexists(record_name(log)):  # the record keeps its mode
            check_save_mode(read_record(record_name(log)), info, sidecar_name(log))
        mode = int(info["save_mode"])
    elif mode is None:  # a lab log: the save mode from its columns, when only one has that many
        first = next((ln.split() for ln in labfiles._read(log).splitlines() if ln.split()), [])
        candidates = [m for m in labfiles.SAVE_MODES if len(labfiles.upload_columns(m)) == len(first)]
        if len(candidates) != 1:
            raise RecordError(f"{log}: no sidecar, and {len(first)} columns fit save modes {candidates}: give "
                              "--save-mode")  # fmt: skip
        mode = candidates[0]
    columns = labfiles.read_upload(log, mode)
    ref_path = Path(labfiles.reference_of(log))
    reference = labfiles.read_reference(ref_path, log.parent) if os.path.lexists(ref_path) else None  # beside the log
    return mode, columns, reference


FIGURES = ("tracking", "velocity")  # LOG.NAME.png: the figures plot_log draws


def plot_log(log, out=None, mode: int | None = None, show: bool = False) -> list[str]:
    """Write the log's figures as PNG files; returns their paths."""
    log = Path(log)
    mode, cols, ref = load_log(log, mode)
    plt = _pyplot(show)
    if show and plt.get_backend().lower() in NO_WINDOW_BACKENDS:  # said, not matplotlib's UserWarning
        sys.stderr.write(f"rpl plot: --show: no window can be opened here (no display, or matplotlib's backend "
                         f"{plt.get_backend()} draws none); the PNG files are written\n")  # fmt: skip
        show = False
    out = Path(out) if out else log.parent
    check_own_outputs(out, {f"{log.name}.{name}.png": drawn_by_matplotlib for name in FIGURES}, "rpl plot")
    make_folder(out)
    t = cols["t"]
    written = []

    def save(fig, name):
        path = out / f"{log.name}.{name}.png"
        fig.tight_layout()
        try:
            write_figure(path, fig, dpi=100)  # atomically: the earlier PNG whole if this fails
        finally:
            if not show:
                plt.close(fig)
        written.append(str(path))

    if "err1" in cols:
        fig, axes = plt.subplots(3 if ref is not None else 1, 2, figsize=(11, 8 if ref is not None else 3.5),
                                 squeeze=False)  # fmt: skip
        for j in (1, 2):
            ax = axes[-1, j - 1]
            ax.plot(t, cols[f"err{j}"], lw=0.8)
            ax.set(title=f"link {j}: tracking error", xlabel="t [s]", ylabel="e [rad]")
            if ref is not None:
                n = len(ref["t"])
                q_d = ref[f"q{j}"][np.arange(len(t)) % n]
                axes[0, j - 1].plot(t, q_d, "--", lw=0.8, label="desired")
                axes[0, j - 1].plot(t, q_d + cols[f"err{j}"], lw=0.8, label="actual")
                axes[0, j - 1].set(title=f"link {j}: position", ylabel="q [rad]")
                axes[0, j - 1].legend(loc="upper right")
                dq_d = ref[f"dq{j}"][np.arange(len(t)) % n]
                axes[1, j - 1].plot(t, dq_d, "--", lw=0.8, label="desired")
                if f"dq{j}" in cols:
                    axes[1, j - 1].plot(t, cols[f"dq{j}"], lw=0.8, label="actual")
                axes[1, j - 1].set(title=f"link {j}: velocity", ylabel="qd [rad/s]")
                axes[1, j - 1].legend(loc="upper right")
        save(fig, "tracking")
    elif "dq1" in cols:
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.5))
        for j in (1, 2):
            axes[j - 1].plot(t, cols[f"dq{j}"], lw=0.8)
            axes[j - 1].set(title=f"link {j}: velocity", xlabel="t [s]", ylabel="qd [rad/s]")
        save(fig, "velocity")
    for name, (title, unit, names) in GROUPS.items():
        present = [c for c in names if c in cols]
        if not present:
            continue
        fig, ax = plt.subplots(figsize=(8, 3.5))
        for c in present:
            ax.plot(t, cols[c], lw=0.9, label=c)
        ax.set(title=title, xlabel="t [s]", ylabel=unit)
        ax.legend(loc="best")
        save(fig, name)
    if show:
        plt.show()
    return written
