"""The optimiser's history: a CSV per run and the report's Figure 7 as a PNG."""

from __future__ import annotations

import io
import math
from pathlib import Path

from firmware_tools.io.fileio import atomic_write_bytes, atomic_write_text
from firmware_tools.optimise.driver import GenerationRecord

COLUMNS = ("generation", "evaluations", "sigma", "best1", "best2", "best3", "best4", "best5",
           "mean", "valid_fraction", "best_so_far")


def _fmt(v: float) -> str:
    return "" if (isinstance(v, float) and math.isnan(v)) else repr(float(v)) \
        if isinstance(v, float) else str(v)


def history_csv(history: list[GenerationRecord]) -> str:
    lines = [",".join(COLUMNS)]
    for r in history:
        best = list(r.best5) + [math.nan] * (5 - len(r.best5))
        row = [r.generation, r.evaluations, r.sigma, *best, r.mean, r.valid_fraction,
               r.best_so_far]
        lines.append(",".join(_fmt(v) for v in row))
    return "\n".join(lines) + "\n"


def write_history(path: str | Path, history: list[GenerationRecord]) -> Path:
    return atomic_write_text(path, history_csv(history))


#: matplotlib's tab10 colours for the 5 best of a generation; the best so far in black.
_COLOURS = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189))
_SIZE = (770, 462)  # px: 7 x 4.2 in at 110 dpi, the size the matplotlib figure had
_SS = 2  # drawn at twice the size and reduced: smooth lines without an anti-aliasing renderer


def _ticks(lo: float, hi: float, most: int = 7) -> list[float]:
    """Round tick values (1, 2 or 5 times a power of ten apart) covering [lo, hi]."""
    span = hi - lo
    if not (math.isfinite(span) and span > 0):
        return [lo]
    raw = span / (most - 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9)
    return [k * step for k in range(first, int(math.floor(hi / step + 1e-9)) + 1)]


def _label(v: float, step: float) -> str:
    digits = max(0, -math.floor(math.log10(step) + 1e-9)) if step > 0 else 0
    return f"{v:.{digits}f}"


def write_figure7(path: str | Path, history: list[GenerationRecord], title: str) -> Path:
    """Score of the 5 best individuals per generation (the report's Figure 7), as a PNG.

    Drawn with Pillow (installed with matplotlib, which needs it), not matplotlib: importing
    and rendering a matplotlib figure cost every ``optimise`` about half a second, a third
    of a whole warm 90 x 200 GA run, for one chart of six lines. Deterministic bytes: same
    history and title, same file."""
    from PIL import Image, ImageDraw, ImageFont

    W, H = _SIZE[0] * _SS, _SIZE[1] * _SS
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=11 * _SS)
    small = ImageFont.load_default(size=9 * _SS)
    left, right, top, bottom = 78 * _SS, W - 16 * _SS, 34 * _SS, H - 50 * _SS

    gens = [r.generation for r in history]
    series = [[r.best5[k] if len(r.best5) > k and math.isfinite(r.best5[k]) else math.nan
               for r in history] for k in range(5)]
    so_far = [r.best_so_far if math.isfinite(r.best_so_far) else math.nan for r in history]
    finite = [v for r in history for v in (*r.best5, r.best_so_far) if math.isfinite(v)]
    if finite:  # invalid / heavily penalised candidates would squash the curves
        hi = max(finite)
        lo = min(history[0].best_so_far if math.isfinite(history[0].best_so_far) else hi,
                 sorted(finite)[len(finite) // 20])
        pad = 0.05 * (hi - lo or 1.0)
        ylo, yhi = lo - pad, hi + pad
    else:
        ylo, yhi = 0.0, 1.0
    xlo, xhi = (min(gens), max(gens)) if gens else (0, 1)
    if xhi == xlo:
        xlo, xhi = xlo - 1, xhi + 1

    def px(g: float, v: float) -> tuple[float, float]:
        return (left + (g - xlo) / (xhi - xlo) * (right - left),
                bottom - (v - ylo) / (yhi - ylo) * (bottom - top))

    grid = (230, 230, 230)
    for axis, (a, b) in (("x", (xlo, xhi)), ("y", (ylo, yhi))):
        ts = _ticks(a, b)
        step = ts[1] - ts[0] if len(ts) > 1 else 1.0
        for t in ts:
            text = _label(t, step)
            if axis == "x":
                x = px(t, ylo)[0]
                d.line([(x, top), (x, bottom)], fill=grid, width=_SS)
                d.line([(x, bottom), (x, bottom + 4 * _SS)], fill="black", width=_SS)
                d.text((x, bottom + 6 * _SS), text, fill="black", font=small, anchor="ma")
            else:
                y = px(xlo, t)[1]
                d.line([(left, y), (right, y)], fill=grid, width=_SS)
                d.line([(left - 4 * _SS, y), (left, y)], fill="black", width=_SS)
                d.text((left - 6 * _SS, y), text, fill="black", font=small, anchor="rm")

    def polyline(ys: list[float], colour: tuple[int, int, int] | str, width: int) -> None:
        run: list[tuple[float, float]] = []
        for g, v in [*zip(gens, ys, strict=True), (0, math.nan)]:
            if math.isfinite(v) and ylo <= v <= yhi:
                run.append(px(g, v))
                continue
            if len(run) > 1:
                d.line(run, fill=colour, width=width, joint="curve")
            run = []

    for k in range(5):
        polyline(series[k], _COLOURS[k], _SS)
    polyline(so_far, "black", 3 * _SS)
    d.rectangle([left, top, right, bottom], outline="black", width=_SS)
    d.text(((left + right) / 2, top - 8 * _SS), title, fill="black", font=font, anchor="md")
    d.text(((left + right) / 2, H - 12 * _SS), "generation", fill="black", font=font,
           anchor="md")
    ylabel = Image.new("RGB", (60 * _SS, 16 * _SS), "white")
    ImageDraw.Draw(ylabel).text((30 * _SS, 8 * _SS), "score", fill="black", font=font,
                                anchor="mm")
    ylabel = ylabel.rotate(90, expand=True)
    img.paste(ylabel, (6 * _SS, (top + bottom) // 2 - ylabel.height // 2))

    entries = [(f"#{k + 1} of the generation", _COLOURS[k], _SS) for k in range(5)]
    entries.append(("best so far", (0, 0, 0), 3 * _SS))
    row, box_w = 14 * _SS, 170 * _SS
    x0, y0 = right - box_w - 8 * _SS, bottom - row * len(entries) - 14 * _SS
    d.rectangle([x0, y0, right - 8 * _SS, bottom - 8 * _SS], fill="white",
                outline=(200, 200, 200), width=_SS)
    for i, (label, colour, width) in enumerate(entries):
        y = y0 + 10 * _SS + i * row
        d.line([(x0 + 6 * _SS, y), (x0 + 30 * _SS, y)], fill=colour, width=width)
        d.text((x0 + 36 * _SS, y), label, fill="black", font=small, anchor="lm")

    img = img.reduce(_SS)  # a box filter: a tenth of a Lanczos resize's time
    buf = io.BytesIO()
    img.save(buf, format="png", compress_level=3)
    return atomic_write_bytes(path, buf.getvalue())
