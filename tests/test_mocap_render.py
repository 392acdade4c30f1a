"""The converted figure as a browser draws it: view3dscene renders a frame under Xvfb and
the figure stands upright in the picture (skipped without view3dscene, Xvfb or matplotlib)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from corpus import MOCAP
from vrmltools.cli import main

image = pytest.importorskip("matplotlib.image")
TOOLS = shutil.which("view3dscene") and shutil.which("xvfb-run")
CLIP = MOCAP / "02_01.bvh"  # a walk


@pytest.mark.skipif(not TOOLS, reason="view3dscene or xvfb-run not installed")
@pytest.mark.skipif(not CLIP.exists(), reason="../shared/mocap not present")
def test_view3dscene_draws_the_walker_upright(tmp_path: Path) -> None:
    world, png = tmp_path / "walk.wrl", tmp_path / "walk.png"
    assert main(["bvh", str(CLIP), "-o", str(world)]) == 0
    subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 640x480x24", "view3dscene", str(world),
         "--screenshot", "0.5", str(png)],
        check=True, timeout=120, capture_output=True, cwd=tmp_path,
    )  # fmt: skip
    pixels = image.imread(png)[..., :3]
    figure = np.abs(pixels - pixels[0, 0]).sum(axis=2) > 0.1  # not the background
    rows, columns = np.nonzero(figure)
    height, width = np.ptp(rows) + 1, np.ptp(columns) + 1
    assert figure.sum() > 1000  # something was drawn
    assert height > 2.5 * width  # a standing person, not lying down or splayed
