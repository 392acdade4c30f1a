"""Culling a stream on several cores: runs of packets in forked worker processes.

Every packet is culled on its own (``vrmltools.stream.cull``), so a stream's packets can be
cut into contiguous runs, one per process, and the runs' results put end to end give the
same packets, byte for byte, as one process would.  The workers are forked (``os.fork``):
they share the parent's memory as it is, the parsed scene and the priorities included, so
nothing is sent to them; each sends its packets back as a few flat arrays
(:func:`dump_packets`), which cost a tenth of pickling the frames one by one.  The
culling of ``split --max-error`` sends its warnings with them (:class:`Outcome`).

A worker that fails in any way (an error in its run, a crash, a short read) is not trusted:
the parent culls that run itself; and a run that raises makes the parent cull the whole
stream in one run, so an error is the one a single process meets first.  Forking is
only used where it is safe and pays: on Linux, with :data:`FRAMES_PER_JOB` frames or more
for each process (a fork and the trip back cost about as much as culling 2,000; the paper
scene has 170,000, and a machine with many CPUs is not to fork one process a packet).
"""

from __future__ import annotations

import contextlib
import ctypes
import itertools
import os
import pickle
import signal
import sys
import warnings
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from vrmltools.collector import collector_paused
from vrmltools.errors import Diagnostic
from vrmltools.stream.packets import DataPacket, Frames

FRAMES_PER_JOB = 10_000  # the least work a process is forked for (the module notes)


class Outcome(NamedTuple):
    """What a run comes to: packets, the warnings made on the way, and, for a run that
    sends only the packets it changed, where each of them goes (the guard's rounds)."""

    packets: list[DataPacket]
    notes: tuple[Diagnostic, ...] = ()
    places: tuple[int, ...] = ()
    # what puts each note in order among every run's (the guard's: its level), for runs
    # whose notes do not simply follow one another
    order: tuple[int, ...] = ()


Run = Callable[[int, int], Outcome]  # (first, stop) -> what items first to stop come to


