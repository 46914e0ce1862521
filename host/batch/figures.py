"""A sweep's figures: heat maps of the 2-norms over two numeric grid axes
(one panel for each value of the other grid axes), and, for random draws,
the distributions of the 2-norms and the 2-norms against each drawn
parameter.  PNG files in the sweep's folder."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from nsklab.traj.atomic import write_figure


def axis_label(name: str) -> str:
    """An axis name with its unit from the parameter table (a linked axis is a factor of the seed's values)."""
    from nsklab.host.core.parameters import PARAMETERS, canonical

    if len(name.split()) > 1:
        return f"{name} [x seed]"
    try:
        unit = PARAMETERS[canonical(name)].unit
    except ValueError:
        unit = ""
    return f"{name} [{unit}]" if unit else name


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def sweep_figures(out, axes, points, rows, spec) -> list[str]:
    from nsklab.host.interrupts import pyplot

    plt = pyplot()

    out = Path(out)
    written = []
    grid = list(spec.get("grid", {}))
    random = [a for a in axes if a not in grid]
    norms = np.array([[r[0], r[1]] for r in rows], dtype=float)
    ok = np.array([r[6] == "ok" for r in rows])
    values = {a: [p[i] for p in points] for i, a in enumerate(axes)}
    numeric = [a for a in grid if _numeric(values[a])]
    if len(numeric) >= 2:
        a, b = numeric[:2]
        others = [g for g in grid if g not in (a, b)]
        combos = list(itertools.product(*[sorted(set(values[o]), key=str) for o in others])) or [()]
        combos = combos[:6]
        xs, ys = sorted(set(values[a])), sorted(set(values[b]))
        fig, panels = plt.subplots(2, len(combos), figsize=(4.2 * len(combos), 7), squeeze=False)
        for c, combo in enumerate(combos):
            for link in range(2):
                total, count = np.zeros((len(ys), len(xs))), np.zeros((len(ys), len(xs)))
                for n in range(len(points)):  # over random draws too: the mean of the cell's runs that ended
                    if ok[n] and all(values[o][n] == v for o, v in zip(others, combo)):
                        cell = ys.index(values[b][n]), xs.index(values[a][n])
                        total[cell] += norms[n, link]
                        count[cell] += 1
                with np.errstate(invalid="ignore"):
                    grid_values = np.where(count > 0, total / count, np.nan)  # blank: every run stopped
                ax = panels[link, c]
                image = ax.imshow(grid_values, origin="lower", aspect="auto", cmap="viridis")
                ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs], rotation=45)
                ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
                ax.set_xlabel(axis_label(a))
                ax.set_ylabel(axis_label(b))
                title = ", ".join(f"{o}={v}" for o, v in zip(others, combo))
                ax.set_title(
                    f"link {link + 1} 2-norm [rad] (blank: stopped)" + (f"\n{title}" if title else ""), fontsize=9
                )
                fig.colorbar(image, ax=ax)
        fig.tight_layout()
        path = out / "heatmap.png"
        try:
            write_figure(path, fig, dpi=90)  # atomically: the earlier PNG whole if this fails
        finally:
            plt.close(fig)
        written.append(path.name)
    if random:
        fig, panels = plt.subplots(1, 1 + len(random[:4]), figsize=(4.2 * (1 + len(random[:4])), 3.6), squeeze=False)
        for link in range(2):
            panels[0, 0].hist(norms[ok, link], bins=30, alpha=0.6, label=f"link {link + 1}")
        panels[0, 0].set_xlabel("2-norm of e [rad]")
        panels[0, 0].set_ylabel("points")
        panels[0, 0].legend()
        for k, name in enumerate(random[:4], start=1):
            x = np.array(values[name], dtype=object)
            if _numeric(values[name]):
                for link in range(2):
                    panels[0, k].plot(x[ok].astype(float), norms[ok, link], ".", ms=3, label=f"link {link + 1}")
            panels[0, k].set_xlabel(axis_label(name))
            panels[0, k].set_ylabel("2-norm [rad]")
        fig.tight_layout()
        path = out / "distributions.png"
        try:
            write_figure(path, fig, dpi=90)
        finally:
            plt.close(fig)
        written.append(path.name)
    return written
