"""Every H1xx code has an example in docs/hanim.md, and each example gives its code."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vrmltools
from vrmltools.codes import CODES
from vrmltools.errors import VrmlError
from vrmltools.hanim import check_humanoids
from vrmltools.hanim.examples import EXAMPLES, apply, markdown
from vrmltools.hanim.figure import figure_text

DOCS = Path(__file__).resolve().parents[1] / "docs" / "hanim.md"
EDITED = sorted(code for code, edits in EXAMPLES.items() if edits)


def test_every_hanim_code_has_an_example():
    hanim_codes = {c for c in CODES if c.startswith("H")}
    assert set(EXAMPLES) == hanim_codes
    assert all(EXAMPLES[c] or CODES[c].example for c in hanim_codes)


@pytest.mark.parametrize("code", EDITED)
def test_example_gives_its_code(code):
    report = check_humanoids(vrmltools.parse(apply(figure_text(1), EXAMPLES[code])))
    assert code in report.codes
    assert report.conformant is not any(CODES[c].severity == "error" for c in report.codes)


def test_docs_page_is_generated_from_the_examples():
    assert DOCS.read_text(encoding="utf-8") == markdown()


def test_an_edit_that_matches_nothing_is_refused():
    with pytest.raises(ValueError, match="does not match"):
        apply("abc", [("xyz", "")])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from(EDITED), min_size=1, max_size=6, unique=True))
def test_any_mix_of_examples_is_checked_without_crashing(codes):
    text = figure_text(1)
    for code in codes:
        try:
            text = apply(text, EXAMPLES[code])
        except ValueError:
            continue  # an earlier edit took the text this one needs
    try:
        scene = vrmltools.parse(text)
    except VrmlError:
        return  # e.g. a USE whose DEF another edit renamed: the reader says so
    report = check_humanoids(scene)
    assert report.conformant is not any(d.is_error for d in report.diagnostics)
    assert all(d.location is not None and d.hint for d in report.diagnostics)
