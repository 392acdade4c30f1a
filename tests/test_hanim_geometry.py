"""Rest-pose plausibility: finite centres, left at +X, legs below the hips."""

from __future__ import annotations

import re

import vrmltools
from vrmltools.hanim import check_humanoids
from vrmltools.hanim.figure import figure_text

CENTRE = re.compile(r'(Joint \{ name "[^"]+") center \S+ \S+ \S+')


def codes(text: str) -> set[str]:
    return check_humanoids(vrmltools.parse(text)).codes


def test_figure_without_centres_is_not_judged():
    assert codes(CENTRE.sub(r"\1", figure_text(1))) == set()


def test_a_left_joint_without_its_mirror_is_compared_with_the_root():
    text = figure_text(1).replace('name "r_hip"', 'name "extra"')
    assert "H161" not in codes(text)
    moved = text.replace('name "l_hip" center 0.1 0.9 0', 'name "l_hip" center -0.1 0.9 0')
    assert "H161" in codes(moved)


def test_swapping_every_side_is_caught_once_per_left_joint():
    text = figure_text(1)
    mirrored = re.sub(
        r"center (-?)(0\.[0-9]+) ", lambda m: f"center {'' if m[1] else '-'}{m[2]} ", text
    )
    report = check_humanoids(vrmltools.parse(mirrored))
    swapped = [d for d in report.diagnostics if d.code == "H161"]
    assert len(swapped) == 7  # the LOA-1 pairs: hip knee ankle midtarsal shoulder elbow wrist
