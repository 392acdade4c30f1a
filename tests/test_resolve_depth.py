"""Extreme nesting: valid input of any length reads (long chains of PROTOs, deep USE
chains), and nesting past the limit (nodes and PROTO bodies together) is one located
error, V204 -- never a RecursionError."""

from __future__ import annotations

import json

import pytest

import vrmltools
from vrmltools.cli import main
from vrmltools.errors import Diagnostic, VrmlError
from vrmltools.model.scene import Node, ProtoDeclaration, Scene
from vrmltools.spec.nodes import node_type_from_items
from vrmltools.syntax.resolve import MAX_DEPTH
from vrmltools.syntax.rules import RuleChecker, bottom_up, effective_type

H = "#VRML V2.0 utf8\n"
CHAIN = 1500  # PROTOs: the recursive checker ran out of stack at about 500
MF = "exposedField MFNode c [ ]"

# Each PROTO instances the one before; P0 is the root. (interface, P0's body, P_i's body)
CHAINS = {
    "instance": (MF, "Group { children IS c }", "P{0} {{ c IS c }}"),
    "in a Group": (MF, "Group { children IS c }", "Group {{ children P{0} {{ c IS c }} }}"),
    "SFNode": ("exposedField SFNode c NULL", "Shape { geometry IS c }", "P{0} {{ c IS c }}"),
}


def chain(kind: str, n: int = CHAIN) -> str:
    interface, first, body = CHAINS[kind]
    text = H + f"PROTO P0 [ {interface} ] {{ {first} }}\n"
    for i in range(1, n):
        text += f"PROTO P{i} [ {interface} ] {{ {body.format(i - 1)} }}\n"
    return text


def errors_of(text: str) -> list[Diagnostic]:
    try:
        vrmltools.parse(text, "deep.wrl")
    except VrmlError as error:
        return [d for d in error.diagnostics if d.is_error]
    return []


@pytest.mark.parametrize("kind", CHAINS)
def test_a_long_chain_of_protos_reads_and_its_classes_go_down_it(kind):
    last = f"P{CHAIN - 1}"
    value = "Material { }" if kind == "SFNode" else "[ Shape { } Material { } ]"
    text = chain(kind) + f"{last} {{ c {value} }}\nShape {{ geometry {last} {{ }} }}\n"
    scene = vrmltools.parse(text, "chain.wrl")
    found = {(d.code, d.message) for d in scene.diagnostics}
    slot = "geometry" if kind == "SFNode" else "child"
    assert found == {
        ("V305", f"Material cannot be used in {last}.c (a {slot} node goes there)"),
        ("V305", f"{last} cannot be used in Shape.geometry (a geometry node goes there)"),
    }
    assert vrmltools.parse(vrmltools.dump(scene)).protos[-1].name == last


def test_a_cycle_through_the_children_of_a_long_chain_is_found():
    text = chain("in a Group") + f"DEF X P{CHAIN - 1} {{ c [ USE X ] }}\n"
    assert [d.code for d in errors_of(text)] == ["V401"]


def test_a_long_chain_of_protos_passes_check(tmp_path, capsys):
    path = tmp_path / "chain.wrl"
    path.write_text(chain("instance") + f"P{CHAIN - 1} {{ c [ Shape {{ }} ] }}\n")
    assert main(["check", "--json", str(path)]) == 0
    assert json.loads(capsys.readouterr().out)["files"][0]["diagnostics"] == []


OPEN = "PROTO P [ ] { "
COLUMN = len(OPEN) * MAX_DEPTH + len("PROTO ") + 1  # the name of the first PROTO too deep


def nested_protos(n: int) -> str:
    """``n`` PROTOs, each declared in the body of the one before, a Group innermost."""
    return H + OPEN * n + "Group { }" + " }" * n + "\n"


@pytest.mark.parametrize("n", [MAX_DEPTH + 1, 5 * MAX_DEPTH])
def test_protos_nested_past_the_limit_are_one_located_error(n):
    errors = errors_of(nested_protos(n))
    deep = [d for d in errors if d.code == "V204"]
    assert [str(d).splitlines()[0] for d in deep] == [
        f"deep.wrl:2:{COLUMN}: error: PROTO P: nodes and PROTO bodies nested deeper than "
        f"{MAX_DEPTH} levels [V204]"
    ]
    assert {d.code for d in errors} == {"V204", "V504"}  # each outer body holds no node


def test_nested_protos_past_the_limit_fail_check_with_one_json_object(tmp_path, capsys):
    path = tmp_path / "deep.wrl"
    path.write_text(nested_protos(5 * MAX_DEPTH))
    assert main(["check", "--json", str(path)]) == 1
    report = json.loads(capsys.readouterr().out)
    (deep,) = [d for d in report["files"][0]["diagnostics"] if d["code"] == "V204"]
    assert (deep["line"], deep["column"]) == (2, COLUMN)


