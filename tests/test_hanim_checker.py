"""The H-Anim 1.1 checker: corpus verdicts, mutants of conformant figures, the summary."""

from __future__ import annotations

import csv
import gzip
import re
from collections.abc import Callable
from pathlib import Path

import pytest

import vrmltools
from corpus import CORPUS, entries
from vrmltools.hanim import check_humanoids
from vrmltools.hanim.examples import EXAMPLES, apply
from vrmltools.hanim.figure import figure_text
from vrmltools.model.scene import ExternProtoDeclaration, Node, ProtoDeclaration, Scene

VERDICTS = Path(__file__).parent / "fixtures" / "hanim_verdicts.tsv"
NANCY = "hanim/freewrl/H-Anim/nancy_h-anim.wrl"
MUTATION_CODES = {"H101", "H121", "H130", "H140", "H161"}
needs_corpus = pytest.mark.skipif(not CORPUS.exists(), reason="../shared/corpus is absent")


def verdicts() -> dict[str, tuple[bool, set[str], set[str]]]:
    with VERDICTS.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle, delimiter="\t"))
    return {
        r["file"]: (r["conformant"] == "yes", _codes(r["errors"]), _codes(r["warnings"]))
        for r in rows
    }


def _codes(text: str) -> set[str]:
    return set(filter(None, text.split(",")))


def load_corpus(rel: str) -> Scene:
    return vrmltools.load(CORPUS / rel)


# --- every humanoid of the corpus ----------------------------------------------------------


def _may_hold_a_humanoid(path: Path) -> bool:
    """A cheap byte test before parsing: a Humanoid interface names joints and a body."""
    data = path.read_bytes()
    if data[:2] == b"\x1f\x8b":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError):
            return False
    return b"joints" in data and (b"humanoidBody" in data or b"skeleton" in data)


@needs_corpus
def test_every_corpus_humanoid_has_a_recorded_verdict():
    found = set()
    for entry in entries():
        if entry.dialect != "vrml97" or not _may_hold_a_humanoid(entry.path):
            continue
        scene, _ = vrmltools.read(entry.path)
        if scene is not None and check_humanoids(scene).humanoids:
            found.add(entry.rel)
    assert found == set(verdicts())


def _text(rel: str) -> str:
    return (CORPUS / rel).read_text(encoding="latin-1")


@needs_corpus
@pytest.mark.parametrize("rel", sorted(verdicts()))
def test_corpus_verdict(rel):
    conformant, errors, warnings = verdicts()[rel]
    report = check_humanoids(load_corpus(rel))
    assert report.conformant is conformant
    assert {d.code for d in report.diagnostics if d.is_error} == errors
    assert {d.code for d in report.diagnostics if not d.is_error} == warnings
    assert all(d.location is not None and d.hint for d in report.diagnostics)


@needs_corpus
def test_nancy_summary():
    (nancy,) = check_humanoids(load_corpus(NANCY)).humanoids
    summary = nancy.as_dict()
    assert (summary["name"], summary["version"], summary["interface"]) == ("nancy", "1.1", "1.1")
    assert len(summary["joints"]) == 17 and len(summary["segments"]) == 16
    assert summary["loa"] == 0  # no vl5 and no midtarsals: LOA 1 is not reached
    assert summary["viewpoints"] == ["InclinedView", "FrontView", "SideView", "TopView"]
    animated = summary["animated"]
    assert len(animated) == 17
    assert {c["field"] for c in animated["HumanoidRoot"]} == {"rotation", "translation"}
    assert {c["source_type"] for c in animated["l_elbow"]} == {"OrientationInterpolator"}
    assert len(animated["l_elbow"]) == 4  # stand, walk, run, jump


@needs_corpus
def test_robot_extension_fields_are_warnings():
    report = check_humanoids(load_corpus("hanim/openhrp3/sample.wrl"))
    extensions = [d for d in report.diagnostics if d.code == "H106"]
    assert {m for d in extensions for m in ("jointType", "jointAxis") if m in d.message} == {
        "jointType",
        "jointAxis",
    }
    assert all(not d.is_error for d in extensions)


@needs_corpus
def test_later_interface_is_told_from_1_1():
    (diamond,) = check_humanoids(load_corpus("hanim/xj3d/exporter/DiamondManLOA-0.wrl")).humanoids
    assert diamond.interface == "200x" and diamond.version == "2.0"
    assert len(diamond.labels("Joint")) == 17 and len(diamond.labels("Site")) == 11


# --- synthetic figures ----------------------------------------------------------------------


