"""Rotations and forward kinematics for BVH skeletons, vectorised over frames.

Conventions (every function here):

* Rotation matrices are right-handed and *active*, acting on column vectors:
  ``Rx(a) = [[1, 0, 0], [0, cos a, -sin a], [0, sin a, cos a]]``, so ``Rz(90°) @ (1, 0, 0)
  = (0, 1, 0)``.
* **BVH Euler angles** are degrees, one per rotation channel, in the joint's own channel
  order.  Channels listed left to right as ``A1 A2 A3`` give ``R = R_A1(a1) @ R_A2(a2) @
  R_A3(a3)``: for ``Zrotation Yrotation Xrotation`` the matrix is ``Rz @ Ry @ Rx``, i.e. a
  vector of the joint's frame turns about X first, then Y, then Z of the parent frame
  (extrinsic X-Y-Z, or intrinsic Z-Y'-X'').  A joint's frame maps into its parent's as
  ``v_parent = offset + translation + R @ v_joint``.  This is the convention of the
  Biovision format description (Meredith & Maddock 2001, "the rotation channels are applied
  in the order they appear") and of the CMU files: with the reverse product the walking
  clips' feet sink and rise through the floor (see ``tests/test_bvh_kinematics.py``).
* **Quaternions** are arrays ``(..., 4)`` = ``(w, x, y, z)``, scalar first, unit length;
  ``q`` and ``-q`` are the same rotation and ``q1 ⊗ q2`` means "q2, then q1" like ``R1 @ R2``.
* **Axis-angle** is VRML97's SFRotation (ISO/IEC 14772-1, 5.8): ``(x, y, z, angle)`` with a
  unit axis and the angle in radians, counter-clockwise (right hand) about the axis.  The
  angle is reduced to ``[0, π]``; a rotation by less than ~1e-12 rad is ``0 0 1 0``, the
  SFRotation default, so the axis does not jitter for still joints.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from vrmltools.mocap.bvh import Bvh

AXES = {"X": 0, "Y": 1, "Z": 2}
IDENTITY_QUATERNION = np.array([1.0, 0.0, 0.0, 0.0])
DEFAULT_AXIS = np.array([0.0, 0.0, 1.0])
_ZERO_ANGLE = 1e-12  # below this sin(angle/2) the axis is DEFAULT_AXIS
Components = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # w, x, y, z or the like


# --- Euler angles ------------------------------------------------------------------------


def axis_matrices(axis: str, degrees: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) about the X, Y or Z axis by angles in degrees."""
    radians = np.radians(np.asarray(degrees, dtype=np.float64))
    c, s = np.cos(radians), np.sin(radians)
    i = AXES[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    out = np.zeros((*radians.shape, 3, 3))
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    return out


def euler_to_matrix(degrees: np.ndarray, order: str) -> np.ndarray:
    """``R = R_order[0] @ R_order[1] @ ...`` for angles (n, len(order)) in degrees."""
    degrees = np.asarray(degrees, dtype=np.float64)
    out = np.broadcast_to(np.eye(3), (*degrees.shape[:-1], 3, 3)).copy()
    for k, axis in enumerate(order):
        out = out @ axis_matrices(axis, degrees[..., k])
    return out


def axis_quaternions(axis: str, degrees: np.ndarray) -> np.ndarray:
    """Quaternions (n, 4) of rotations about the X, Y or Z axis by angles in degrees."""
    half = np.radians(np.asarray(degrees, dtype=np.float64)) / 2
    out = np.zeros((*half.shape, 4))
    out[..., 0] = np.cos(half)
    out[..., 1 + AXES[axis]] = np.sin(half)
    return out


def euler_to_quaternion(degrees: np.ndarray, order: str) -> np.ndarray:
    """``q = q_order[0] ⊗ q_order[1] ⊗ ...``: the quaternion of :func:`euler_to_matrix`."""
    degrees = np.asarray(degrees, dtype=np.float64)
    out = np.broadcast_to(IDENTITY_QUATERNION, (*degrees.shape[:-1], 4)).copy()
    for k, axis in enumerate(order):
        out = quaternion_multiply(out, axis_quaternions(axis, degrees[..., k]))
    return out


# --- quaternions -------------------------------------------------------------------------


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product ``a ⊗ b`` (rotate by b, then by a), broadcasting over leading axes."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quaternion_conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse of a unit quaternion."""
    return np.asarray(q, dtype=np.float64) * np.array([1.0, -1.0, -1.0, -1.0])


def quaternion_normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quaternion_continuous(q: np.ndarray) -> np.ndarray:
    """Signs flipped along axis 0 (time) so consecutive quaternions have a dot product >= 0."""
    q = np.array(q, dtype=np.float64)
    dots = np.einsum("...i,...i->...", q[1:], q[:-1])
    flips = np.cumsum(dots < 0, axis=0) % 2 == 1
    q[1:][flips] *= -1
    return q


def quaternion_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (..., 3) rotated by unit quaternions ``q`` (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    rows = matrix_entries(*np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0))
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def matrix_entries(
    w: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray
) -> list[list[np.ndarray]]:
    """The rotation matrix entries, row by row, of unit quaternions given a component each
    (any shape): for callers that keep components first."""
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]


