"""Wide worlds cost work in proportion to their size: reading, checking, ``fmt`` and the X3D
writers, asserted through counts (Python calls, children lxml counts, ID probes) between a
world of N nodes and one of 4N, never through time (timings live in ``bench/``).

Each count must grow at most about 4 times from N to 4N; a scan per node (a list ``in``, a
walk of the whole scene, ``len`` of a wide element, a name tried against every ID before)
grows 16 times."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from lxml import etree

import vrmltools
from vrmltools.syntax.reader import load
from vrmltools.writers.vrml97 import dump
from vrmltools.x3d import writer
from vrmltools.x3d.classic import dump_x3dv
from vrmltools.x3d.writer import X3dWriter, dump_x3d

N = 150
GROWTH = 4.6  # from N to 4N: linear is 4 (plus a constant part), quadratic 16

SHAPE = "Shape { appearance Appearance { material Material { } } geometry Box { } }\n"
X3D_SHAPE = "<Shape><Appearance><Material/></Appearance><Box/></Shape>\n"


def shapes(n: int) -> str:
    return SHAPE * n


def transforms(n: int) -> str:
    return "".join(f"DEF T{i} Transform {{ children {SHAPE}}}\n" for i in range(n))


def one_name(n: int) -> str:  # the same DEF name n times: T, T.2, T.3 ... in X3D
    return f"DEF T Transform {{ children {SHAPE}}}\n" * n


def uses(n: int) -> str:
    return "DEF S " + SHAPE + "Transform { children USE S }\n" * n


def group(n: int) -> str:
    return "Group { children [\n" + SHAPE * n + "] }\n"


def nested(n: int) -> str:  # groups of groups, each level wide
    inner = "Group { children [\n" + SHAPE * 10 + "] }\n"
    return "Group { children [ Group { children [\n" + inner * (n // 10) + "] } ] }\n"


def routes(n: int) -> str:
    return "".join(
        f"DEF T{i} Transform {{ }}\nROUTE T{i}.translation_changed TO T{i}.set_translation\n"
        for i in range(n)
    )


def protos(n: int) -> str:  # a PROTO in every Shape's body waits in the Group around it
    body = "".join(
        f"Shape {{ PROTO P{i} [ ] {{ Group {{ }} }} geometry Box {{ }} }}\n" for i in range(n)
    )
    return "Group { children [\n" + body + "] }\n" + body


WORLDS = {
    "shapes": shapes,
    "transforms": transforms,
    "one_name": one_name,
    "uses": uses,
    "group": group,
    "nested": nested,
    "routes": routes,
    "protos": protos,
}


def world(make: Callable[[int], str], n: int) -> str:
    return "#VRML V2.0 utf8\n" + make(n)


def calls(run: Callable[[], Any]) -> int:
    """The Python and builtin calls ``run`` makes (a count of work, not a time)."""
    count = 0

    def profile(frame: Any, event: str, arg: Any) -> None:
        nonlocal count
        if event in ("call", "c_call"):
            count += 1

    sys.setprofile(profile)
    try:
        run()
    finally:
        sys.setprofile(None)
    return count


def assert_linear(small: int, large: int, what: str) -> None:
    assert large <= GROWTH * small + 64, f"{what}: {small} for N={N}, {large} for N={4 * N}"


STAGES = {
    "parse": lambda text: lambda: vrmltools.parse(text),
    "fmt": lambda text: (lambda scene: lambda: dump(scene))(vrmltools.parse(text)),
    "x3d": lambda text: (lambda scene: lambda: dump_x3d(scene))(vrmltools.parse(text)),
    "x3d-hanim": lambda text: (lambda scene: lambda: dump_x3d(scene, hanim="x3d"))(
        vrmltools.parse(text)
    ),
    "classic": lambda text: (lambda scene: lambda: dump_x3dv(scene))(vrmltools.parse(text)),
}


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("name", WORLDS)
def test_calls_grow_linearly(name, stage):
    make = WORLDS[name]
    small = calls(STAGES[stage](world(make, N)))
    large = calls(STAGES[stage](world(make, 4 * N)))
    assert_linear(small, large, f"{stage} of {name}")


def test_x3d_input_reads_linearly(tmp_path: Path):
    def path(n: int) -> Path:
        found = tmp_path / f"w{n}.x3d"
        found.write_text(
            '<?xml version="1.0" encoding="UTF-8"?>\n<X3D profile="Interchange" version="3.3">'
            "<Scene><Group>\n" + X3D_SHAPE * n + "</Group>\n" + X3D_SHAPE * n + "</Scene></X3D>"
        )
        return found

    small, large = path(N), path(4 * N)
    assert_linear(calls(lambda: load(small)), calls(lambda: load(large)), "X3D reading")


@pytest.mark.parametrize("name", WORLDS)
def test_x3d_writer_counts_no_wide_element(name, monkeypatch):
    """lxml counts an element's children by walking them: ``len`` of a wide Scene or
    Group per child written made writing quadratic (N children: N^2/2 steps)."""
    walked = 0

    def counting_len(thing: Any) -> int:
        nonlocal walked
        size = len(thing)
        if isinstance(thing, etree._Element):
            walked += size
        return size

    monkeypatch.setattr(writer, "len", counting_len, raising=False)
    counts = []
    for n in (N, 4 * N):
        walked = 0
        dump_x3d(vrmltools.parse(world(WORLDS[name], n)))
        counts.append(walked)
    assert_linear(*counts, f"children counted writing {name}")


class CountingSet(set):
    probes = 0

    def __contains__(self, item: object) -> bool:
        CountingSet.probes += 1
        return super().__contains__(item)


def test_one_name_defined_again_and_again_is_numbered_at_once():
    """The k-th DEF of a name is ``Name.k`` without trying ``Name`` ... ``Name.(k-1)``."""
    counts = []
    for n in (N, 4 * N):
        scene = vrmltools.parse(world(one_name, n))
        x3d = X3dWriter(None)
        x3d.ids.taken = CountingSet()
        CountingSet.probes = 0
        root = x3d.document(scene)
        counts.append(CountingSet.probes)
        defs = [e.get("DEF") for e in root.iter("Transform")]
        assert defs == ["T", *(f"T.{k}" for k in range(2, n + 1))]
    assert_linear(*counts, "ID probes")


def test_protos_waiting_in_a_holder_go_before_their_child():
    """PROTOs from a Shape's body wait in the Group (or Scene) around it, before that Shape's
    element: after the child before it, or first (not at an index lxml would count to)."""
    shape = "Shape { PROTO P%d [ ] { Group { } } PROTO Q%d [ ] { Group { } } geometry Box { } }\n"
    three = "Transform { }\n" * 3
    body = (shape % (1, 1)) + three + (shape % (2, 2)) + "Transform { }\n"
    root, _ = writer.to_x3d(
        vrmltools.parse(world(lambda n: body + f"Group {{ children [ {body} ] }}", 0))
    )
    expected = [
        ("ProtoDeclare", "P1"),
        ("ProtoDeclare", "Q1"),
        ("Shape", None),
        *[("Transform", None)] * 3,
        ("ProtoDeclare", "P2"),
        ("ProtoDeclare", "Q2"),
        ("Shape", None),
        ("Transform", None),
    ]
    scene = root.find("Scene")
    assert scene is not None
    assert [(e.tag, e.get("name")) for e in scene][:-1] == expected
    assert [(e.tag, e.get("name")) for e in scene[-1]] == expected
