"""`rpl identify thesis`: Section 5.4's identification on the emulated arm,
its table, DIR/identified.json, DIR/identified.md and the figures (like
Figures 5.4-5.9: friction against velocity with the fit, the gamma fit for
ws, torque against position in pre-sliding for beta0)."""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

from nsklab.host.identify.failures import ExperimentStopped, IdentificationFailed, advice, check_finite, step
from nsklab.host.identify.thesis import SEED, identify_link
from nsklab.host.interrupts import held_sigint
from nsklab.traj import LabFileError, safefile
from nsklab.traj.atomic import check_replaceable, make_folder, write_figure, write_text

UNITS = {"fc": "N m", "fs": "N m", "ws": "rad/s", "beta0": "N m/rad", "beta1": "N m s/rad", "beta2": "N m s/rad"}


def identify(links, lugre, noise: float = 0.0, out=None, true_given: bool = False) -> tuple[str, list[str]]:
    try:
        results = {link: identify_link(link, lugre, noise) for link in links}
    except IdentificationFailed as exc:  # one line with what to do; nothing written
        raise exc.advised(advice(true_given, noise)) from exc
    against = "true" if true_given else "seed"
    lines = [f"{'':6} {'parameter':>9} {against:>12} {'identified':>12} {'95 % CI':>12} {'error':>8}"]
    doc = {
        "method": "thesis (Section 5.4: four experiments a link)",
        "noise_counts": noise,
        "experiment": "sinusoidal torque, break-away ramps, constant velocities under PD, pre-sliding sine",
    }
    for link, r in results.items():
        reference = lugre[link - 1] if true_given else SEED[link]
        entry = {}
        for name, e in r.estimates.items():
            ref = getattr(reference, name)
            ci = "+-" + format(e.ci95, ".3g")
            lines.append(f"{'link ' + str(link):6} {name:>9} {ref:12.5g} {e.value:12.5g} {ci:>12} "
                         f"{error_text(e.value, ref)}")  # fmt: skip
            entry[name] = {"value": float(e.value), "ci95": float(e.ci95), "unit": UNITS[name]}
        entry["beta1"] = {"value": None, "ci95": None, "unit": UNITS["beta1"],
                          "note": "not identified by this method (nor by the seed)"}  # fmt: skip
        doc[f"link{link}"] = entry
    table = "\n".join(lines)
    written = []
    if out is not None:
        out = Path(out)
        ident = {
            k: ({n: v for n, v in d.items() if n != "beta1"} if k.startswith("link") else d) for k, d in doc.items()
        }
        with held_sigint(f"the identification was written whole: {out / 'identified.json'}, .md and figures"):
            # the results whole or not begun: a Ctrl-C lands after them (the seventh probe:
            # one during the figures left identified.json without them); identified.json, the set's summary, last
            make_folder(out)
            figures = _figures(out, results)
            write_text(out / "identified.md", "# Friction identification (Section 5.4)\n\n```\n" + table + "\n```\n")
            write_text(out / "identified.json", json.dumps(ident, indent=2) + "\n")
        written = ["identified.json", "identified.md", *figures]
    return table, written


def _figures(out: Path, results) -> list[str]:
    from nsklab.host.interrupts import pyplot

    plt = pyplot()

    names = []
    for link, r in results.items():
        e, d = r.estimates, r.data
        fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
        cv = d["coulomb_viscous"]
        ax[0].plot(cv["v"], cv["f"], ".", ms=1.5, label="tau - J qdd")
        v = np.linspace(cv["v"].min(), cv["v"].max(), 200)
        ax[0].plot(v, e["fc"].value * np.sign(v) + e["beta2"].value * v, "r", label="Fc sgn(v) + beta2 v")
        st = d["stribeck"]
        ax[0].plot(st["v"], st["f"], "ko", ms=3, label="steady, slow motion")
        ax[0].set(xlabel="q_dot [rad/s]", ylabel="friction [N m]", title=f"link {link}: friction against velocity")
        ax[0].legend(fontsize=7)
        ax[1].plot(st["v_used"] ** 2, st["gamma"], "ko")
        x = np.linspace(0, (st["v_used"] ** 2).max() if len(st["v_used"]) else 1, 50)
        ax[1].plot(x, -x / e["ws"].value ** 2, "r")
        ax[1].set(xlabel="v^2 [rad^2/s^2]", ylabel="gamma", title=f"gamma fit: ws = {e['ws'].value:.4g} rad/s")
        ps = d["presliding"]
        ax[2].plot(ps["q"] * 1e3, ps["tau"], ".", ms=1.5)
        ax[2].plot(ps["q"] * 1e3, e["beta0"].value * ps["z"] + ps["intercept"], "r", lw=0.8,
                   label="beta0 z + c (LuGre's pre-sliding loop)")  # fmt: skip
        ax[2].legend(fontsize=7)
        ax[2].set(
            xlabel="displacement [mrad]", ylabel="torque [N m]", title=f"pre-sliding: beta0 = {e['beta0'].value:.4g}"
        )
        names.append(_save(fig, out / f"identify_link{link}.png"))
    return names


