"""`rpl report`: the thesis's experiment matrix on the emulator.

Controllers PD, CT, AC, ACS, ACD and CT + LuGre, and every law of the
firmware's table the seed lacks (ACD6), on the sine (0.8 rad, 0.2 Hz,
both joints) and on the circle of Section 5.1, Section 5.2's gains and initial
estimates, six saved cycles each after one unsaved cycle (as in the lab, where
F12 at a cycle end started saving); and the payload experiment of Figures 3.4
and 3.8 (PD, ACS, ACD and the new laws on the circle, a payload stepped in 2 s into
the saved cycles: payload_at counts from the saved window's start).  Writes
report.md (the table, and the seed's statements checked against it) and the
figures into a folder.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nsklab.firmware import TS
from nsklab.host.core.controllers import CONTROLLERS as LAW_FLAGS
from nsklab.host.core.controllers import SHOWN_AS
from nsklab.host.core.experiment import RunResult, run
from nsklab.host.core.spec import ExperimentSpec
from nsklab.traj.atomic import (
    check_output_folder,
    check_own_outputs,
    check_writable,
    drawn_by_matplotlib,
    output_folder,
    write_figure,
    write_text,
)

THESIS_CONTROLLERS = ("PD", "CT", "AC", "ACS", "ACD", "CTL")  # the statements of Sections 5.6 and 6.1 name these
CONTROLLERS = THESIS_CONTROLLERS + tuple(name for name in LAW_FLAGS if name not in THESIS_CONTROLLERS)
"""Every law of the firmware's table: the thesis's five (and CT + LuGre) first, then the emulator's own."""
NEW_LAWS = CONTROLLERS[len(THESIS_CONTROLLERS) :]
"""The emulator's own laws (ACD6): beside the thesis's in every experiment, the payload one too."""
LABELS = SHOWN_AS
PAYLOAD_KG = 5.0  # assumed: the thesis does not give the payload's mass


@dataclass
class Statement:
    text: str
    source: str
    holds: bool
    evidence: str


def _runs(cycles: int, progress) -> dict:
    results = {}
    plan = [(c, t, None) for t in ("sin", "circle") for c in CONTROLLERS]
    plan += [(c, "circle", PAYLOAD_KG) for c in ("PD", "ACS", "ACD", *NEW_LAWS)]
    for n, (controller, trajectory, payload) in enumerate(plan):
        kwargs = dict(payload=payload, payload_at=2.0) if payload else {}
        spec = ExperimentSpec(controller=controller, traj=trajectory, cycles=cycles, save_mode=5, warmup_cycles=1,
                              keep_estimates=controller in ("AC", "ACS", "ACD", *NEW_LAWS), **kwargs)  # fmt: skip
        results[(controller, trajectory, payload)] = run(spec)
        if results[(controller, trajectory, payload)].interrupted:  # Ctrl-C: the report ends, the rest not run
            raise KeyboardInterrupt
        progress(n + 1, len(plan), f"{LABELS.get(controller, controller)} on the {trajectory}"
                 + (f" with {payload:g} kg" if payload else ""))  # fmt: skip
    return results


def statements(results: dict) -> list[Statement]:
    """The seed's claims (Sections 5.6 and 6.1) on the sine, checked."""
    n = {c: results[(c, "sin", None)].norm2 for c in CONTROLLERS}

    def ratio(a, b):
        return n[a] / n[b]

    def show(r):
        return ", ".join(f"link {j + 1} {r[j]:.2f}" for j in range(2))

    half = ratio("ACD", "ACS")
    fifths = {c: ratio("ACD", c) for c in ("PD", "CT", "AC")}
    ac_ct = ratio("AC", "CT")
    better = {c: n[c] < n["PD"] for c in ("CT", "AC", "ACS", "ACD")}
    return [
        Statement("ACD about half of ACS", "5.6, 6.1", bool(np.all((half > 0.3) & (half < 0.7))),
                  f"2-norm ACD / ACS: {show(half)} (agrees if 0.3-0.7)"),
        Statement("ACD about a fifth of PD, CT and AC", "5.6, 6.1",
                  all(bool(np.all((r > 0.1) & (r < 0.33))) for r in fifths.values()),
                  "2-norm ACD / X: " + "; ".join(f"{c}: {show(r)}" for c, r in fifths.items())
                  + " (agrees if 0.1-0.33)"),
        Statement("AC about CT", "5.6", bool(np.all((ac_ct > 0.75) & (ac_ct < 1.33))),
                  f"2-norm AC / CT: {show(ac_ct)} (agrees if 0.75-1.33)"),
        Statement("all better than PD", "6.1", all(bool(np.all(v)) for v in better.values()),
                  "2-norm below PD's on both links: " + ", ".join(f"{c} {'yes' if np.all(v) else 'no'}"
                                                                     for c, v in better.items())),
    ]  # fmt: skip


