"""The H-Anim 1.1 checks on one humanoid's tree (facts sheet §2-3), each yielding diagnostics.

Every rule is a function ``rule(humanoid) -> Iterator[Diagnostic]``; :data:`RULES` lists
them in the order their findings are reported.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator

from vrmltools.errors import Diagnostic, Location
from vrmltools.hanim.discovery import Humanoid, Part
from vrmltools.hanim.geometry import check_geometry
from vrmltools.hanim.names import PREFIX, near_miss
from vrmltools.hanim.values import check_values
from vrmltools.model.scene import Node
from vrmltools.spec import hanim
from vrmltools.spec.hanim import is_hanim_ancestor

Rule = Callable[[Humanoid], Iterator[Diagnostic]]
_NAME_CODES = {  # role -> (near miss, non-standard)
    "Joint": ("H121", "H122"),
    "Segment": ("H125", "H126"),
    "Site": ("H127", "H128"),
}
_LIST_CODES = {
    "joints": ("Joint", "H140"),
    "segments": ("Segment", "H141"),
    "sites": ("Site", "H142"),
}


def where(node: Node) -> Location | None:
    return node.location


def humanoid_label(humanoid: Humanoid) -> str:
    return humanoid.label


# version and info ---------------------------------------------------------------------------


def check_version(humanoid: Humanoid) -> Iterator[Diagnostic]:
    version = humanoid.node.get("version", "")
    if version is None:  # an EXTERNPROTO's default, which its own file holds: unknown here
        return
    if version != "1.1":
        yield Diagnostic(
            "H110",
            f'{humanoid_label(humanoid)} has version {version!r}, not "1.1"',
            where(humanoid.node),
            hint='set version "1.1" once the humanoid follows H-Anim 1.1',
        )


def check_info(humanoid: Humanoid) -> Iterator[Diagnostic]:
    info = humanoid.node.get("info", [])
    info = [info] if isinstance(info, str) else list(info or [])  # an SFString info (H101)
    if not info:
        yield Diagnostic(
            "H111",
            f"{humanoid_label(humanoid)} has an empty info field",
            where(humanoid.node),
            hint='add "key=value" strings: authorName=, authorEmail=, copyright=, '
            "creationDate=, usageRestrictions=, humanoidVersion=",
        )
        return
    loose = [s for s in info if "=" not in s]
    if loose:
        yield Diagnostic(
            "H111",
            f"{humanoid_label(humanoid)}: {len(loose)} info string(s) are not key=value, "
            f"e.g. {loose[0][:40]!r}",
            where(humanoid.node),
            hint='write each as "key=value" (authorName=..., copyright=...)',
        )


# names ------------------------------------------------------------------------------------


def check_names(humanoid: Humanoid) -> Iterator[Diagnostic]:
    for part in humanoid.parts:
        if part.role not in _NAME_CODES:
            continue
        if not part.name:
            yield Diagnostic(
                "H123",
                f"{part.role} {part.label} has no name",
                where(part.node),
                hint=f'give it the standard {part.role} name it stands for, e.g. name "..."',
            )
            continue
        yield from _name(part)


def _name(part: Part) -> Iterator[Diagnostic]:
    close_code, other_code = _NAME_CODES[part.role]
    if part.name in _standard(part.role):
        return
    miss = near_miss(part.name, part.role)
    if miss is not None:
        standard, why = miss
        yield Diagnostic(
            close_code,
            f"{part.role} name {part.name!r} is not standard; did you mean {standard!r}?",
            where(part.node),
            hint=f'name "{standard}" ({why})',
        )
        return
    yield Diagnostic(
        other_code,
        f"{part.role} name {part.name!r} is not an H-Anim 1.1 name (an extra {part.role})",
        where(part.node),
        hint=f"fine for an addition; applications that look {part.role}s up by name "
        "will not know it",
    )


def _standard(role: str) -> dict[str, str] | set[str]:
    if role == "Joint":
        return set(hanim.joints())
    if role == "Segment":
        return set(hanim.segments())
    return hanim.sites()


def check_duplicates(humanoid: Humanoid) -> Iterator[Diagnostic]:
    seen: dict[tuple[str, str], Part] = {}
    for part in humanoid.parts:
        if not part.name or part.role == "Displacer":
            continue
        first = seen.setdefault((part.role, part.name), part)
        if first is not part:
            yield Diagnostic(
                "H124",
                f"{part.role} name {part.name!r} is used twice (first at {first.node.location})",
                where(part.node),
                hint="every Joint, Segment and Site name must be unique in its humanoid",
            )
    for part in humanoid.repeated:
        holder = part.parent
        again = f"{holder.role} {holder.label}" if holder else humanoid.body_field or "the body"
        yield Diagnostic(
            "H136",
            f"{part.role} {part.label} appears twice in the tree: a USE of it in {again}",
            where(part.node),  # at its DEF: the model keeps no place for a USE
            hint="a part has one place in the body; USE it only in the humanoid's lists",
        )


# hierarchy --------------------------------------------------------------------------------


def check_root(humanoid: Humanoid) -> Iterator[Diagnostic]:
    roots = [p for p in humanoid.of_role("Joint") if p.name == hanim.ROOT]
    if not roots:
        top = [p.name for p in humanoid.of_role("Joint") if p.parent is None]
        hint = f'put one Joint {{ name "{hanim.ROOT}" }} in '
        hint += f"{humanoid.body_field or 'humanoidBody'} and the rest of the skeleton under it"
        if "sacroiliac" in top:  # H-Anim 1.0 figures are rooted there (facts sheet §6)
            hint += " (H-Anim 1.0 rooted figures at sacroiliac; 1.1 puts HumanoidRoot above it)"
        yield Diagnostic(
            "H120",
            f"{humanoid_label(humanoid)} has no HumanoidRoot joint",
            where(humanoid.node),
            hint=hint,
        )
        return
    for part in humanoid.of_role("Joint"):
        if part.parent is None and part.name != hanim.ROOT:
            yield Diagnostic(
                "H131",
                f"Joint {part.label} is outside HumanoidRoot (at the top of the body)",
                where(part.node),
                hint=_outside_root_hint(humanoid, part),
            )


def _outside_root_hint(humanoid: Humanoid, part: Part) -> str:
    """How to fix a top Joint other than HumanoidRoot: lift HumanoidRoot out of it, or
    move it under its standard parent (or the Joint it hangs from)."""
    holds_root = any(j.name == hanim.ROOT and _above(part, j) for j in humanoid.of_role("Joint"))
    if holds_root:
        return (
            f"HumanoidRoot is the top Joint: put it directly in humanoidBody, not in {part.label}"
        )
    parent = hanim.parents().get(part.name)
    where = repr(parent) if parent else "the Joint it hangs from"
    return f"only HumanoidRoot sits directly in humanoidBody; move it under {where}"


def _above(top: Part, part: Part) -> bool:
    above = part.parent
    while above is not None and above is not top:
        above = above.parent
    return above is top


def _segment_around(part: Part) -> Part | None:
    """The Segment a Joint sits in, below its parent Joint (through Sites, Displacers)."""
    above = part.parent
    while above is not None and above.role != "Joint":
        if above.role == "Segment":
            return above
        above = above.parent
    return None


def check_hierarchy(humanoid: Humanoid) -> Iterator[Diagnostic]:
    """A joint's nearest standard Joint above it must be its nearest standard ancestor
    that the figure has: omitted joints may be skipped, present ones may not."""
    tree = hanim.parents()
    present = {p.name for p in humanoid.of_role("Joint")}
    for part in humanoid.of_role("Joint"):
        segment = _segment_around(part)
        if segment is not None:
            yield Diagnostic(
                "H132",
                f"Joint {part.label} is inside Segment {segment.label}",
                where(part.node),
                hint="a Joint is a child of another Joint, never of a Segment; "
                "make it a sibling of the Segment",
            )
        if part.name not in tree:
            continue
        above = _standard_joint_above(part)
        expected = next((a for a in _chain(part.name)[1:] if a in present), None)
        if above is None or above.name == expected:
            continue
        if is_hanim_ancestor(above.name, part.name, tree):
            why = f"but {expected!r}, nearer in H-Anim 1.1, is in the figure"
        else:
            why = (
                f"which is not one of its ancestors in H-Anim 1.1 ({' < '.join(_chain(part.name))})"
            )
        yield Diagnostic(
            "H130",
            f"Joint {part.name!r} sits below {above.name!r}, {why}",
            where(part.node),
            hint=f"move it under {expected or 'humanoidBody'!r}",
        )


def _standard_joint_above(part: Part) -> Part | None:
    above = part.parent_joint
    while above is not None and above.name not in hanim.joints():
        above = above.parent_joint
    return above


def _chain(name: str) -> list[str]:
    out = [name]
    while hanim.parents().get(out[-1]):
        out.append(hanim.parents()[out[-1]])
    return out


def check_direct(humanoid: Humanoid) -> Iterator[Diagnostic]:
    """A Joint is a child of its Joint (HumanoidRoot of humanoidBody), and a Segment of
    its Joint, with no other node between (rules 2 and 3)."""
    for part in humanoid.parts:
        if part.role not in ("Joint", "Segment") or part.holder is None:
            continue
        above = part.parent_joint
        place = f"Joint {above.label}" if above else humanoid.body_field or "the humanoid"
        yield Diagnostic(
            "H137",
            f"{part.role} {part.label} is in a {part.holder.type} in {place}, not directly in it",
            where(part.node),
            hint=f"H-Anim 1.1 puts a {part.role} directly in "
            + (
                ("its parent Joint's children" if part.role == "Joint" else "its Joint's children")
                if above
                else "humanoidBody"
            )
            + f"; tools that walk the joint tree do not look inside the {part.holder.type}",
        )


def check_placement(humanoid: Humanoid) -> Iterator[Diagnostic]:
    owners = hanim.segments()
    for part in humanoid.parts:
        holder = part.parent_joint
        if part.role == "Segment" and part.name in owners:
            owner = owners[part.name]
            if holder is not None and _misnamed(holder, owner):
                continue  # the Joint's own name is what is wrong, and is said (H121/H123)
            if holder is None or holder.name != owner:
                at = f"under {holder.label}" if holder else "outside every Joint"
                yield Diagnostic(
                    "H133",
                    f"Segment {part.name!r} is {at}; it belongs to Joint {owner!r}",
                    where(part.node),
                    hint=f"move it into the children of Joint {owner!r}",
                )
        elif part.role == "Site" and (part.parent is None or part.parent.role != "Segment"):
            yield Diagnostic(
                "H134",
                f"Site {part.label} is not inside a Segment",
                where(part.node),
                hint="H-Anim 1.1 Sites are children of the Segment they mark",
            )
        elif part.role == "Displacer" and not (
            part.parent is not None and part.parent.role == "Segment" and part.via == "displacers"
        ):
            yield Diagnostic(
                "H135",
                f"Displacer {part.label} is not in a Segment's displacers field",
                where(part.node),
                hint="put it in the displacers list of the Segment whose coord it moves",
            )


def _misnamed(joint: Part, standard: str) -> bool:
    """Whether ``joint`` has no name or a near miss of ``standard`` (reported as such)."""
    miss = near_miss(joint.name, "Joint")
    return not joint.name or (miss is not None and miss[0] == standard)


# the humanoid's lists ---------------------------------------------------------------------


def check_lists(humanoid: Humanoid) -> Iterator[Diagnostic]:
    for list_field, (role, code) in _LIST_CODES.items():
        yield from _list_agreement(humanoid, list_field, role, code)
    for node in humanoid.listed("viewpoints"):
        if node.type != "Viewpoint":
            yield Diagnostic(
                "H143",
                f"viewpoints lists a {node.type}, not a Viewpoint",
                where(node),
                hint="viewpoints holds the humanoid's Viewpoint nodes only",
            )


def _list_agreement(
    humanoid: Humanoid, list_field: str, role: str, code: str
) -> Iterator[Diagnostic]:
    listed = humanoid.listed(list_field)
    in_tree = humanoid.of_role(role)
    ids = {id(n) for n in listed}
    tree_ids = {id(p.node) for p in in_tree}
    missing = [p for p in in_tree if id(p.node) not in ids]
    if not listed and in_tree:
        yield Diagnostic(
            code,
            f"{humanoid_label(humanoid)}: {list_field} is empty but the tree has "
            f"{len(in_tree)} {role}s",
            where(humanoid.node),
            hint=f"list every {role} in {list_field} [ USE ... ]; players find them there",
        )
    else:  # an empty list of a figure without such parts is complete (rule 7)
        for part in missing:
            yield Diagnostic(
                code,
                f"{role} {part.label} is in the tree but not in {list_field}",
                where(part.node),
                hint=(
                    f"add USE {part.node.name} to {list_field}"
                    if part.node.name
                    else f"give it a DEF name and add a USE of it to {list_field}"
                ),
            )
    for node in listed:
        if id(node) not in tree_ids:
            yield Diagnostic(
                "H143",
                f"{list_field} lists {node.name or node.type}, which is not a {role} of this "
                "humanoid's tree",
                where(node),
                hint=f"{list_field} should USE exactly the {role}s under humanoidBody",
            )
    for key, count in Counter(id(n) for n in listed).items():
        if count > 1:
            node = next(n for n in listed if id(n) == key)
            yield Diagnostic(
                "H145",
                f"{list_field} lists {node.name or node.type} {count} times",
                where(node),
                hint="list each node once",
            )


# DEF names --------------------------------------------------------------------------------


def check_def_names(humanoid: Humanoid) -> Iterator[Diagnostic]:
    prefix = _def_prefix(humanoid)
    for part in humanoid.parts:
        if part.role == "Displacer" or not part.name or not part.node.name:
            continue
        if part.role in _NAME_CODES and near_miss(part.name, part.role) is not None:
            continue  # its name is a near miss (H121...): the DEF name may be the right one
        if part.node.name != prefix + part.name:
            yield Diagnostic(
                "H150",
                f"DEF {part.node.name} does not match its name {part.name!r} "
                f"(convention: DEF {prefix}{part.name})",
                where(part.node),
                hint=f"rename it DEF {prefix}{part.name} (and its USEs)",
            )


def _def_prefix(humanoid: Humanoid) -> str:
    for part in humanoid.of_role("Joint"):
        if part.name == hanim.ROOT and part.node.name and part.node.name.endswith(hanim.ROOT):
            return part.node.name[: -len(hanim.ROOT)]
    return PREFIX


RULES: tuple[Rule, ...] = (
    check_version,
    check_info,
    check_root,
    check_names,
    check_duplicates,
    check_hierarchy,
    check_direct,
    check_placement,
    check_lists,
    check_def_names,
    check_geometry,
    check_values,
)