def quaternion_to_axis_angle(q: np.ndarray) -> np.ndarray:
    """VRML SFRotation ``(x, y, z, angle)`` (..., 4) of quaternions; see the module notes."""
    parts = axis_angle_parts(*np.moveaxis(quaternion_normalize(q), -1, 0))
    return np.stack(parts, axis=-1)


def axis_angle_parts(w: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> Components:
    """:func:`quaternion_to_axis_angle`'s ``x, y, z, angle`` of quaternions given a
    component each: the sign that makes ``w > 0`` (the angle in [0, π]; for a half turn,
    ``w == 0``, the first non-zero axis component positive), and below ``_ZERO_ANGLE``
    of ``sin(angle / 2)`` :data:`DEFAULT_AXIS` and no angle.  The quaternions need not be
    unit (the axis and angle do not change with the length; the threshold is taken of it)."""
    first = np.where(x != 0, x, np.where(y != 0, y, z))  # for w == 0
    flip = np.where((w < 0) | ((w == 0) & (first < 0)), -1.0, 1.0)
    sin_half = np.sqrt(x * x + y * y + z * z)
    still = sin_half < _ZERO_ANGLE * np.sqrt(w * w + sin_half * sin_half)
    divisor = np.where(still, 1.0, sin_half) * flip
    return (
        np.where(still, DEFAULT_AXIS[0], x / divisor),
        np.where(still, DEFAULT_AXIS[1], y / divisor),
        np.where(still, DEFAULT_AXIS[2], z / divisor),
        np.where(still, 0.0, 2.0 * np.arctan2(sin_half, np.abs(w))),
    )


def axis_angle_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Quaternions of VRML SFRotations ``(x, y, z, angle)``; the axis need not be unit."""
    rotation = np.asarray(rotation, dtype=np.float64)
    axis = rotation[..., :3]
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("an SFRotation axis must not be 0 0 0")
    half = rotation[..., 3:] / 2
    return np.concatenate([np.cos(half), np.sin(half) * axis / norm], axis=-1)


# --- forward kinematics ------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Pose:
    """World-space pose of every joint for a run of frames, in the file's length unit.

    ``positions`` (n, J, 3) are the joint centres, ``rotations`` (n, J, 3, 3) each joint's
    frame in world axes, ``end_sites`` (n, J, 3) the End Site of each joint (NaN for joints
    without one).
    """

    positions: np.ndarray
    rotations: np.ndarray
    end_sites: np.ndarray


def local_rotations(bvh: Bvh, frames: np.ndarray | slice = slice(None)) -> np.ndarray:
    """Each joint's rotation in its parent's frame, (n, J, 3, 3), from its Euler channels."""
    data = bvh.frames[frames]
    out = np.empty((data.shape[0], len(bvh.joints), 3, 3))
    for j, joint in enumerate(bvh.joints):
        out[:, j] = euler_to_matrix(data[:, bvh.rotation_columns(j)], joint.rotation_order)
    return out


def local_translations(bvh: Bvh, frames: np.ndarray | slice = slice(None)) -> np.ndarray:
    """``OFFSET + position channels`` of each joint in its parent's frame, (n, J, 3)."""
    sub = replace(bvh, frames=bvh.frames[frames])
    out = np.empty((sub.n_frames, len(bvh.joints), 3))
    for j, joint in enumerate(bvh.joints):
        out[:, j] = joint.offset + sub.translations(j)
    return out


def forward_kinematics(bvh: Bvh, frames: np.ndarray | slice = slice(None)) -> Pose:
    """World poses of the selected frames: ``p_j = p_parent + G_parent @ t_j``, ``G_j =
    G_parent @ R_j`` with ``t_j`` from :func:`local_translations` and ``R_j`` from
    :func:`local_rotations` (the root's parent is the world)."""
    rotations = local_rotations(bvh, frames)
    translations = local_translations(bvh, frames)
    world_r = np.empty_like(rotations)
    world_p = np.empty_like(translations)
    for j, joint in enumerate(bvh.joints):
        if joint.parent < 0:
            world_r[:, j], world_p[:, j] = rotations[:, j], translations[:, j]
            continue
        parent_r = world_r[:, joint.parent]
        world_r[:, j] = parent_r @ rotations[:, j]
        world_p[:, j] = world_p[:, joint.parent] + _apply(parent_r, translations[:, j])
    return Pose(world_p, world_r, _end_sites(bvh, world_p, world_r))


def rest_positions(bvh: Bvh) -> np.ndarray:
    """Joint centres (J, 3) in the rest pose: every rotation and position channel zero."""
    out = np.zeros((len(bvh.joints), 3))
    for j, joint in enumerate(bvh.joints):
        out[j] = joint.offset + (out[joint.parent] if joint.parent >= 0 else 0.0)
    return out


def rest_end_sites(bvh: Bvh) -> np.ndarray:
    """End Site positions (J, 3) in the rest pose, NaN for joints without one."""
    rest = rest_positions(bvh)
    return np.array(
        [
            rest[j] + (np.nan if jt.end_site is None else jt.end_site)
            for j, jt in enumerate(bvh.joints)
        ]
    )


def _end_sites(bvh: Bvh, world_p: np.ndarray, world_r: np.ndarray) -> np.ndarray:
    out = np.full_like(world_p, np.nan)
    for j, joint in enumerate(bvh.joints):
        if joint.end_site is not None:
            out[:, j] = world_p[:, j] + _apply(world_r[:, j], joint.end_site)
    return out


def _apply(matrices: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """``matrices @ vectors`` for (n, 3, 3) and (n, 3) or (3,)."""
    return np.einsum("nij,nj->ni", matrices, np.broadcast_to(vectors, matrices.shape[:-1]))


def hanim_world_positions(
    parents: np.ndarray,
    centers: np.ndarray,
    rotations: np.ndarray,
    translation: np.ndarray,
    owners: np.ndarray,
    points: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """FK of nested H-Anim Joints, each a VRML Transform (ISO/IEC 14772-1, 6.52).

    Joint ``j`` maps its children by ``x -> R_j x + C_j - R_j C_j`` (rotation ``R_j`` about
    ``center`` ``C_j``); the root adds ``translation``.  ``parents`` (J,) must list parents
    first, ``centers`` (J, 3) are absolute rest positions, ``rotations`` (n, J, 4) local
    quaternions, ``translation`` (n, 3).  ``points`` (E, 3) are rest positions carried by the
    joints ``owners`` (E,).  Returns world centres (n, J, 3) and points (n, E, 3).
    """
    n, count = rotations.shape[:2]
    world_q = np.empty((n, count, 4))
    world_b = np.empty((n, count, 3))
    for j in range(count):
        q = rotations[:, j]
        local_b = centers[j] - quaternion_rotate(q, centers[j])
        if parents[j] < 0:
            world_q[:, j], world_b[:, j] = q, translation + local_b
            continue
        parent_q = world_q[:, parents[j]]
        world_q[:, j] = quaternion_multiply(parent_q, q)
        world_b[:, j] = world_b[:, parents[j]] + quaternion_rotate(parent_q, local_b)
    positions = quaternion_rotate(world_q, centers) + world_b
    owners = np.asarray(owners, dtype=np.intp)
    sites = quaternion_rotate(world_q[:, owners], points) + world_b[:, owners]
    return positions, sites
