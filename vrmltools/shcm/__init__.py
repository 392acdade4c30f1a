"""SHCM: priority-driven culling of stream packets to a bit budget (Hijiri et al. 2000, §3).

The pieces are plain functions over :class:`~vrmltools.shcm.types.ChannelFrames`:

* :mod:`.priority` — Local, Global and Final Priority, hand corrections (``--priorities``);
* :mod:`.paper` — the paper's §3.2 staircase (``--method paper``);
* :mod:`.rd` — greedy rate-distortion frame removal (``--method rd``);
* :mod:`.dynamic` — per-packet motion amount (the paper's future work), switchable;
* :mod:`.quantize` — quantized frame coding with exact error bounds (bit fields in
  :mod:`.bits`);
* :mod:`.adapters` — per-kind interpolation and distance shared by the above;
* :mod:`.levels` — :func:`cull_levels`, every level of a packet at once (``cull_packets``
  for a stream's packets);
* :mod:`.scene` — a real scene's priorities and rd weights per packet (viewpoint distance,
  H-Anim depth and chain lengths, hand corrections), what ``split --rate`` uses.

See ``docs/shcm.md`` for the formulas.
"""

from vrmltools.shcm.levels import budget_bits, cull_levels
from vrmltools.shcm.paper import paper_cull
from vrmltools.shcm.quantize import CodedSizeModel, Coding
from vrmltools.shcm.rd import rd_cull
from vrmltools.shcm.types import (
    DROPPED,
    AdditiveSize,
    BudgetError,
    ChannelFrames,
    CountedSize,
    CullResult,
    SimpleSizeModel,
    apply_cull,
)

__all__ = [
    "DROPPED",
    "AdditiveSize",
    "BudgetError",
    "ChannelFrames",
    "CodedSizeModel",
    "Coding",
    "CountedSize",
    "CullResult",
    "SimpleSizeModel",
    "apply_cull",
    "budget_bits",
    "cull_levels",
    "paper_cull",
    "rd_cull",
]