ONESHOT_RESULTS = ("identified.json", "identified.md", "oneshot_link1.png", "oneshot_link2.png")
"""What `identify oneshot --out DIR` writes beside DIR/experiment/ (the fourth probe: a Ctrl-C during a
second identification into DIR left the first's identified.json naming the second's experiment)."""


EXPERIMENT_FILES = ("traj.tra", "aaa.c", "addresss.c")  # what run_experiment writes over, beside its upload


def error_text(value: float, true: float) -> str:
    """The table's error column: the relative error in %, or the difference
    itself when the true value is 0 (the eleventh probe: a true beta2 of 0,
    which --true takes, was a ZeroDivisionError, exit 70; 1e-300 printed a
    300-digit percentage; the thirteenth: 5e-324, a double's smallest,
    gave +inf%).  A percentage beyond a double is said as the difference."""
    percent = 100 * (value - true) / true if true != 0 else math.inf
    if not math.isfinite(percent):
        return f"{value - true:+.3g} (true {true:.3g})"
    return f"{percent:+7.1f}%" if abs(percent) < 1e6 else f"{percent:+.2e}%"


def _check_experiment_folder(place: Path) -> None:
    """DIR/experiment, where oneshot writes its lab files and upload: absent,
    or a real folder that an earlier oneshot experiment filled (its upload's
    sidecar there) -- else one line before anything runs (the eighth probe: a
    user's own aaa.c and addresss.c there were replaced without a copy, and
    a link there was followed out of DIR)."""
    if os.path.islink(place):
        raise LabFileError(f"{place}: is a symlink; the experiment's lab files are written in a real folder -- "
                           "remove the link, or give another --out")  # fmt: skip
    if not os.path.isdir(place):
        return  # absent (made), or a file there: make_folder says so
    for name in (*EXPERIMENT_FILES, "traj.tra.json", "aaact.c", "aaaref.c", "aaact.c.json", "aaact.c.rec.npz"):
        check_replaceable(place / name)  # a FIFO or folder there refused before any is written (the fourteenth
        # probe: a FIFO aaact.c was refused after the lab files were written beside it)
    theirs = [name for name in EXPERIMENT_FILES if os.path.lexists(place / name)]
    if theirs and not _oneshot_excitation_in(place):
        raise LabFileError(f"{place}: holds {', '.join(theirs)} that no identify oneshot experiment wrote (no "
                           "traj.tra.json of oneshot's excitation beside them); the experiment would replace them -- "
                           "move them away, or give another --out")  # fmt: skip


def _oneshot_excitation_in(place: Path) -> bool:
    """Whether `place` is an earlier oneshot experiment's folder: its
    traj.tra.json, written first, names oneshot's excitation (an upload's
    aaact.c.json alone is no sign: the ninth probe's `rpl run` folder was
    taken for one and its lab files replaced)."""
    from nsklab.host.identify.oneshot import EXCITATION
    from nsklab.traj.tra import NOTE_BYTES, points_name

    note = points_name(place / "traj.tra")
    if not os.path.isfile(note) or os.path.islink(note):
        return False
    try:
        info = safefile.read_json(note, NOTE_BYTES, 4, place, "a note of the cycle's points")
    except LabFileError:
        return False
    return isinstance(info, dict) and info.get("generator") == EXCITATION


def own_results(figures) -> dict:
    """atomic.check_own_outputs's recognisers of an identification's files
    (identified.json names its method; identified.md begins with its title;
    the figures are matplotlib's)."""
    from nsklab.traj.atomic import drawn_by_matplotlib

    def summary(head: bytes) -> bool:
        return re.search(rb'"method":\s*"(thesis|oneshot) ', head) is not None

    def page(head: bytes) -> bool:
        return head.startswith(b"# Friction identification")

    return {"identified.json": summary, "identified.md": page, **dict.fromkeys(figures, drawn_by_matplotlib)}


def _retire_earlier_results(folder) -> None:
    """An earlier identification's results in `folder` removed once this
    run's experiment has changed experiment/ (done, stopped or cut): they
    name its log (the fourth probe: a cut second run left them naming the new
    one).  Only an identification's (identified.json of a oneshot run beside
    them), never on a refusal (the sixth probe: a refused run deleted them),
    never a user's file in a folder no identification wrote."""
    if folder is None:
        return
    summary = Path(folder) / "identified.json"
    if not summary.is_file() or summary.is_symlink():
        return
    try:
        from nsklab.traj import safefile

        data = safefile.read_json(summary, safefile.MIB, 8, folder, "an identification's summary")
    except Exception:  # unreadable: not known to be an identification's
        return
    if not (isinstance(data, dict) and str(data.get("method", "")).startswith("oneshot")):
        return
    from nsklab.host.batch.outputs import retire

    for name in ONESHOT_RESULTS:
        retire(Path(folder) / name)