def _table(results: dict, trajectory: str, payload=None) -> list[str]:
    header = (
        "| controller | link 1 2-norm [rad] | link 1 max abs e [rad] | link 2 2-norm [rad] | link 2 max abs e [rad] |"
    )
    rows = [header, "|---|---:|---:|---:|---:|"]
    for c in CONTROLLERS:
        r = results.get((c, trajectory, payload))
        if r is None:
            continue
        rows.append(
            f"| {LABELS.get(c, c)} | {r.norm2[0]:.4f} | {r.max_abs[0]:.5f} | {r.norm2[1]:.4f} | {r.max_abs[1]:.5f} |"
        )
    return rows


FIGURES = (*(f"errors_{t}_link{j}.png" for t in ("sin", "circle") for j in (1, 2)), "norms_sin.png",
           "norms_circle.png", "estimates_acd_sin.png", "payload_circle.png")  # fmt: skip
"""The figures the report writes beside report.md."""


def _figures(results: dict, out: Path) -> list[str]:
    from nsklab.host.interrupts import pyplot

    plt = pyplot()

    written = []

    def save(fig, name):
        assert name in FIGURES, name  # make_report checks FIGURES before the runs
        fig.tight_layout()
        try:
            write_figure(out / name, fig, dpi=90)  # atomically: the earlier PNG whole if this fails
        finally:
            plt.close(fig)
        written.append(name)

    for trajectory in ("sin", "circle"):
        r0 = results[("PD", trajectory, None)]
        t = np.arange(len(r0.errors)) * TS
        two = 2 * r0.points
        for j in (0, 1):  # Figures 5.21/5.22 (circle), 5.26-5.33 (sine): errors side by side
            fig, axes = plt.subplots(len(CONTROLLERS), 1, figsize=(9, 10), sharex=True, sharey=True)
            for ax, c in zip(axes, CONTROLLERS):
                r = results[(c, trajectory, None)]
                ax.plot(t[:two], r.errors[:two, j], lw=0.8)
                ax.set_ylabel(f"{LABELS.get(c, c)}\ne [rad]")
            axes[0].set_title(f"link {j + 1}: tracking error, first two saved cycles ({trajectory})")
            axes[-1].set_xlabel("t [s]")
            save(fig, f"errors_{trajectory}_link{j + 1}.png")
        fig, ax = plt.subplots(figsize=(8, 3.5))  # Figures 5.23/5.24, 5.32/5.33: the 2-norms
        x = np.arange(len(CONTROLLERS))
        for j in (0, 1):
            ax.bar(x + (j - 0.5) * 0.38, [results[(c, trajectory, None)].norm2[j] for c in CONTROLLERS], 0.38,
                   label=f"link {j + 1}")  # fmt: skip
        ax.set_xticks(x, [LABELS.get(c, c) for c in CONTROLLERS])
        ax.set(title=f"2-norm of the tracking error over six cycles ({trajectory})", ylabel="rad")
        ax.legend()
        save(fig, f"norms_{trajectory}.png")
    r = results[("ACD", "sin", None)]  # Figures 5.29-5.31: ACD's estimates
    t = np.arange(len(r.errors)) * TS
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for name in ("VF_p1", "VF_p2", "VF_p3"):
        axes[0].plot(t, r.estimates[name], lw=0.9, label=name[3:])
    for name in ("VF_beta01", "VF_beta11", "VF_beta31", "VF_beta02", "VF_beta12", "VF_beta32"):
        axes[1].plot(t, r.estimates[name], lw=0.9, label=name[3:])
    for name in ("VF_z01", "VF_z11", "VF_z02", "VF_z12"):
        axes[2].plot(t, r.estimates[name], lw=0.9, label=name[3:])
    # servo.c: tau += beta0 z + beta1 z_dot + beta3 q_dot, z_dot = q_dot - varphi z - ev (z in rad)
    units = ("p_hat [kg m^2]", "beta0 [N m/rad]; beta1, beta3 [N m s/rad]", "z_hat [rad]")
    for ax, title, unit in zip(axes, ("p_hat", "Q0 Q1 Q3 hat", "z_hat"), units):
        ax.set_title(f"ACD on the sine: {title}")
        ax.set_ylabel(unit)
        ax.legend(loc="right", fontsize=7)
    axes[-1].set_xlabel("t [s]")
    save(fig, "estimates_acd_sin.png")
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)  # Figures 3.4, 3.8: payload at t = 2 s
    for c in ("PD", "ACS", "ACD", *NEW_LAWS):
        rp = results[(c, "circle", PAYLOAD_KG)]
        tp = np.arange(len(rp.errors)) * TS
        for j in (0, 1):
            axes[j].plot(tp[: 2 * rp.points], rp.errors[: 2 * rp.points, j], lw=0.8, label=LABELS.get(c, c))
    for j in (0, 1):  # t counts from the first saved tick: the step is 2 s into the saved cycles (the timeline's)
        axes[j].axvline(2.0, color="grey", ls=":")
        axes[j].set(title=f"link {j + 1}: circle, {PAYLOAD_KG:g} kg payload stepped in at t = 2 s of the saved cycles",
                    ylabel="e [rad]")  # fmt: skip
        axes[j].legend()
    axes[-1].set_xlabel("t [s]")
    save(fig, "payload_circle.png")
    return written