@pytest.mark.parametrize("loa", [0, 1, 2, 3])
def test_synthetic_figure_is_clean_and_reaches_its_loa(loa):
    report = check_humanoids(vrmltools.parse(figure_text(loa)))
    assert report.diagnostics == []
    assert report.humanoids[0].loa == loa


def test_a_scene_without_humanoid_gets_a_warning():
    report = check_humanoids(vrmltools.parse("#VRML V2.0 utf8\nGroup { }\n"))
    assert report.humanoids == [] and report.codes == {"H100"} and report.conformant


def test_humanoid_found_by_interface_under_any_proto_name():
    text = figure_text(1).replace("Humanoid", "Figure").replace(" Joint", " Gelenk")
    text = text.replace("PROTO Joint", "PROTO Gelenk")
    (humanoid,) = check_humanoids(vrmltools.parse(text)).humanoids
    assert humanoid.humanoid.node.type == "Figure" and len(humanoid.labels("Joint")) == 18


def test_externproto_humanoid_is_found():
    text = figure_text(0)
    head, _, rest = text.partition("PROTO Humanoid [")
    interface, _, after = rest.partition("]\n{")
    body_end = after.index("\n}\n") + 3
    extern = f'EXTERNPROTO Humanoid [{_extern_items(interface)}] "humanoid.wrl#Humanoid"\n'
    scene = vrmltools.parse(head + extern + after[body_end:])
    report = check_humanoids(scene)
    declaration = report.humanoids[0].humanoid.node.spec.declaration
    assert isinstance(declaration, ExternProtoDeclaration) and declaration in scene.protos
    assert report.humanoids[0].loa == 0 and report.codes == set()


def _extern_items(interface: str) -> str:
    lines = [line.split()[:3] for line in interface.strip().splitlines()]
    return "\n" + "\n".join(" ".join(w) for w in lines) + "\n"


# --- mutants ----------------------------------------------------------------------------------


def _joint(scene: Scene, name: str) -> Node:
    return next(n for n in scene.walk() if n.type == "Joint" and n.get("name") == name)


def _parent_of(scene: Scene, child: Node) -> Node:
    return next(n for n in scene.walk() if child in (n.fields.get("children") or []))


def rename_near_miss(scene: Scene) -> None:
    _joint(scene, "l_elbow").fields["name"] = "l_elbo"


def swap_parent(scene: Scene) -> None:
    """Hang r_knee under l_hip: a branch crossing to the other leg."""
    knee = _joint(scene, "r_knee")
    _parent_of(scene, knee).fields["children"].remove(knee)
    _joint(scene, "l_hip").fields["children"].append(knee)


def leave_out_of_joints(scene: Scene) -> None:
    humanoid = next(n for n in scene.walk() if n.type == "Humanoid")
    humanoid.fields["joints"].remove(_joint(scene, "l_knee"))


def move_left_to_right(scene: Scene) -> None:
    hip = _joint(scene, "l_hip")
    x, y, z = hip["center"]
    hip.fields["center"] = (-abs(x) - 0.05, y, z)


MUTANTS: dict[str, tuple[Callable[[Scene], None], str]] = {
    "joint renamed to a near miss": (rename_near_miss, "H121"),
    "parent swapped": (swap_parent, "H130"),
    "joint left out of joints": (leave_out_of_joints, "H140"),
    "left joint moved to the right": (move_left_to_right, "H161"),
}
# Real 1.1 files often leave the lists incomplete: the facts sheet says warn, do not fail.
WARNED_MUTANTS = {"joint left out of joints"}
PROTO_TYPE = re.compile(r"(exposedField\s+)MFFloat(\s+stiffness\s+)\[ 0 0 0 \]")


def change_proto_field_type(text: str) -> str:
    mutated, count = PROTO_TYPE.subn(r"\1SFVec3f\g<2>0 0 0", text, count=1)
    assert count == 1
    return mutated


def _sources() -> list[tuple[str, Callable[[], str]]]:
    out: list[tuple[str, Callable[[], str]]] = [("synthetic LOA 1", lambda: figure_text(1))]
    if CORPUS.exists():
        out.append((NANCY, lambda: _text(NANCY)))
    return out


SOURCES = _sources()


@pytest.mark.parametrize("source", SOURCES, ids=[s for s, _ in SOURCES])
def test_unmutated_conformant_sources_raise_no_mutation_code(source):
    report = check_humanoids(vrmltools.parse(source[1]()))
    assert report.conformant and not report.codes & MUTATION_CODES


