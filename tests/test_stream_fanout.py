"""``split --jobs N``: packets culled in forked workers come out as one process culls them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vrmltools.cli import main
from vrmltools.mocap.paper_scene import paper_scene
from vrmltools.stream import fanout, guard
from vrmltools.stream.cull import RateError, RateOptions, worth_jobs
from vrmltools.stream.pack import pack
from vrmltools.stream.packets import DataPacket, Frames
from vrmltools.stream.split import split_scene
from vrmltools.syntax.reader import parse
from vrmltools.writers.vrml97 import dump

MOCAP = Path(__file__).resolve().parents[2] / "shared" / "mocap"
needs_mocap = pytest.mark.skipif(not MOCAP.is_dir(), reason="../shared/mocap not present")
needs_fork = pytest.mark.skipif(not fanout.can_fork(), reason="culling forks on Linux only")
RATES = (18000.0, 14000.0, 10000.0)


@pytest.fixture(scope="module")
def text() -> str:
    """10 s of the paper scene: 28,000 frames, enough for the workers to be used."""
    return dump(paper_scene(MOCAP, duration=10))


def vas(text: str, **options: object) -> bytes:
    """The stream of rd's culls (the guard's own rounds are forked apart: tested below)."""
    rates = replace(RateOptions(RATES, max_error=None), **options)
    return pack(split_scene(parse(text), rates=rates).stream)


def no_children_left() -> bool:
    try:
        os.waitpid(-1, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


@given(st.integers(0, 200), st.integers(1, 300))
def test_runs_cover_the_packets_in_order_and_evenly(count, jobs):
    parts = fanout.runs(count, jobs)
    assert [i for a, b in parts for i in range(a, b)] == list(range(count))
    lengths = [b - a for a, b in parts]
    assert len(parts) == max(1, min(jobs, count))
    assert max(lengths) - min(lengths) <= 1


@needs_mocap
@needs_fork
@pytest.mark.parametrize("method", ["rd", "paper"])
def test_any_number_of_jobs_writes_the_same_stream(text, method, monkeypatch):
    one = vas(text, method=method)
    assert vas(text, method=method, jobs=2) == one
    monkeypatch.setattr(fanout, "FRAMES_PER_JOB", 1000)  # three processes for 28,000 frames
    assert vas(text, method=method, jobs=3) == one
    assert no_children_left()


@needs_mocap
def test_a_process_is_forked_only_for_enough_frames(text):
    packets = split_scene(parse(text)).stream.packets  # the lossless stream culling starts from
    frames = sum(len(f.keys) for p in packets for f in p.frames)
    assert worth_jobs(packets, 64) == frames // fanout.FRAMES_PER_JOB == 2  # not one a packet
    assert worth_jobs(packets, 1) == 1
    assert worth_jobs(packets[:1], 8) == 1


@needs_mocap
@needs_fork
def test_the_guard_writes_the_same_stream_and_warnings_from_any_number_of_jobs(text):
    def guarded(jobs: int) -> tuple[bytes, list[str]]:
        options = RateOptions((6000.0, *RATES), max_error=0.02, jobs=jobs)
        result = split_scene(parse(text), rates=options)
        return pack(result.stream), [str(d) for d in result.diagnostics if d.code == "S105"]

    one, warned = guarded(1)
    assert len(warned) >= 2  # 2 cm is out of reach at two rates or more: each level warns
    assert guarded(2) == (one, warned)
    assert guarded(4) == (one, warned)
    assert no_children_left()


@needs_mocap
@needs_fork
def test_the_guards_warnings_keep_the_rates_order_whichever_process_guards_a_level(
    text, monkeypatch
):
    options = RateOptions((6000.0, 8000.0, 10000.0), max_error=0.02)
    one = split_scene(parse(text), rates=options).diagnostics
    assert [d.message.split(" bit/s")[0][-5:] for d in one if d.code == "S105"] == [
        " 6000",
        " 8000",
        "10000",
    ]
    # the parent takes the higher rates and the worker 6 kbit/s: the worker's warning,
    # sent back last, still comes first
    monkeypatch.setattr(guard, "level_shares", lambda order, jobs: [order[1:], order[:1]])
    two = split_scene(parse(text), rates=replace(options, jobs=2)).diagnostics
    assert [str(d) for d in two] == [str(d) for d in one]


@pytest.mark.parametrize("jobs", [1, 2, 3, 8])
def test_the_guards_levels_are_dealt_the_slowest_first_to_the_least_loaded(jobs):
    rates = (6000.0, 8000.0, 10000.0, 14000.0, 18000.0, 25000.0, 32000.0, 40000.0)
    order = RateOptions(rates).levels()
    shares = guard.level_shares(order, jobs)
    assert len(shares) == min(jobs, len(order))
    assert sorted(level.level for share in shares for level in share) == list(range(8))
    assert all(share == sorted(share, key=lambda level: level.parameter) for share in shares)
    if jobs > 1:  # 6 kbit/s's rounds outweigh the rest of its share's levels
        slowest = next(share for share in shares if share[0].parameter == 6000.0)
        assert not {8000.0, 10000.0} & {level.parameter for level in slowest}
    assert guard.level_shares(order[2:5], 2) == [[order[2]], [order[3], order[4]]]


@needs_mocap
@needs_fork
def test_the_workers_are_used_and_their_packets_come_back_whole(text, monkeypatch):
    sent: list[list[DataPacket]] = []  # what this process received from workers
    load = fanout.load_packets

    def received(blob):
        packets = load(blob)
        sent.append(packets)
        return packets

    monkeypatch.setattr(fanout, "load_packets", received)
    whole = split_scene(parse(text), rates=RateOptions(RATES, max_error=None)).stream.packets
    two = RateOptions(RATES, max_error=None, jobs=2)
    split = split_scene(parse(text), rates=two).stream.packets
    assert len(sent) == 1 and len(sent[0]) == len(whole) // 2  # the worker's half, all levels
    for a, b in zip(whole, split, strict=True):
        assert (a.time, a.duration, a.level) == (b.time, b.duration, b.level)
        assert [f.channel for f in a.frames] == [f.channel for f in b.frames]


@needs_mocap
@needs_fork
def test_the_guards_workers_send_back_only_the_packets_their_rounds_changed(text, monkeypatch):
    sent: list[list[DataPacket]] = []
    load = fanout.load_packets
    monkeypatch.setattr(fanout, "load_packets", lambda blob: sent.append(load(blob)) or sent[-1])
    options = RateOptions((10000.0, 14000.0, 18000.0), max_error=0.03, jobs=2)
    first = split_scene(parse(text), rates=replace(options, max_error=None, jobs=1)).stream.packets
    packets = split_scene(parse(text), rates=options).stream.packets
    assert len(sent) == 2  # the first cull's half, then the 14k and 18k levels' rounds
    rounds = {(p.time, p.level) for p in sent[1]}
    pairs = zip(first, packets, strict=True)
    changed = {(b.time, b.level) for a, b in pairs if a.level and not same(a, b)}
    assert changed and changed <= rounds
    assert len(rounds) < len(first) * 2 // 3  # of the two levels' packets


def same(a: DataPacket, b: DataPacket) -> bool:
    """Whether two packets hold the same frames."""
    return (a.time, a.level, len(a.frames)) == (b.time, b.level, len(b.frames)) and all(
        f.channel == g.channel
        and np.array_equal(f.keys, g.keys)
        and np.array_equal(f.values, g.values)
        for f, g in zip(a.frames, b.frames, strict=True)
    )


@needs_fork
def test_where_the_packets_go_comes_back_with_them(monkeypatch):
    def run(first: int, stop: int) -> fanout.Outcome:
        return packets_of(first, stop)._replace(places=tuple(range(first * 10, stop * 10, 10)))

    loaded = []
    load = fanout.load_outcome
    monkeypatch.setattr(fanout, "load_outcome", lambda blob: loaded.append(1) or load(blob))
    parts = fanout.fan_out(run, 4, 2)
    assert [p.places for p in parts] == [(0, 10), (20, 30)]
    assert loaded == [1]  # the worker's came through the pipe
    assert no_children_left()


def frames_strategy() -> st.SearchStrategy[Frames]:
    rows = st.integers(0, 5)
    return rows.flatmap(
        lambda n: st.builds(
            Frames,
            st.integers(0, 65535),
            st.lists(st.integers(0, 2**32 - 1), min_size=n, max_size=n).map(
                lambda v: np.array(v, dtype=np.uint32)
            ),
            st.lists(st.floats(0, 1), min_size=n, max_size=n).map(np.array),
            st.sampled_from([1, 3, 4]).flatmap(
                lambda w: st.lists(st.floats(allow_nan=False), min_size=n * w, max_size=n * w).map(
                    lambda v: np.array(v, dtype=np.float64).reshape(n, w)
                )
            ),
            st.integers(0, 3),
            st.one_of(st.none(), st.integers(-30, 30)),
        )
    )


@given(
    st.lists(
        st.builds(
            DataPacket,
            st.floats(0, 1e6),
            st.floats(0.001, 10),
            st.lists(frames_strategy(), max_size=4),
            st.integers(0, 255),
        ),
        max_size=4,
    )
)
def test_packets_travel_exactly(packets):
    back = fanout.load_packets(fanout.dump_packets(packets))
    assert len(back) == len(packets)
    for a, b in zip(packets, back, strict=True):
        assert (a.time, a.duration, a.level) == (b.time, b.duration, b.level)
        assert len(a.frames) == len(b.frames)
        for f, g in zip(a.frames, b.frames, strict=True):
            assert (f.channel, f.edges, f.quantum) == (g.channel, g.edges, g.quantum)
            for x, y in ((f.cycles, g.cycles), (f.keys, g.keys), (f.values, g.values)):
                assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)


@needs_mocap
@needs_fork
def test_a_failed_worker_is_redone_here(text, monkeypatch):
    parent = os.getpid()

    def crash(packets):
        if os.getpid() != parent:
            os._exit(3)  # as a worker killed mid-way
        return packets

    monkeypatch.setattr(fanout, "dump_packets", crash)
    started = []
    start = fanout._Worker.start
    monkeypatch.setattr(fanout._Worker, "start", lambda *a: started.append(a[1:]) or start(*a))
    assert vas(text, jobs=2) == vas(text)
    assert len(started) == 1  # a worker was forked, and died
    assert no_children_left()


def test_when_a_run_fails_the_error_is_the_one_of_one_process():
    # cut in two, the first run meets a culling error; the whole stream, sized first,
    # meets a sizing error of a later packet: the one process's error is the one said
    def run(first: int, stop: int) -> fanout.Outcome:
        if stop == 10:
            raise ValueError("the last packet cannot be sized")
        raise ValueError("a packet cannot be culled")

    with pytest.raises(ValueError, match="the last packet cannot be sized"):
        fanout.fan_out(run, 10, 2)
    assert no_children_left()


def open_descriptors() -> int:
    return len(os.listdir("/proc/self/fd"))


@needs_fork
def test_a_fork_that_fails_leaves_no_descriptor_open(monkeypatch):
    def refuse() -> int:
        raise BlockingIOError("Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", refuse)
    before = open_descriptors()
    for _ in range(20):
        assert [len(p.packets) for p in fanout.fan_out(packets_of, 6, 3)] == [2, 2, 2]  # here
    assert open_descriptors() == before


@needs_fork
def test_workers_run_without_a_standard_output(monkeypatch):
    monkeypatch.setattr(sys, "stdout", None)  # as under pythonw, or with stdout closed
    parts = fanout.fan_out(packets_of, 4, 2)
    assert [len(p.packets) for p in parts] == [2, 2]
    assert no_children_left()


@needs_fork
def test_a_host_that_reaps_children_itself_still_gets_the_workers_packets():
    ignored = signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # children reaped by the kernel
    try:
        before = open_descriptors()
        parts = fanout.fan_out(packets_of, 6, 3)
    finally:
        signal.signal(signal.SIGCHLD, ignored)
    assert [len(p.packets) for p in parts] == [2, 2, 2]
    assert [f.channel for p in parts for packet in p.packets for f in packet.frames] == list(
        range(6)
    )
    assert open_descriptors() == before


@needs_mocap
@needs_fork
def test_without_a_process_to_fork_the_runs_are_culled_here(text, monkeypatch):
    def refuse() -> int:
        raise BlockingIOError("Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", refuse)
    assert vas(text, jobs=3) == vas(text)


def packets_of(first: int, stop: int) -> fanout.Outcome:
    empty = np.zeros(0)
    return fanout.Outcome(
        [
            DataPacket(
                float(i), 1.0, [Frames(i, empty.astype(np.uint32), empty, empty.reshape(0, 1))]
            )
            for i in range(first, stop)
        ]
    )


@needs_fork
def test_an_error_here_ends_the_workers_at_once():
    def run(first: int, stop: int) -> fanout.Outcome:
        if first == 0:
            raise ValueError("the first run fails")
        time.sleep(60)  # a worker still busy when this process gives up
        return packets_of(first, stop)

    started = time.perf_counter()
    with pytest.raises(ValueError, match="the first run fails"):
        fanout.fan_out(run, 6, 3)
    assert time.perf_counter() - started < 30
    assert no_children_left()


@needs_fork
def test_what_the_runs_come_to_is_in_order():
    parts = fanout.fan_out(packets_of, 10, 4)
    assert [len(p.packets) for p in parts] == [2, 3, 2, 3]
    assert [f.channel for p in parts for packet in p.packets for f in packet.frames] == list(
        range(10)
    )
    assert no_children_left()


@needs_mocap
@needs_fork
def test_an_error_is_the_one_process_error(text):
    with pytest.raises(RateError) as alone:
        split_scene(parse(text), rates=RateOptions((300.0,)))
    with pytest.raises(RateError) as forked:
        split_scene(parse(text), rates=RateOptions((300.0,), jobs=2))
    assert str(forked.value) == str(alone.value)
    assert no_children_left()


def test_small_streams_are_culled_here(monkeypatch):
    monkeypatch.setattr(
        fanout._Worker, "start", lambda *a: pytest.fail("forked for a small stream")
    )
    scene = Path(__file__).resolve().parents[1] / "corpus" / "examples" / "bouncing_ball.wrl"
    options = replace(RateOptions((4000.0,)), jobs=4)
    assert split_scene(parse(scene.read_text()), rates=options).stream.packets


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--jobs", "0", "--rate", "10k"], "--jobs: 0 must be 1 or more"),
        (["--jobs", "two", "--rate", "10k"], "--jobs: 'two' is not a whole number"),
        (["--jobs", "2"], "--jobs needs --rate"),
    ],
)
def test_jobs_usage_mistakes_are_refused(tmp_path, capsys, argv, message):
    scene = Path(__file__).resolve().parents[1] / "corpus" / "examples" / "bouncing_ball.wrl"
    try:
        code = main(["split", str(scene), "-o", str(tmp_path / "out"), *argv])
    except SystemExit as leaving:  # argparse's own refusals
        code = leaving.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def gone(pid: int) -> bool:
    """Whether a process has ended (a zombie no one has reaped yet counts)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


@needs_fork
def test_a_worker_ends_when_the_process_that_forked_it_is_killed(tmp_path):
    marker = tmp_path / "worker.pid"
    script = f"""
import os, sys, time
sys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})
from vrmltools.stream import fanout

def run(first, stop):
    if first > 0:
        with open({str(marker)!r} + ".tmp", "w") as out:
            out.write(str(os.getpid()))
        os.replace({str(marker)!r} + ".tmp", {str(marker)!r})
    time.sleep(60)
    return fanout.Outcome([])

fanout.fan_out(run, 2, 2)
"""
    host = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 30
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        worker = int(marker.read_text())
    finally:
        host.kill()  # SIGKILL: no clean-up of its own can run
        host.wait()
    deadline = time.monotonic() + 10
    while not gone(worker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert gone(worker)
