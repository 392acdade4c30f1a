"""H-Anim 1.1 humanoids made by code: the five PROTO declarations from the interface table
(H-Anim 1.1 §1, bodies as in the 1.1 examples) and a figure of any Level of Articulation
with plausible rest centres (left at +X, legs below the hips), one Segment per joint,
every part DEF'd ``hanim_<name>`` and listed, one Site and one Viewpoint.

The figure passes :func:`vrmltools.hanim.check_humanoids` without a finding; it is the base
the examples in ``docs/hanim.md`` and the mutation tests edit.
"""

from __future__ import annotations

from vrmltools.spec import hanim

_BODIES = {
    "Humanoid": """Transform {
    bboxCenter IS bboxCenter bboxSize IS bboxSize center IS center rotation IS rotation
    scale IS scale scaleOrientation IS scaleOrientation translation IS translation
    children [ Group { children IS viewpoints } Group { children IS humanoidBody } ]
  }""",
    "Joint": """Transform {
    center IS center children IS children rotation IS rotation scale IS scale
    scaleOrientation IS scaleOrientation translation IS translation
  }""",
    "Segment": """Group {
    addChildren IS addChildren bboxCenter IS bboxCenter bboxSize IS bboxSize
    children IS children removeChildren IS removeChildren
  }""",
    "Site": """Transform {
    addChildren IS addChildren bboxCenter IS bboxCenter bboxSize IS bboxSize center IS center
    children IS children removeChildren IS removeChildren rotation IS rotation scale IS scale
    scaleOrientation IS scaleOrientation translation IS translation
  }""",
    "Displacer": "Group { }",
}


def proto_text(role: str, name: str | None = None) -> str:
    """The H-Anim 1.1 PROTO declaration of ``role`` (optionally under another name)."""
    items = "\n".join(
        f"  {i.access} {i.type} {i.name} {i.default}".rstrip()
        for i in hanim.interfaces()[role].values()
    )
    return f"PROTO {name or role} [\n{items}\n]\n{{\n  {_BODIES[role]}\n}}\n"


def centre(joint: hanim.StandardJoint) -> tuple[float, float, float]:
    """A plausible rest centre: height by body part, x by side and distance from the spine."""
    sign = {"l": 1.0, "r": -1.0, "c": 0.0}[joint.side]
    if joint.group == "leg":
        return (0.1 * sign, 0.9 - 0.12 * (joint.depth - 2), 0.0)
    if joint.group in ("arm", "hand"):
        return (sign * (0.05 + 0.06 * (joint.depth - 17)), 1.4, 0.0)
    if joint.group == "face":
        return (0.03 * sign, 1.65, 0.08)
    return (0.0, 0.82 + 0.03 * joint.depth, 0.0)


SITE_TEXT = ' children DEF hanim_crotch Site { name "crotch" translation 0 0.8 0 }'


def figure_text(loa: int = 1, *, name: str = "synthetic") -> str:
    """A conformant VRML97 humanoid with the joints of ``loa`` (0-3), one Segment each."""
    table = hanim.joints()
    present = [j for j in table if j in hanim.loa_joints(loa)]  # table order: stable text
    children: dict[str, list[str]] = {n: [] for n in present}
    for joint in present:
        above = table[joint].parent
        while above and above not in present:
            above = table[above].parent
        if above:
            children[above].append(joint)

    def joint_text(joint: str, indent: str) -> str:
        row = table[joint]
        x, y, z = centre(row)
        site = SITE_TEXT if row.segment == site_on else ""
        inner = [
            f'{indent}  DEF hanim_{row.segment} Segment {{ name "{row.segment}"{site} }}',
            *(joint_text(c, indent + "  ") for c in children[joint]),
        ]
        body = "\n".join(inner)
        return (
            f'{indent}DEF hanim_{joint} Joint {{ name "{joint}" center {x:g} {y:g} {z:g}\n'
            f"{indent} children [\n{body}\n{indent} ] }}"
        )

    site_on = "pelvis" if "sacroiliac" in present else "sacrum"
    joints = " ".join(f"USE hanim_{j}" for j in present)
    segments = " ".join(f"USE hanim_{table[j].segment}" for j in present)
    return (
        "#VRML V2.0 utf8\n"
        + "".join(proto_text(role) for role in hanim.ROLES)
        + f'DEF hanim_{name} Humanoid {{\n  name "{name}"\n  version "1.1"\n'
        + '  info [ "authorName=vrmltools tests" "copyright=none" ]\n'
        + f"  humanoidBody [\n{joint_text(hanim.ROOT, '    ')}\n  ]\n"
        + f"  joints [ {joints} ]\n  segments [ {segments} ]\n"
        + "  sites [ USE hanim_crotch ]\n"
        + '  viewpoints [ DEF Front Viewpoint { position 0 1 3 description "front" } ]\n}\n'
    )