def alternating(k: int) -> str:
    """PROTOs declared in Groups in PROTO bodies, each instanced beside its Group:
    2k levels."""
    inner = "Group { children IS c }"
    for i in reversed(range(1, k)):
        inner = f"Group {{ PROTO P{i} [ {MF} ] {{ {inner} }} children [ P{i} {{ c IS c }} ] }}"
    return H + f"PROTO P0 [ {MF} ] {{ {inner} }}\nP0 {{ c [ Shape {{ geometry Box {{ }} }} ] }}\n"


def bodies(n: int) -> str:
    """n - 1 PROTOs nested, each body a Group, the next PROTO and an instance of it: n
    levels."""
    return H + "PROTO P [ ] { Group { } " * (n - 1) + " } P { }" * (n - 1) + "\n"


def deep_body(n: int) -> str:
    """Transforms n - 1 deep in a PROTO body, IS at the bottom: n levels."""
    opening = "Transform { children [ " * (n - 3)
    closing = " ] }" * (n - 3)
    bottom = "Transform { translation IS t children Shape { } }"
    return (
        H
        + f"PROTO P [ exposedField SFVec3f t 0 0 0 ] {{ {opening}{bottom}{closing} }}\n"
        + "P { t 1 2 3 }\n"
    )


def groups(n: int) -> str:
    return H + "Group { children [ " * (n - 1) + "Shape { }" + " ] }" * (n - 1) + "\n"


DEEPEST = {  # inputs exactly MAX_DEPTH levels deep, by how many levels they take
    "nodes": (groups, MAX_DEPTH),
    "PROTO bodies": (bodies, MAX_DEPTH),
    "alternating": (alternating, MAX_DEPTH // 2),
    "in a body": (deep_body, MAX_DEPTH),
}
COMMANDS = [
    ["check"],
    ["fmt"],
    ["info", "--json"],
    ["hanim"],
    ["x3d"],
    ["x3d", "--encoding", "classic"],
]


@pytest.mark.parametrize("case", DEEPEST)
def test_nesting_up_to_the_limit_reads_with_every_command(case, tmp_path, capsys):
    make, levels = DEEPEST[case]
    path = tmp_path / "deepest.wrl"
    path.write_text(make(levels))
    for command in COMMANDS:
        assert main([*command, str(path)]) == 0, command
        assert "Traceback" not in capsys.readouterr().err
    scene = vrmltools.parse(path.read_text())
    assert vrmltools.dump(vrmltools.parse(vrmltools.dump(scene))) == vrmltools.dump(scene)


@pytest.mark.parametrize("case", DEEPEST)
def test_one_level_more_is_a_located_error(case):
    make, levels = DEEPEST[case]
    errors = errors_of(make(levels + 1))
    deep = [d for d in errors if d.code == "V204"]
    assert deep and all(d.location is not None and d.location.line == 2 for d in deep)
    # what is refused leaves a PROTO body without a node, or an instance of it too deep
    assert {d.code for d in errors} <= {"V204", "V504"}


def test_walk_goes_down_a_use_chain_of_any_depth():
    nodes = [Node("Group")]
    for _ in range(5000):
        nodes.append(Node("Group", fields={"children": [nodes[-1]]}))
    scene = Scene([nodes[-1]])
    assert list(scene) == nodes[::-1]
    assert list(scene.walk(unique=True, protos=True)) == nodes[::-1]


def test_every_occurrence_of_a_use_chain_from_the_file_is_walked():
    n = 500
    text = H + "DEF N0 Group { }\n"
    text += "".join(f"DEF N{i} Group {{ children USE N{i - 1} }}\n" for i in range(1, n))
    scene = vrmltools.parse(text)
    assert sum(1 for _ in scene) == n * (n + 1) // 2
    assert sum(1 for _ in scene.walk(unique=True)) == n


def test_bottom_up_puts_what_an_item_depends_on_first():
    needs = {"a": ["b", "c"], "b": ["c"], "c": [], "d": ["a"]}
    assert bottom_up("d", needs.__getitem__, set()) == ["c", "b", "a", "d"]
    assert bottom_up("a", needs.__getitem__, {id("c")}) == ["b", "a"]  # c is known


def test_a_cycle_of_protos_ends():
    """Only resolved EXTERNPROTOs could make one; the checkers must still end."""
    first, second = ProtoDeclaration("A", [], []), ProtoDeclaration("B", [], [])
    specs = [node_type_from_items(d.name, [], declaration=d) for d in (first, second)]
    first.body = [Node("B", spec=specs[1], is_maps=[("c", "c")])]
    second.body = [Node("A", spec=specs[0], is_maps=[("c", "c")])]
    assert effective_type(Node("A", spec=specs[0])) is None
    assert RuleChecker(lambda *finding: None).proto_classes(first) == {}
