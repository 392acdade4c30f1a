"""Error over time per channel as a PNG (needs matplotlib: the ``plot`` extra)."""

from __future__ import annotations

import os
import tempfile

from vrmltools.anim.diff import DiffReport


def plot_errors(report: DiffReport, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, (rotations, values) = pyplot.subplots(2, 1, figsize=(10, 7), sharex=True)
    for c in report.channels:
        axes = rotations if c.unit == "degrees" else values
        axes.plot(c.times, c.errors, label=f"{c.channel.object}.{c.channel.field}")
    rotations.set_ylabel("rotation error (degrees)")
    values.set_ylabel("value error (scene units)")
    values.set_xlabel("time (s)")
    for axes in (rotations, values):
        if axes.lines and len(axes.lines) <= 12:
            axes.legend(fontsize="small")
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=os.path.dirname(os.path.abspath(path)))
    os.close(fd)
    try:
        figure.savefig(tmp, dpi=100)
        os.replace(tmp, path)  # atomic, as every output
    finally:
        pyplot.close(figure)
        if os.path.exists(tmp):
            os.unlink(tmp)