def identify_oneshot(links, lugre, noise: float = 0.0, out=None, true_given: bool = False, from_log=None,
                     save_mode: int | None = None, controller: str = "PD", rigid_body: bool = False,
                     seed: int = 0) -> tuple[str, list[str]]:  # fmt: skip
    """`rpl identify oneshot`: the experiment (unless `from_log`), the joint
    estimate from the log alone, the table, DIR/identified.json and .md, the
    figures.  Returns (the table, the files written in `out`)."""
    import tempfile

    from nsklab.host.identify import joint, oneshot

    temporary = None
    try:
        if from_log is None:
            folder = Path(out) if out is not None else Path(temporary := tempfile.mkdtemp(prefix="rpl-oneshot-"))
            new = [p for p in (folder, folder / "experiment") if not os.path.lexists(p)]  # made by this call
            if out is not None:
                for name in ONESHOT_RESULTS:  # a folder or FIFO there is refused, never removed as a result
                    check_replaceable(folder / name)
                _check_experiment_folder(folder / "experiment")
            try:
                log = oneshot.run_experiment(folder / "experiment", lugre if true_given else None, noise, seed,
                                             controller, 0 if save_mode is None else save_mode)  # fmt: skip
            except ExperimentStopped as exc:  # what was saved is kept, as rpl run keeps it
                _retire_earlier_results(folder if out is not None else None)
                kept = "" if temporary is not None else f"; what was saved is in {folder / 'experiment'}"
                raise ExperimentStopped(f"{exc}{kept}") from exc
            except KeyboardInterrupt:  # Ctrl-C before any upload: no folder of lab files alone is left behind
                _retire_earlier_results(folder if out is not None else None)
                if folder / "experiment" in new and not any((folder / "experiment").glob("aaact.c*")):
                    import shutil

                    shutil.rmtree(folder / "experiment", ignore_errors=True)
                    if folder in new and not any(folder.iterdir()):
                        folder.rmdir()
                raise
            _retire_earlier_results(folder if out is not None else None)
        else:
            log = Path(from_log)
        q, tau, notes = oneshot.read_log(log, save_mode)
        what = f"identify oneshot ({log})"
        with step(what, "the LuGre parameters"):
            result = joint.estimate(q, tau, rigid_body=rigid_body)
        for key in (f"link{link}" for link in links):
            check_finite(f"{what}, {key.replace('link', 'link ')}", result.estimates[key], intervals=False)
    except IdentificationFailed as exc:
        raise exc.advised(advice(true_given, noise) if from_log is None else "the log cannot give them") from exc
    finally:
        if temporary is not None:
            import shutil

            shutil.rmtree(temporary, ignore_errors=True)
    against = "true" if true_given else "seed"
    lines = [f"{'':6} {'parameter':>9} {against:>12} {'identified':>12} {'95 % CI':>12} {'error':>8}"]
    experiment = ("the lab log " + str(log)) if from_log is not None else (
        f"{controller} tracking the oneshot traj.tra once (a slow exponential sweep each way from rest, "
        f"a fast sine), saved in mode {0 if save_mode is None else save_mode}: {log}")  # fmt: skip
    doc = {
        "method": "oneshot (all six LuGre parameters of a link from one log, jointly: windowed momentum balance, "
                  "nonlinear least squares, Newey-West 95 % intervals)",
        "experiment": experiment,
        "noise_counts": noise if from_log is None else None,
        "diagnostics": {"records": int(len(q)), "windows": result.windows, "filter_ticks": result.filter_ticks,
                        "log_noise_counts": round(result.noise_counts, 3),
                        "rms_residual_Nm": {k: round(v, 5) for k, v in result.rms_residual.items()},
                        "starts_spread": {k: float(f"{v:.3g}") for k, v in result.starts_agree.items()},
                        "start_deflection_rad": {k: float(f"{v:.4g}") for k, v in result.start_deflection.items()},
                        "notes": notes},
    }  # fmt: skip
    for link in links:
        key = f"link{link}"
        reference = lugre[link - 1] if true_given else SEED[link]
        entry = {}
        for name in joint.NAMES:
            e, ref = result.estimates[key][name], getattr(reference, name)
            flag = "" if e.identifiable else "  poorly identifiable" + (f" ({e.note})" if e.note else "")
            ci = "+-" + format(e.ci95, ".3g")
            lines.append(f"{'link ' + str(link):6} {name:>9} {ref:12.5g} {e.value:12.5g} {ci:>12} "
                         f"{error_text(e.value, ref)}{flag}")  # fmt: skip
            entry[name] = {
                "value": e.value,
                "ci95": _finite(e.ci95),
                "unit": UNITS[name],
                "identifiable": e.identifiable,
                **({"note": e.note} if e.note else {}),
            }
        doc[key] = entry
    if rigid_body:
        doc["rigid"] = {}
        for name, e in result.estimates["rigid"].items():
            flag = "" if e.identifiable else "  poorly identifiable" + (f" ({e.note})" if e.note else "")
            lines.append(f"{'arm':6} {name:>9} {'':>12} {e.value:12.5g} {'+-' + format(e.ci95, '.3g'):>12}{flag}")
            doc["rigid"][name] = {"value": e.value, "ci95": _finite(e.ci95), "unit": "kg m^2",
                                  "identifiable": e.identifiable}  # fmt: skip
    lines += [f"note: {n}" for n in notes]  # what was read how (aaa.c against the log's columns): said here too
    if out is None:
        lines.append("nothing written (give --out DIR for identified.json, identified.md and the figures)")
    table = "\n".join(lines)
    written = []
    if out is not None:
        out = Path(out)
        md = ["# Friction identification in one experiment (rpl identify oneshot)", "", f"Experiment: {experiment}.",
              "", "```", table, "```", "",
              f"{result.windows} windows of {joint.WINDOW_TICKS} ticks, a Savitzky-Golay filter of "
              f"{result.filter_ticks} ticks (the log's noise: {result.noise_counts:.2f} counts rms about a local "
              "cubic). The intervals are statistical only (the filter's bias is not in them); a parameter whose "
              f"half-width exceeds {100 * joint.IDENTIFIABLE:g} % of its value is flagged as poorly "
              "identifiable."]  # fmt: skip
        with held_sigint(f"the identification was written whole: {out / 'identified.json'}, .md and figures"):
            # as identify's: whole or not begun, identified.json (the set's summary) last
            make_folder(out)
            figures = _oneshot_figures(out, result, links)
            write_text(out / "identified.md", "\n".join(md) + "\n")
            write_text(out / "identified.json", json.dumps(doc, indent=2) + "\n")
        written = ["identified.json", "identified.md", *figures]
    return table, written


