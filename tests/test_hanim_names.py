"""Near misses of standard names get the standard name as a suggestion; additions do not."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vrmltools.hanim.names import near_miss
from vrmltools.spec import hanim


@pytest.mark.parametrize(
    ("name", "role", "standard"),
    [
        ("humanoidroot", "Joint", "HumanoidRoot"),
        ("L_Elbow", "Joint", "l_elbow"),
        ("hanim_l_knee", "Joint", "l_knee"),
        ("humanoid_root", "Joint", "HumanoidRoot"),
        ("l_talocrural", "Joint", "l_ankle"),
        ("l_radiocarpal", "Joint", "l_wrist"),
        ("l_thigh", "Joint", "l_hip"),
        ("l_sholder", "Joint", "l_shoulder"),
        ("lThumb1", "Joint", "l_thumb1"),
        ("L_Thigh", "Segment", "l_thigh"),
        ("l_elbow", "Segment", "l_forearm"),
        ("hanim_skull", "Segment", "skull"),
        ("sellion_pt", "Site", "sellion"),
        ("Skull_Tip", "Site", "skull_tip"),
    ],
)
def test_near_miss_suggests_the_standard_name(name, role, standard):
    miss = near_miss(name, role)
    assert miss is not None and miss[0] == standard


def test_names_nearly_as_near_are_suggested_beside_the_nearest():
    standard, why = near_miss("l_eye_joint", "Joint")
    assert standard == "l_eyelid_joint"
    assert "l_eyeball_joint" in why and "l_eyebrow_joint" in why
    assert near_miss("l_sholder", "Joint") == ("l_shoulder", "a typo?")  # one alone is near


@pytest.mark.parametrize(
    "name",
    [
        "tail",
        "WAIST",
        "LLEG_HIP_R",
        "antenna",
        "Camera",
        "",
        "l_index4",
        "vt13",
        "l_hip2",
        "r_thumb0",
    ],
)
def test_additions_are_not_near_misses(name):
    assert near_miss(name, "Joint") is None


@pytest.mark.parametrize("name", ["l_middistal_tip", "r_forefoot_tip_2", "skull_marker"])
def test_sites_named_after_their_segment_are_additions_not_typos(name):
    assert near_miss(name, "Site") is None  # l_middistal_tip is close to l_middle_distal_tip


@pytest.mark.parametrize("name", ["l_dactylion_view", "sellion_view"])
def test_a_200x_viewpoint_site_is_an_addition_not_its_feature_point(name):
    assert near_miss(name, "Site") is None  # 1.1 has no Site that carries a viewpoint


@given(st.sampled_from(sorted(hanim.joints())))
def test_standard_names_are_never_near_misses(name):
    assert near_miss(name, "Joint") is None
    assert near_miss(hanim.joints()[name].segment, "Segment") is None


@given(st.sampled_from(sorted(hanim.joints())))
def test_any_case_change_of_a_joint_name_points_back_to_it(name):
    changed = name.swapcase()
    if changed != name:
        assert near_miss(changed, "Joint") == (name, "names are case-sensitive")
