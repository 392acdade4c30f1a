"""Encode and decode times of one SHCM method, in a process of their own.

``bench/shcm.py`` runs this for each method so that its own data (the parsed scenes, the
reference poses, the other methods' results) does not weigh on the timings: in its
process the same decode measured 15-40% slower, more the more it held.

    python bench/shcm_timing.py SCENE.wrl JOB

``JOB`` is JSON: ``{"rates": [...], "packet": 1.0, "repeat": 3, "options": {...}}``
(``options``: the method's ``RateOptions`` fields).  Prints JSON: ``encode_s`` (parse,
split at every rate, pack) and ``decode_s`` per level (unpack the level and rebuild its
Interpolators), each the best of ``repeat`` runs.
"""

from __future__ import annotations

import gc
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

from vrmltools.stream.cull import RateOptions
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
    text = Path(argv[0]).read_text(encoding="utf-8")
    job = json.loads(argv[1])
    options = RateOptions(tuple(job["rates"]), **job["options"])

    def encode() -> bytes:
        return pack(split_scene(parse(text), packet=job["packet"], rates=options).stream)

    encode_s = best_of(job["repeat"], encode)
    data = encode()

    def decode(level: int) -> Callable[[], object]:
        return lambda: channels_from_packets(unpack_lenient(data, level=level).stream, level)

    decode_s = [best_of(job["repeat"], decode(k)) for k in range(len(options.rates))]
    print(json.dumps({"encode_s": encode_s, "decode_s": decode_s}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