@pytest.mark.parametrize("source", SOURCES, ids=[s for s, _ in SOURCES])
@pytest.mark.parametrize("mutant", MUTANTS, ids=list(MUTANTS))
def test_mutant_is_caught_with_its_code(source, mutant):
    mutate, code = MUTANTS[mutant]
    scene = vrmltools.parse(source[1]())
    mutate(scene)
    report = check_humanoids(scene)
    fails = mutant not in WARNED_MUTANTS
    assert report.conformant is not fails
    caught = [d for d in report.diagnostics if d.code == code]
    assert len(caught) == 1 and caught[0].is_error is fails and caught[0].location


@pytest.mark.parametrize("source", SOURCES, ids=[s for s, _ in SOURCES])
def test_proto_field_type_change_is_caught(source):
    report = check_humanoids(vrmltools.parse(change_proto_field_type(source[1]())))
    (caught,) = [d for d in report.diagnostics if d.code == "H101"]
    assert "stiffness is SFVec3f" in caught.message and not report.conformant


def test_near_miss_message_suggests_the_standard_name():
    scene = vrmltools.parse(figure_text(1))
    rename_near_miss(scene)
    (miss,) = [d for d in check_humanoids(scene).diagnostics if d.code == "H121"]
    assert "did you mean 'l_elbow'" in miss.message and 'name "l_elbow"' in (miss.hint or "")


@pytest.mark.parametrize("name", ["l_elobw", "hanim_l_elbow", ""])
def test_a_misnamed_joint_is_one_finding_not_a_cascade(name):
    """The Joint's name is what is wrong: its Segment is where it belongs (no H133), and
    its DEF name is the right one (no H150 asking to rename it after the typo)."""
    text = figure_text(1).replace('name "l_elbow"', f'name "{name}"' if name else "")
    report = check_humanoids(vrmltools.parse(text))
    assert report.codes == ({"H121"} if name else {"H123"})


def test_skipping_a_joint_the_figure_has_is_caught():
    scene = vrmltools.parse(figure_text(1))
    wrist = _joint(scene, "l_wrist")
    _parent_of(scene, wrist).fields["children"].remove(wrist)
    _joint(scene, "l_shoulder").fields["children"].append(wrist)
    (skip,) = [d for d in check_humanoids(scene).diagnostics if d.code == "H130"]
    assert "below 'l_shoulder', but 'l_elbow', nearer in H-Anim 1.1, is in the figure" in (
        skip.message
    )
    assert skip.hint == "move it under 'l_elbow'"


def test_skipping_joints_the_figure_omits_is_allowed():
    # LOA 1 hangs the shoulders on vl5: the 18 vertebrae and clavicle joints between are omitted
    report = check_humanoids(vrmltools.parse(figure_text(1)))
    assert "H130" not in report.codes
    shoulder = next(p for p in report.humanoids[0].humanoid.parts if p.name == "l_shoulder")
    assert shoulder.parent_joint is not None and shoulder.parent_joint.name == "vl5"


def test_a_joint_in_a_site_in_a_segment_is_still_inside_the_segment():
    hand = 'Segment { name "l_hand" }'
    inside = 'Segment { name "l_hand" children Site { name "l_dactylion" children Joint { name "l_thumb1" } } }'
    report = check_humanoids(vrmltools.parse(apply(figure_text(1), [(hand, inside)])))
    assert "H132" in [d.code for d in report.diagnostics]


def test_an_externproto_humanoid_that_leaves_version_out_is_not_said_to_be_wrong():
    """An EXTERNPROTO's defaults are in its own file: a version the instance does not
    give is unknown here, not wrong (the figure's PROTOs declared as EXTERNPROTOs)."""
    text = figure_text(1)
    body = text[text.index("DEF hanim_synthetic Humanoid") :].replace('  version "1.1"\n', "")
    protos = [s for s in vrmltools.parse(text).statements if isinstance(s, ProtoDeclaration)]
    heads = [
        f"EXTERNPROTO {p.name} [ "
        + " ".join(f"{d.access} {d.type} {d.name}" for d in p.interface)
        + f' ] "hanim.wrl#{p.name}"'
        for p in protos
    ]
    scene = vrmltools.parse("#VRML V2.0 utf8\n" + "\n".join(heads) + "\n" + body)
    report = check_humanoids(scene)
    assert [h.loa for h in report.humanoids] == [1]  # found, its Joints in place
    assert "H110" not in [d.code for d in report.diagnostics]


def test_a_joint_proto_without_its_optional_items_is_still_a_joint():
    """llimit, ulimit, limitOrientation and stiffness mark a Joint's interface, but they
    are optional: a PROTO called Joint without them is a Joint missing them (H105), not a
    Site."""
    optional = [
        "  exposedField MFFloat llimit [ ]\n",
        "  exposedField SFRotation limitOrientation 0 0 1 0\n",
        "  exposedField MFFloat stiffness [ 0 0 0 ]\n",
        "  exposedField MFFloat ulimit [ ]\n",
    ]
    report = check_humanoids(vrmltools.parse(apply(figure_text(1), [(o, "") for o in optional])))
    assert [h.loa for h in report.humanoids] == [1]
    assert {d.code for d in report.diagnostics} == {"H105"}


