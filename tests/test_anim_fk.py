"""Forward kinematics of Transform hierarchies, against ISO/IEC 14772-1 6.52 as written:
``P' = T C R SR S -SR -C P``, each node's matrix times its parent's."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vrmltools.anim.diff import world_matrices, world_positions
from vrmltools.syntax.reader import parse

WORLD = """#VRML V2.0 utf8
DEF A Transform { children [
  DEF B Transform { children [
    DEF C Transform { }
  ] }
] }
"""
FIELDS = ("translation", "center", "rotation", "scale", "scaleOrientation")


def _rotation(axis_angle: np.ndarray) -> np.ndarray:
    x, y, z = axis_angle[:3] / np.linalg.norm(axis_angle[:3])
    c, s = np.cos(axis_angle[3]), np.sin(axis_angle[3])
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    out = np.eye(4)
    out[:3, :3] = np.eye(3) + s * k + (1 - c) * k @ k  # Rodrigues
    return out


def _move(v: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = v
    return out


def _spec_matrix(t, c, r, s, so) -> np.ndarray:
    sr = _rotation(so)
    return _move(t) @ _move(c) @ _rotation(r) @ sr @ np.diag([*s, 1.0]) @ sr.T @ _move(-c)


vectors = st.lists(st.floats(-2, 2), min_size=3, max_size=3)
axes = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1)
rotations = st.tuples(axes, st.floats(-3, 3)).map(lambda a: [*a[0], a[1]])
scales = st.lists(st.floats(0.2, 3), min_size=3, max_size=3) | st.just([1.0, 1.0, 1.0])
node_fields = st.tuples(vectors, vectors, rotations, scales, rotations)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(node_fields, min_size=3, max_size=3), min_size=1, max_size=3))
def test_world_transforms_follow_the_spec_formula(samples):
    """Every node's fields animated over a few samples (scale and scale orientation
    included), each sample composed as the spec writes it."""
    scene = parse(WORLD)
    nodes = [scene.defs[name] for name in "ABC"]
    animated = {
        (id(node), name): np.array([sample[k][f] for sample in samples], dtype=float)
        for k, node in enumerate(nodes)
        for f, name in enumerate(FIELDS)
    }
    matrices = world_matrices(nodes[0], animated, len(samples))
    positions = world_positions(nodes[0], animated, len(samples))
    for i, sample in enumerate(samples):
        world = np.eye(4)
        for k, name in enumerate("ABC"):
            fields = [np.array(v, dtype=float) for v in sample[k]]
            world = world @ _spec_matrix(*fields)
            centre = world @ np.array([*fields[1], 1.0])
            np.testing.assert_allclose(positions[name][i], centre[:3], atol=1e-9)
            np.testing.assert_allclose(matrices[name][i][:3, :3], world[:3, :3], atol=1e-9)
            np.testing.assert_allclose(matrices[name][i][:3, 3], centre[:3], atol=1e-9)


def test_unanimated_fields_come_from_the_file():
    scene = parse(
        "#VRML V2.0 utf8\n"
        "DEF A Transform { translation 1 0 0 rotation 0 0 1 1.5707963267948966\n"
        "  children DEF B Transform { translation 0 2 0 scale 2 2 2 center 0 1 0 } }\n"
    )
    positions = world_positions(scene.defs["A"], {}, 2)
    # B's centre (0, 1, 0) in B: B moves it by T C (S at the centre keeps it) to (0, 3, 0);
    # A turns it a quarter about z to (-3, 0, 0) and moves it to (-2, 0, 0)
    np.testing.assert_allclose(positions["B"], [[-2.0, 0.0, 0.0]] * 2, atol=1e-12)
    np.testing.assert_allclose(positions["A"], [[1.0, 0.0, 0.0]] * 2, atol=1e-12)


def test_positions_of_some_names_are_those_of_all_bit_for_bit():
    """Posing only the named nodes and what is above them (the guard's checks) leaves
    out the side branches, and gives the same values."""
    scene = parse(
        "#VRML V2.0 utf8\n"
        "DEF R Transform { rotation 0 1 0 0.3 children [\n"
        "  DEF S Transform { translation 0 1 0 children DEF T Transform { center 0 1 0 } }\n"
        "  DEF U Transform { scale 2 1 1 children DEF V Transform { translation 1 0 0 } }\n"
        "  Transform { children DEF W Transform { rotation 1 0 0 1 } }\n"
        "] }\n"
    )
    rng = np.random.default_rng(3)
    animated = {
        (id(scene.defs["S"]), "rotation"): np.column_stack(
            [rng.normal(size=(5, 3)), rng.normal(size=5)]
        )
    }
    every = world_positions(scene.defs["R"], animated, 5)
    some = world_positions(scene.defs["R"], animated, 5, ["T", "W"])
    assert set(some) == {"T", "W"} and set(every) == {"R", "S", "T", "U", "V", "W"}
    assert all(np.array_equal(some[name], every[name]) for name in some)