def _save(fig, path: Path) -> str:
    """Write a figure (PNG, 90 dpi) and close it; returns its file name."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    try:
        write_figure(path, fig, dpi=90)  # atomically: the earlier PNG whole if this fails
    finally:
        plt.close(fig)
    return path.name


def _finite(x: float) -> float | None:
    """JSON has no infinity: an interval the data do not bound is null."""
    return x if np.isfinite(x) else None


def _oneshot_figures(out: Path, result, links) -> list[str]:
    from nsklab.host.identify import oneshot
    from nsklab.host.interrupts import pyplot

    plt = pyplot()

    names = []
    for link in links:
        d, e = result.data[f"link{link}"], result.estimates[f"link{link}"]
        fig, ax = plt.subplots(1, 3, figsize=(14, 3.8))
        ax[0].plot(d["v"], d["f_data"], ".", ms=2, label="log: (int tau - dP) / T")
        ax[0].plot(d["v"], d["f_model"], ".", ms=1, color="r", label="LuGre, identified")
        ax[0].set_xscale("symlog", linthresh=e["ws"].value)
        ax[0].tick_params(axis="x", labelrotation=45, labelsize=7)  # symlog's labels crowd near zero
        ax[0].set(xlabel="window's mean velocity [rad/s]", ylabel="mean friction [N m]",
                  title=f"link {link}: friction against velocity")  # fmt: skip
        ax[0].legend(fontsize=7)
        ax[1].plot(d["t"], d["f_data"], lw=0.8, label="log")
        ax[1].plot(d["t"], d["f_model"], lw=0.8, color="r", label="identified")
        ax[1].set(xlabel="t [s]", ylabel="mean friction [N m]", title="along the experiment")
        ax[1].legend(fontsize=7)
        pre = d["t"] < oneshot.SWEEP_SECONDS * 0.4  # the first sweep's start: the stick, then break-away
        ax[2].plot((d["q"][pre] - d["q"][pre][0]) * 1e3, d["f_data"][pre], ".", ms=2, label="log")
        ax[2].plot((d["q"][pre] - d["q"][pre][0]) * 1e3, d["f_model"][pre], color="r", lw=0.8, label="identified")
        ax[2].set(xlabel="displacement [mrad]", ylabel="mean friction [N m]",
                  title=f"from rest: beta0 = {e['beta0'].value:.4g}, beta1 = {e['beta1'].value:.3g}")  # fmt: skip
        ax[2].legend(fontsize=7)
        names.append(_save(fig, out / f"oneshot_link{link}.png"))
    return names
