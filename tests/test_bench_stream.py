"""bench/stream.py runs, and its synthetic world streams losslessly."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

import vrmltools
from vrmltools.anim.channels import extract
from vrmltools.stream.decode import decode_scene
from vrmltools.stream.pack import pack
from vrmltools.stream.split import split_scene

BENCH = Path(__file__).resolve().parents[1] / "bench" / "stream.py"


def bench_module():
    spec = importlib.util.spec_from_file_location("bench_stream", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_reports_real_time_factors_and_packet_decode_time(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert bench_module().main(["--seconds", "3", "--joints", "20", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["channels"] == 21 and result["packets"] == 3
    assert result["split_realtime_factor"] > 0 and result["decode_realtime_factor"] > 0
    assert result["packet_decode_max_ms"] < result["frame_time_ms"]
    assert "real-time factor" in capsys.readouterr().out


def test_the_synthetic_world_round_trips_bit_for_bit():
    text = bench_module().synthetic_world(2.0, 30.0, 15)
    original = extract(vrmltools.parse(text)).channels
    scene = vrmltools.parse(text)
    data = pack(split_scene(scene).stream)
    decoded = decode_scene(vrmltools.parse(vrmltools.dump(scene)), data).scene
    again = {c.ident: c for c in extract(vrmltools.parse(vrmltools.dump(decoded))).channels}
    assert len(original) == 16
    for channel in original:
        assert again[channel.ident].values.tobytes() == channel.values.tobytes()
        assert np.array_equal(again[channel.ident].keys, channel.keys)
