"""Error over time as a PNG, or as the format the file's name says (SVG, PDF ...; needs
matplotlib: the ``plot`` extra).

Three panels, what a person looks at first: the worst joint's world-space error per
hierarchy, then per-channel rotation and value errors.  The channels with the largest errors
are named (object.field and the interpolator, since several interpolators may drive one
field); the rest are drawn in grey.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from vrmltools.anim.diff import ChannelError, DiffReport
from vrmltools.io import write_bytes

NAMED = 8  # channels named in a panel's legend; the others are grey
NEEDS_LATEX = {"pgf"}  # matplotlib lists it, but writes it only with a TeX installed


def plot_format(path: str) -> str | None:
    """The image format a plot at ``path`` is written in (by its suffix, PNG without one),
    or None when matplotlib writes no such format."""
    from matplotlib.backend_bases import FigureCanvasBase

    suffix = Path(path).suffix.lower().removeprefix(".") or "png"
    known = FigureCanvasBase.get_supported_filetypes().keys() - NEEDS_LATEX
    return suffix if suffix in known else None


def plot_errors(report: DiffReport, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, (joints, rotations, values) = pyplot.subplots(3, 1, figsize=(10, 9), sharex=True)
    for j in report.joints:
        if j.times.size and j.errors.size:
            joints.plot(j.times, j.errors.max(axis=1), label=f"{j.hierarchy} ({j.joints} {j.kind})")
    _channels(rotations, [c for c in report.channels if c.unit == "degrees"])
    _channels(values, [c for c in report.channels if c.unit != "degrees"])
    joints.set_ylabel("worst joint error\n(scene units)")
    rotations.set_ylabel("rotation error\n(degrees)")
    values.set_ylabel("value error\n(scene units)")
    values.set_xlabel("time (s)")
    summary = report.summary
    figure.suptitle("passed" if summary["passed"] else "over tolerance")
    for axes in (joints, rotations, values):
        if axes.get_legend_handles_labels()[0]:
            axes.legend(fontsize="small", loc="upper right")
    _save(figure, path, pyplot)


def _channels(axes: Any, channels: list[ChannelError]) -> None:
    ranked = sorted(channels, key=lambda c: c.max_error, reverse=True)
    for rank, c in enumerate(ranked):
        if rank < NAMED and c.max_error > 0:
            label = f"{c.channel.object}.{c.channel.field} ({c.channel.interpolator})"
            axes.plot(c.times, c.errors, label=label)
        else:
            axes.plot(c.times, c.errors, color="0.75", linewidth=0.8)


def _save(figure: Any, path: str, pyplot: Any) -> None:
    png = io.BytesIO()
    try:
        figure.savefig(png, format=plot_format(path) or "png", dpi=100)
    finally:
        pyplot.close(figure)
    write_bytes(path, png.getvalue())  # atomic, as every output
