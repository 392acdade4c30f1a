"""The readers and writers, split and culling hold Python's cycle collector off while they
build, and give it back as it was: a library that left it off would let a program's cyclic garbage grow."""

from __future__ import annotations

import gc
import os
from collections.abc import Iterator
from typing import Any

import pytest
from lxml import etree

import vrmltools
from vrmltools.collector import collector_paused
from vrmltools.errors import Diagnostic, VrmlError
from vrmltools.stream import fanout, pack, split
from vrmltools.stream.cull import RateOptions
from vrmltools.syntax import reader
from vrmltools.x3d.reader import read_x3d
from vrmltools.x3d.writer import to_x3d

WORLD = b"#VRML V2.0 utf8\nDEF B Transform { children Shape { geometry Box {} } }\n"
X3D = b'<X3D profile="Interchange"><Scene><Transform DEF="B"/></Scene></X3D>'


@pytest.fixture
def collector_on() -> Iterator[None]:
    was_on = gc.isenabled()
    gc.enable()
    yield
    if not was_on:
        gc.disable()


def test_the_read_runs_with_the_collector_off(
    collector_on: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[bool] = []
    real = reader.resolve_scene

    def spying(*args: Any) -> Any:
        seen.append(gc.isenabled())
        return real(*args)

    monkeypatch.setattr(reader, "resolve_scene", spying)
    vrmltools.parse(WORLD)
    assert seen == [False]
    assert gc.isenabled()


@pytest.mark.parametrize(
    "stage",
    [
        lambda: vrmltools.parse(WORLD),
        lambda: vrmltools.dump(vrmltools.parse(WORLD)),
        lambda: etree.tostring(to_x3d(read_x3d(X3D))[0]),
    ],
    ids=["read", "write VRML97", "read X3D and write it"],
)
def test_each_stage_gives_the_collector_back_on(collector_on: None, stage: object) -> None:
    assert callable(stage)
    stage()
    assert gc.isenabled()


ANIMATED = b"""#VRML V2.0 utf8
DEF T Transform {}
DEF C TimeSensor { loop TRUE cycleInterval 2 }
DEF P PositionInterpolator { key [0 1] keyValue [0 0 0, 1 0 0] }
ROUTE C.fraction_changed TO P.set_fraction
ROUTE P.value_changed TO T.set_translation
"""


def test_split_and_pack_run_with_it_off(
    collector_on: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[bool] = []
    for module, name in ((split, "extract"), (pack, "pack_packets")):
        real = getattr(module, name)

        def spying(*args: Any, real: Any = real) -> Any:
            seen.append(gc.isenabled())
            return real(*args)

        monkeypatch.setattr(module, name, spying)
    result = split.split_scene(vrmltools.parse(ANIMATED), rates=RateOptions((8000.0,)))
    assert pack.pack(result.stream)
    assert seen == [False, False]
    assert gc.isenabled()


def test_a_file_with_errors_gives_it_back_too(collector_on: None) -> None:
    with pytest.raises(VrmlError):
        vrmltools.parse(b"#VRML V2.0 utf8\nTransform { children [ }\n")
    assert gc.isenabled()


def test_a_program_that_turned_it_off_finds_it_off() -> None:
    was_on = gc.isenabled()
    gc.disable()
    try:
        vrmltools.parse(WORLD)
        assert not gc.isenabled()
    finally:
        if was_on:
            gc.enable()


def test_the_pause_returns_what_the_stage_returns() -> None:
    assert collector_paused(lambda a, b=2: a + b)(1, b=3) == 4


@pytest.mark.skipif(not fanout.can_fork(), reason="culling forks only on Linux")
def test_culling_runs_hold_it_off_in_every_process_and_give_it_back(collector_on: None) -> None:
    def run(first: int, stop: int) -> fanout.Outcome:
        state = Diagnostic("S100", f"{os.getpid()} {gc.isenabled()}")
        return fanout.Outcome([], (state,))

    outcomes = fanout.fan_out(run, 2, 2)
    seen = [note.message.split() for outcome in outcomes for note in outcome.notes]
    assert len({pid for pid, _ in seen}) == 2  # this process and a worker
    assert [on for _, on in seen] == ["False", "False"]
    assert gc.isenabled()


def test_a_culling_run_in_one_process_holds_it_off_too(collector_on: None) -> None:
    seen = []
    fanout.fan_out(lambda first, stop: seen.append(gc.isenabled()) or fanout.Outcome([]), 4, 1)
    assert seen == [False]
    assert gc.isenabled()
