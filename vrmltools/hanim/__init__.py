"""H-Anim 1.1 humanoids: discovery by interface and the conformance checker."""

from vrmltools.hanim.checker import HanimReport, HumanoidReport, check_humanoids
from vrmltools.hanim.discovery import Humanoid, Part, find_humanoids

__all__ = ["HanimReport", "Humanoid", "HumanoidReport", "Part", "check_humanoids", "find_humanoids"]