def usable_cpus() -> int:
    """The processors this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def can_fork() -> bool:
    """Whether culling may fork: Linux only (macOS's system libraries are not fork-safe,
    Windows has no fork)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def runs(count: int, jobs: int) -> list[tuple[int, int]]:
    """``range(count)`` cut into ``jobs`` contiguous runs of nearly equal length (fewer
    when there are fewer items), as (first, stop) pairs."""
    jobs = max(1, min(jobs, count))
    bounds = [count * k // jobs for k in range(jobs + 1)]
    return list(itertools.pairwise(bounds))


@collector_paused
def fan_out(run: Run, count: int, jobs: int) -> list[Outcome]:
    """``run`` over ``range(count)`` cut into runs, in ``jobs`` processes (this one takes
    the first run), what each run comes to in order; one process and one run when
    ``jobs`` is 1, when forking is not possible here, or when some run fails: runs cut
    elsewhere can meet another of the stream's errors first, so the one run says which.

    The cycle collector is off meanwhile, in the workers too (they inherit it).  Culling
    makes many objects that live on, and the collector's full passes over them found
    nothing (two of 40-65 ms in a one-process guarded split of the paper scene, 8% of it);
    in a worker each pass would also copy the pages it shares with this process (with
    two processes: 5-10% faster)."""
    parts = runs(count, jobs)
    if len(parts) > 1 and can_fork():
        try:
            return _fanned(run, parts)
        except Exception:
            pass  # the one run below raises it again, or the error one process meets first
    return [run(0, count)]


def _fanned(run: Run, parts: list[tuple[int, int]]) -> list[Outcome]:
    """Each run's outcome, every run but the first in a worker (a worker that fails is
    redone here)."""
    workers: list[_Worker | None] = []
    try:
        for first, stop in parts[1:]:
            workers.append(_Worker.start(run, first, stop))
        out = [run(*parts[0])]
        for (first, stop), worker in zip(parts[1:], workers, strict=True):
            back = None if worker is None else worker.collect()
            out.append(run(first, stop) if back is None else back)
        return out
    finally:
        for worker in workers:
            if worker is not None:
                worker.stop()


_DEFERRED = {signal.SIGINT, signal.SIGTERM}  # held over a fork (see _Worker.start)
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _end_with(parent: int) -> None:
    """Have the kernel end this worker when the process that forked it ends (killed, say),
    rather than let it cull on for nobody; gone already, end now."""
    with contextlib.suppress(OSError, AttributeError):  # no prctl: the run's end ends it
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:
        os._exit(1)


class _Worker:
    """A forked process running items ``first`` to ``stop`` of a :data:`Run`, writing what
    they come to into a pipe."""

    def __init__(self, pid: int, pipe: int) -> None:
        self.pid, self.pipe, self.done = pid, pipe, False

    @classmethod
    def start(cls, run: Run, first: int, stop: int) -> _Worker | None:
        """The worker, or None when no process can be made now (this one runs it then)."""
        for stream in (sys.stdout, sys.stderr):  # the worker must not flush a copy of them
            if stream is not None:
                with contextlib.suppress(OSError, ValueError):  # closed, or a broken pipe
                    stream.flush()
        # A signal between the fork and the worker's try would run this process's code (its
        # exits, its clean-up) in the worker: signals wait until the worker is inside it.
        held = signal.pthread_sigmask(signal.SIG_BLOCK, _DEFERRED)
        parent = os.getpid()
        try:
            pid, read, write = cls._fork()
        except BaseException:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
            raise
        if pid == 0:  # the worker: run, write, and leave without this process's exits
            status = 1
            try:
                _end_with(parent)
                signal.pthread_sigmask(signal.SIG_SETMASK, held)
                os.close(read)
                blob = dump_outcome(run(first, stop))
                with os.fdopen(write, "wb") as out:
                    out.write(len(blob).to_bytes(8, "little") + blob)
                status = 0
            finally:
                os._exit(status)
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
        if pid is None:
            return None
        os.close(write)
        return cls(pid, read)

    @staticmethod
    def _fork() -> tuple[int | None, int, int]:
        """(the child's pid, 0 in the child, None when no process can be made now), and
        the two ends of its pipe."""
        read, write = os.pipe()
        try:
            with warnings.catch_warnings():
                # Python 3.12+ warns when a process with threads forks; numpy's BLAS
                # threads are idle here and the worker runs numpy and Python code only
                warnings.simplefilter("ignore", DeprecationWarning)
                return os.fork(), read, write
        except OSError:  # out of processes
            os.close(read)
            os.close(write)
            return None, -1, -1

    def collect(self) -> Outcome | None:
        """What the run came to, or None when the worker failed.  Its whole message is
        the proof: a host that reaps children itself leaves no status to wait for."""
        with os.fdopen(os.dup(self.pipe), "rb") as pipe:
            head = pipe.read(8)
            size = int.from_bytes(head, "little") if len(head) == 8 else -1
            blob = pipe.read(size) if size >= 0 else b""
        status = self._wait()
        return load_outcome(blob) if status == 0 and len(blob) == size else None

    def stop(self) -> None:
        """Close the pipe and end the worker, if :meth:`collect` did not (an error here)."""
        os.close(self.pipe)
        if not self.done:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            self._wait()

    def _wait(self) -> int:
        """The worker's exit status; 0 when it is not this process's to wait for (SIGCHLD
        ignored, or reaped by the host)."""
        self.done = True
        try:
            return os.waitpid(self.pid, 0)[1]
        except ChildProcessError:
            return 0


def dump_outcome(outcome: Outcome) -> bytes:
    """``outcome`` as bytes for :func:`load_outcome`."""
    packets, *rest = outcome
    return pickle.dumps((dump_packets(packets), *rest), protocol=PROTOCOL)


def load_outcome(blob: bytes) -> Outcome:
    packets, *rest = pickle.loads(blob)
    return Outcome(load_packets(packets), *rest)


PROTOCOL = pickle.HIGHEST_PROTOCOL
_FRAME_FIELDS = 6  # channel, edges, has quantum, quantum, rows, width


def dump_packets(packets: list[DataPacket]) -> bytes:
    """``packets`` as bytes for :func:`load_packets`: a table of packets, a table of
    blocks and every block's cycles, keys and values end to end."""
    frames = [f for p in packets for f in p.frames]
    heads = np.array([(p.time, p.duration) for p in packets], dtype=np.float64).reshape(-1, 2)
    counts = np.array([(p.level, len(p.frames)) for p in packets], dtype=np.int64)
    table = np.array(
        [
            (
                f.channel,
                f.edges,
                f.quantum is not None,
                f.quantum or 0,
                len(f.keys),
                f.values.shape[1],
            )
            for f in frames
        ],
        dtype=np.int64,
    ).reshape(-1, _FRAME_FIELDS)
    arrays = (
        heads,
        counts.reshape(-1, 2),
        table,
        _joined([f.cycles for f in frames], np.uint32),
        _joined([f.keys for f in frames], np.float64),
        _joined([f.values.reshape(-1) for f in frames], np.float64),
    )
    return pickle.dumps(arrays, protocol=PROTOCOL)


def _joined(arrays: list[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(arrays).astype(dtype, copy=False) if arrays else np.zeros(0, dtype)


def load_packets(blob: bytes) -> list[DataPacket]:
    """The packets :func:`dump_packets` wrote."""
    heads, counts, table, cycles, keys, values = pickle.loads(blob)
    rows = table[:, 4]
    row_ends = np.cumsum(rows).tolist()
    value_ends = np.cumsum(rows * table[:, 5]).tolist()
    frames = []
    row = value = 0
    for (channel, edges, has, quantum, n, width), row_end, value_end in zip(
        table.tolist(), row_ends, value_ends, strict=True
    ):
        frames.append(
            Frames(
                channel,
                cycles[row:row_end],
                keys[row:row_end],
                values[value:value_end].reshape(n, width),
                edges,
                quantum if has else None,
            )
        )
        row, value = row_end, value_end
    out = []
    start = 0
    for (time, duration), (level, count) in zip(heads.tolist(), counts.tolist(), strict=True):
        out.append(DataPacket(time, duration, frames[start : start + count], level))
        start += count
    return out