@pytest.mark.parametrize(("written", "differs"), [("0 1 0 0", False), ("0 1 0 0.5", True)])
def test_a_rotation_default_is_compared_as_a_rotation(written, differs):
    """limitOrientation's default is no turn, ``0 0 1 0``; ``0 1 0 0`` is that too."""
    edit = ("limitOrientation 0 0 1 0", f"limitOrientation {written}")
    report = check_humanoids(vrmltools.parse(apply(figure_text(1), [edit])))
    assert ("H103" in report.codes) == differs


@pytest.mark.parametrize(
    ("proto", "item"), [("Humanoid", "joints"), ("Joint", "children"), ("Segment", "children")]
)
def test_a_part_proto_lacking_a_required_item_is_still_that_part(proto, item):
    """A PROTO named Humanoid, Joint or Segment that leaves out an item H-Anim 1.1 requires
    is taken for that part, and the missing item is the finding (H104), not "no humanoid"."""
    lines = figure_text(1).splitlines(keepends=True)
    start = lines.index(f"PROTO {proto} [\n")
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("PROTO "))
    at = next(i for i in range(start, end) if f"MFNode {item} [ ]" in lines[i])
    body = [line.replace(f"{item} IS {item}", "") for line in lines[at + 1 : end]]
    report = check_humanoids(vrmltools.parse("".join(lines[:at] + body + lines[end:])))
    assert len(report.humanoids) == 1
    (missing,) = [d for d in report.diagnostics if d.code == "H104"]
    assert f"{proto} PROTO {proto} lacks {item}, which H-Anim 1.1 requires" in missing.message
    assert "H100" not in report.codes and "H108" not in report.codes


@pytest.mark.parametrize(
    ("segment", "message"),
    [
        (
            'Segment { name "l_hand" momentsOfInertia [ 1 0 0 ] }',
            "Segment l_hand: momentsOfInertia holds 3 values; H-Anim 1.1 means 9 (a 3x3 matrix)",
        ),
        (
            'Segment { name "l_hand" displacers Displacer { name "l_hand_feature" '
            "coordIndex [ 0 1 2 ] displacements [ 0 0 0.01 ] } }",
            "Displacer l_hand_feature: 1 displacements for 3 coordIndex entries",
        ),
        ('Segment { name "l_hand" momentsOfInertia [ 1 0 0 0 1 0 0 0 1 ] }', None),
    ],
)
def test_values_h_anim_lays_out_are_checked(segment, message):
    text = figure_text(1).replace('Segment { name "l_hand" }', segment)
    found = [d.message for d in check_humanoids(vrmltools.parse(text)).diagnostics]
    assert [m for m in found if message and m.startswith(message)] or (
        message is None and not found
    )


def test_a_joint_above_humanoid_root_is_told_to_let_the_root_be_the_top():
    scene = vrmltools.parse(figure_text(1))
    humanoid = scene.defs["hanim_synthetic"]
    root = _joint(scene, "HumanoidRoot")
    world = Node("Joint", {"name": "world", "children": [root]}, name="hanim_world")
    world.spec = root.spec
    humanoid.fields["humanoidBody"] = [world]
    (outside,) = [d for d in check_humanoids(scene).diagnostics if d.code == "H131"]
    assert outside.message.startswith("Joint world is outside HumanoidRoot")
    assert (
        outside.hint
        == "HumanoidRoot is the top Joint: put it directly in humanoidBody, not in world"
    )


def test_a_part_missing_from_its_list_without_a_def_is_told_to_get_one():
    scene = vrmltools.parse(figure_text(1))
    hand = next(n for n in scene.walk() if n.type == "Segment" and n.get("name") == "l_hand")
    hand.name = None
    humanoid = scene.defs["hanim_synthetic"]
    humanoid.fields["segments"] = [s for s in humanoid["segments"] if s is not hand]
    (missing,) = [d for d in check_humanoids(scene).diagnostics if d.code == "H141"]
    assert missing.hint == "give it a DEF name and add a USE of it to segments"


def test_a_part_used_again_in_the_tree_is_said_where():
    text = apply(figure_text(1), EXAMPLES["H136"])  # USE hanim_l_ankle beside the l_hand
    (again,) = [d for d in check_humanoids(vrmltools.parse(text)).diagnostics if d.code == "H136"]
    assert again.message == "Joint l_ankle appears twice in the tree: a USE of it in Joint l_wrist"
