"""The strip chart of the two display channels (the lab PC's real-time plot),
drawn in text: a pure function of the samples."""

from __future__ import annotations

import math


def render(samples, width: int, height: int) -> list[list[tuple[str, str]]]:
    """Rows of (style, text) fragments: User1 as '*', User2 as '+', zero as
    '-', autoscaled to the samples shown; the scale on the left."""
    width = max(10, width)
    height = max(3, height)
    label_w = 10
    plot_w = width - label_w - 1
    data = list(samples)[-plot_w:]
    values = [v for pair in data for v in pair if math.isfinite(v)]
    lo, hi = (min(values), max(values)) if values else (-1.0, 1.0)
    if hi - lo < 1e-12:
        lo, hi = lo - 1.0, hi + 1.0
    pad = 0.05 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    grid = [[" "] * plot_w for _ in range(height)]

    def row_of(v):
        return int(round((hi - v) / (hi - lo) * (height - 1)))

    if lo < 0 < hi:
        z = row_of(0.0)
        for x in range(plot_w):
            grid[z][x] = "-"
    for x, (a, b) in enumerate(data):
        for v, mark in ((b, "+"), (a, "*")):
            if math.isfinite(v):
                grid[min(height - 1, max(0, row_of(v)))][x] = mark
    styles = {"*": "class:chart.one", "+": "class:chart.two", "-": "class:chart.zero", " ": ""}
    rows = []
    for y in range(height):
        label = f"{hi:>9.3g} " if y == 0 else f"{lo:>9.3g} " if y == height - 1 else " " * label_w
        line = [("class:chart.scale", label)]
        run_char, run_len = None, 0
        for ch in grid[y] + [None]:  # runs of one character: few fragments to draw
            if ch == run_char:
                run_len += 1
                continue
            if run_char is not None:
                line.append((styles[run_char], run_char * run_len))
            run_char, run_len = ch, 1
        rows.append(line)
    return rows