REPORT_TITLE = "# The thesis's experiments on the emulator"  # report.md's first line: how a report is known


def report_markdown(results: dict, checks: list[Statement], figures: list[str], seconds: float, cycles: int) -> str:
    lines = [
        REPORT_TITLE,
        "",
        f"The thesis's six controllers and the emulator's own ({', '.join(NEW_LAWS) or 'none'}), "
        f"Section 5.2's gains and initial estimates, {cycles} saved cycles after one unsaved cycle, "
        "LuGre plant with Section 5.4's values.  2-norm: sqrt(sum e^2) over the saved cycles (2 ms samples).",
        "",
        "## Sine, 0.8 rad at 0.2 Hz on both joints",
        "",
        *_table(results, "sin"),
        "",
        "## Circle of Section 5.1 (r = 0.1 m about (0.48, 0) m, 4 s)",
        "",
        *_table(results, "circle"),
        "",
        f"## Payload: {PAYLOAD_KG:g} kg stepped in 2 s into the saved cycles (circle; the thesis's Figures 3.4, 3.8)",
        "",
        *_table(results, "circle", PAYLOAD_KG),
        "",
        "## The seed's statements, on the sine",
        "",
        "| statement | seed | agrees | evidence |",
        "|---|---|---|---|",
        *[f"| {s.text} | {s.source} | {'yes' if s.holds else 'no'} | {s.evidence} |" for s in checks],
        "",
        "## Figures",
        "",
        *[f"![{f}]({f})" for f in figures],
        "",
        f"Made by `rpl report` in {seconds:.1f} s.",
        "",
    ]
    return "\n".join(lines)


def make_report(out="report", cycles: int = 6, progress=None) -> tuple[Path, list[Statement], dict]:
    start = time.perf_counter()
    out = Path(out)
    check_output_folder(out, ("report.md", *FIGURES))  # a folder or FIFO there: refused now, not after the runs
    check_own_outputs(out, {"report.md": lambda head: head.startswith(REPORT_TITLE.encode()),
                            **dict.fromkeys(FIGURES, drawn_by_matplotlib)}, "rpl report")  # fmt: skip
    with output_folder(out):  # a folder made here is removed again when nothing could be written into it
        check_writable(out)  # a read-only folder refused before the runs, not after them
        results = _runs(cycles, progress or (lambda *a: None))
        checks = statements(results)
        from nsklab.host.interrupts import held_sigint

        # the figures and report.md as one generation: a Ctrl-C (or SIGTERM) while they are drawn lands after
        # them (the fourth probe: one left a new figure beside an earlier report.md and its other figures)
        with held_sigint(f"the report was written whole: {out / 'report.md'} and its figures"):
            figures = _figures(results, out)
            seconds = time.perf_counter() - start
            write_text(out / "report.md", report_markdown(results, checks, figures, seconds, cycles))
    return out / "report.md", checks, results


def run_report(out="report", cycles: int = 6) -> str:
    """`rpl report` with a progress bar (prompt-toolkit's, on a terminal)."""
    if sys.stdout.isatty():
        from prompt_toolkit.shortcuts import ProgressBar

        with ProgressBar(title="rpl report") as pb:
            counter = pb(range(1_000_000), label="experiments", total=15)
            iterator = iter(counter)

            def progress(done, total, what):
                counter.label = what
                next(iterator)

            path, checks, _ = make_report(out, cycles, progress)
            counter.done = True
    else:

        def progress(done, total, what):
            sys.stdout.write(f"[{done}/{total}] {what}\n")
            sys.stdout.flush()

        path, checks, _ = make_report(out, cycles, progress)
    agree = sum(s.holds for s in checks)
    return f"wrote {path} and its figures; the emulator agrees with {agree} of {len(checks)} of the seed's statements"


__all__ = ["RunResult", "make_report", "run_report", "statements"]
