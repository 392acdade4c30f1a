"""H-Anim 1.1 humanoids: discovery by interface and the conformance checker.

The names below load on first use (PEP 562), so the CLI, which imports every feature's
``command`` module to build its parser, does not pay for the checker at start-up.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vrmltools.hanim.checker import HanimReport, HumanoidReport, check_humanoids
    from vrmltools.hanim.discovery import Humanoid, Part, find_humanoids

_HOMES = {
    "HanimReport": "checker",
    "HumanoidReport": "checker",
    "check_humanoids": "checker",
    "Humanoid": "discovery",
    "Part": "discovery",
    "find_humanoids": "discovery",
}

__all__ = ["HanimReport", "Humanoid", "HumanoidReport", "Part", "check_humanoids", "find_humanoids"]


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module 'vrmltools.hanim' has no attribute {name!r}")
    return getattr(importlib.import_module(f"vrmltools.hanim.{_HOMES[name]}"), name)
