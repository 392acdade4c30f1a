"""Encode and decode times of one SHCM method, in a process of their own.

``bench/shcm.py`` runs this for each method so that its own data (the parsed scenes, the
reference poses, the other methods' results) does not weigh on the timings: in its
process the same decode measured 15-40% slower, more the more it held.

    python bench/shcm_timing.py SCENE.wrl STREAM.vas JOB

``JOB`` is JSON: ``{"rates": [...], "packet": 1.0, "repeat": 3, "options": {...},
"priorities": "..."}`` (``options``: the method's ``RateOptions`` fields, ``priorities`` its
hand corrections as a ``--priorities`` file's text; ``STREAM.vas`` is what they make of
``SCENE.wrl``).  Prints JSON: ``decode_s`` per level (unpack the level and rebuild its
Interpolators), ``encode_s`` (parse, split at every rate, pack, the culling in this process
alone), ``encode_jobs_s`` (the same with ``split``'s default ``--jobs``, one per CPU:
``jobs``, at most as many processes as the stream pays for), ``level_encode_s`` per level
(the same in one process at that level's rate alone: what an encoder for one bandwidth
takes, beside ``decode_s``'s decoder of one level), each the best of ``repeat`` runs, and
``parse_s``, the shortest parse inside those one-process encodes (so a part of each of
them, whatever the machine does between runs); the decodes run first, in a process that
has read nothing else.
"""

from __future__ import annotations

import gc
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from vrmltools.shcm.priority import parse_priority_rules
from vrmltools.stream.cull import RateOptions
from vrmltools.stream.fanout import usable_cpus
from vrmltools.stream.pack import pack, unpack_lenient
from vrmltools.stream.packets import channels_from_packets
from vrmltools.stream.split import split_scene
from vrmltools.syntax.reader import parse


def best_of(repeat: int, run: Callable[[], object]) -> float:
    """The shortest of ``repeat`` timed runs, garbage collected before each."""
    shortest = math.inf
    for _ in range(repeat):
        gc.collect()  # no garbage of an earlier run collected inside this one's timing
        start = time.perf_counter()
        run()
        shortest = min(shortest, time.perf_counter() - start)
    return shortest


def main(argv: list[str]) -> int:
    data = Path(argv[1]).read_bytes()
    job = json.loads(argv[2])
    options = RateOptions(tuple(job["rates"]), **job["options"])
    jobs = usable_cpus()
    rules = parse_priority_rules(job.get("priorities", ""))

    def decode(level: int) -> Callable[[], object]:
        return lambda: channels_from_packets(unpack_lenient(data, level=level).stream, level)

    decode_s = [best_of(job["repeat"], decode(k)) for k in range(len(options.rates))]
    text = Path(argv[0]).read_text(encoding="utf-8")

    parses: list[float] = []  # the parse inside each one-process encode

    def encode(jobs: int, level: int | None = None) -> Callable[[], object]:
        rates = replace(options, jobs=jobs)
        if level is not None:
            rates = replace(rates, rates=(options.rates[level],))

        def run() -> bytes:
            start = time.perf_counter()
            scene = parse(text)
            if jobs == 1:
                parses.append(time.perf_counter() - start)
            result = split_scene(scene, packet=job["packet"], rates=rates, rules=rules)
            return pack(result.stream)

        return run

    encode_s = best_of(job["repeat"], encode(1))
    encode_jobs_s = best_of(job["repeat"], encode(jobs)) if jobs > 1 else encode_s
    level_s = [best_of(job["repeat"], encode(1, k)) for k in range(len(options.rates))]
    parse_s = min(parses)
    found = {"encode_s": encode_s, "encode_jobs_s": encode_jobs_s, "jobs": jobs}
    each = {"level_encode_s": level_s, "decode_s": decode_s}
    print(json.dumps({**found, **each, "parse_s": parse_s}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
