"""The shape of what ``hopper-cosim reproduce`` writes, with the numbers left out.

``report.md``, ``metrics.json`` and the figures are read by people and by scripts: the report's
wording, tables and verdicts, the metrics file's keys and verdicts, each figure's titles, axis
labels, legends and what each line plots. Their *numbers* are checked elsewhere against the
physics; their *shape* is recorded once in ``tests/data/reproduction_shape.json`` and each run
of the reproduction test compares with it, so that a change of any of them is a decision, not
an accident. After a deliberate change, record the new shape and read its diff before committing:

    python tests/support/reproduction_shape.py

Numbers become ``#``; a figure line keeps its label, style, length and its range to three
significant digits (what the eye reads off a plot).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

RECORDED = Path(__file__).resolve().parents[1] / "data" / "reproduction_shape.json"

_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def masked(text: str) -> str:
    """``text`` with every number replaced by ``#``."""
    return _NUMBER.sub("#", text)


def report_shape(text: str) -> list[str]:
    """The report's lines, numbers masked."""
    return [masked(line) for line in text.splitlines()]


def metrics_shape(value, path: str = "") -> list[str]:
    """Every key path of ``metrics.json``, each with the kind of its value: ``number``, the
    text (numbers masked) or the truth value of a leaf, the length of a list."""
    if isinstance(value, dict):
        return [line for key in sorted(value) for line in metrics_shape(value[key], f"{path}/{key}")]
    if isinstance(value, list):
        if value and all(isinstance(item, dict) for item in value):
            keys = sorted({key for item in value for key in item})
            merged = {key: next(item[key] for item in value if key in item) for key in keys}
            return [f"{path}: list of {len(value)}"] + metrics_shape(merged, f"{path}[]")
        return [f"{path}: list of {len(value)}"]
    if isinstance(value, bool) or value is None:
        return [f"{path} = {value}"]
    if isinstance(value, (int, float)):
        return [f"{path}: number"]
    return [f"{path} = {masked(str(value))}"]


def _range(values) -> list:
    import numpy as np

    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return [float(f"{finite.min():.3g}"), float(f"{finite.max():.3g}")] if finite.size else []


def figure_shape(figure) -> dict:
    """A figure's titles, labels, legends, lines, shaded spans and axis sharing."""
    from matplotlib.colors import to_hex

    axes = figure.axes
    shape = {"size": [float(v) for v in figure.get_size_inches()], "axes": []}
    for axis in axes:
        legend = axis.get_legend()
        shape["axes"].append({
            "title": axis.get_title(), "xlabel": axis.get_xlabel(), "ylabel": axis.get_ylabel(),
            "shares x with the first": bool(axis is axes[0] or axis.get_shared_x_axes().joined(axes[0], axis)),
            "legend": None if legend is None else {"texts": [t.get_text() for t in legend.get_texts()],
                                                   "fontsize": float(legend.get_texts()[0].get_fontsize()) if legend.get_texts() else None},
            "lines": [{"label": line.get_label(), "color": to_hex(line.get_color()), "style": line.get_linestyle(),
                       "width": float(line.get_linewidth()), "points": len(line.get_ydata()), "y": _range(line.get_ydata()),
                       "x": _range(line.get_xdata())} for line in axis.get_lines()],
            "spans": [{"label": patch.get_label(), "color": to_hex(patch.get_facecolor()), "alpha": patch.get_alpha()}
                      for patch in axis.patches],
            "texts": [masked(text.get_text()) for text in axis.texts],
        })
    return shape


def shape_of(out_dir: Path, figures: list[dict]) -> dict:
    """The whole shape of a reproduction folder, with the figure shapes captured while it was made."""
    return {"report.md": report_shape((out_dir / "report.md").read_text()),
            "metrics.json": metrics_shape(json.loads((out_dir / "metrics.json").read_text())),
            "figures": figures}


def differences(found: dict, recorded: dict, limit: int = 20) -> list[str]:
    """The first ``limit`` differences between two shapes, each as where, recorded, found."""
    out: list[str] = []

    def walk(a, b, where: str) -> None:
        if len(out) >= limit:
            return
        if isinstance(a, dict) and isinstance(b, dict):
            for key in list(dict.fromkeys([*b, *a])):
                walk(a.get(key), b.get(key), f"{where}/{key}")
        elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
            for index, (x, y) in enumerate(zip(a, b)):
                walk(x, y, f"{where}[{index}]")
        elif a != b:
            out.append(f"{where}: recorded {json.dumps(b)[:300]}, found {json.dumps(a)[:300]}")

    walk(found, recorded, "")
    return out


def looked_at(figure) -> dict:
    """What a test reads of a finished figure before it is rendered: its shape, the titles of
    the axes a legend covers once laid out as ``figure_png`` lays it out, and (drop and soft
    figures) whether every axis shades the disturbance."""
    record = {"shape": figure_shape(figure), "title": figure.axes[0].get_title(), "covered": [], "shaded": None}
    if "drop" in record["title"] or "soft" in record["title"]:
        labels = {p.get_label() for axis in figure.axes for p in axis.patches}
        record["shaded"] = all(len(axis.patches) > 0 for axis in figure.axes) and bool(labels & {"soft ground", "ground 5 cm lower"})
    figure.tight_layout()
    renderer = figure.canvas.get_renderer()
    for legend in (a.get_legend() for a in figure.axes):
        if legend is not None:
            box = legend.get_window_extent(renderer)
            record["covered"] += [record["title"] for a in figure.axes if box.overlaps(a.get_window_extent(renderer))]
    return record


def capture(monkeypatch) -> list[dict]:
    """A list that fills with :func:`looked_at` of each figure the reproduction renders while
    ``monkeypatch`` (pytest's) holds."""
    import cosim.reproduction.figures as figures

    records: list[dict] = []
    real = figures.figure_png

    def recording(figure):
        records.append(looked_at(figure))
        return real(figure)

    monkeypatch.setattr(figures, "figure_png", recording)
    return records


def main() -> int:
    """Run the reproduction in a scratch folder and record its shape."""
    import tempfile

    import pytest

    from cosim.cli import main as cli

    with tempfile.TemporaryDirectory(prefix="hopper-cosim-shape-") as scratch, pytest.MonkeyPatch.context() as patch:
        records = capture(patch)
        if cli(["reproduce", "--out-dir", str(Path(scratch) / "reproduction")]) != 0:
            return 1
        shape = shape_of(Path(scratch) / "reproduction", [r["shape"] for r in records])
    RECORDED.parent.mkdir(parents=True, exist_ok=True)
    RECORDED.write_text(json.dumps(shape, indent=1, sort_keys=False) + "\n")
    print(f"recorded {RECORDED}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
