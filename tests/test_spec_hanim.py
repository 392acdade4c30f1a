"""The H-Anim tables kept as data agree with the facts sheet (../shared/spec/hanim-1.1.md)."""

from __future__ import annotations

import re

import pytest

from corpus import SPEC
from vrmltools.mocap.skeletons import hanim_parents
from vrmltools.spec import hanim

FACTS = SPEC / "hanim-1.1.md"
ROW = re.compile(r"^\| (field|exposedField|eventIn) \| (\w+) \| (\w+) \| ?(.*?) ?\|$")


def facts_interfaces() -> dict[str, list[tuple[str, str, str, str]]]:
    """The interface tables of §1, by node: (access, type, name, default)."""
    out: dict[str, list[tuple[str, str, str, str]]] = {}
    node = None
    for line in FACTS.read_text(encoding="utf-8").splitlines():
        heading = re.match(r"^### (\w+)", line)
        if heading:
            node = heading.group(1)
        match = ROW.match(line)
        if match and node in hanim.ROLES:
            out.setdefault(node, []).append(match.groups())
    return out


def _normal(default: str) -> str:
    return " ".join(default.replace("[]", "[ ]").split())


@pytest.mark.skipif(not FACTS.exists(), reason="../shared/spec is absent")
def test_interfaces_match_the_facts_sheet():
    facts = facts_interfaces()
    assert {n: len(items) for n, items in facts.items()} == {
        "Humanoid": 15,
        "Joint": 11,
        "Segment": 11,
        "Site": 9,
        "Displacer": 3,
    }
    for role, items in facts.items():
        ours = hanim.interfaces()[role]
        for access, ftype, name, default in items:
            item = ours[name]
            assert (item.access, item.type) == (access, ftype)
            assert _normal(item.default) == _normal(default)


def test_site_interface_also_accepts_bbox_fields():
    assert {"bboxCenter", "bboxSize"} <= set(hanim.interfaces()["Site"])
    assert all(i.required in ("yes", "optional") for i in hanim.interfaces()["Site"].values())


def test_levels_of_articulation_are_cumulative_as_the_facts_sheet_counts():
    counts = [len({j for j in hanim.joints().values() if j.loa <= level}) for level in range(4)]
    assert counts == [1, 18, 71, 94]
    assert len(hanim.loa_joints(3)) == 94 - len(hanim.DISPUTED_FACE_JOINTS)
    assert hanim.loa_reached(set(hanim.joints())) == 3
    assert hanim.loa_reached({hanim.ROOT, "sacroiliac"}) == 0
    assert hanim.loa_reached({"sacroiliac"}) is None


def test_joint_table_agrees_with_the_mocap_copy():
    assert hanim.parents() == hanim_parents()


def test_every_site_sits_on_a_standard_segment():
    assert set(hanim.sites().values()) <= set(hanim.segments())
    assert len(hanim.segments()) == 94


def test_later_fields_never_clash_with_1_1_items():
    for role, later in hanim.later_fields().items():
        assert not set(later) & set(hanim.interfaces()[role])


@pytest.mark.parametrize(
    ("joint", "tip"),
    [
        ("l_midtarsal", "l_forefoot_tip"),  # CMU's toe
        ("r_ankle", "r_forefoot_tip"),  # a foot with no toe joint
        ("l_middle1", "l_middle_distal_tip"),  # CMU's one finger
        ("r_index2", "r_index_distal_tip"),  # a hand that stops at the middle phalanx
        ("l_thumb1", "l_thumb_distal_tip"),
        ("skullbase", "skull_tip"),
        ("l_wrist", None),  # five fingers: no one tip
        ("l_eyeball_joint", None),  # no tip below it
        ("HumanoidRoot", None),
    ],
)
def test_the_standard_tip_at_the_end_of_a_chain(joint, tip):
    assert hanim.chain_tip(joint) == tip
