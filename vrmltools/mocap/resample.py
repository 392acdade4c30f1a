"""Resampling a mapped clip to another frame rate.

Where the source rate is a whole multiple ``k`` of the target (120 -> 30 fps: ``k = 4``) the
clip is decimated exactly: every ``k``-th frame, nothing interpolated.  The BVH ``Frame Time``
is a rounded number (``.0083333`` for 1/120 s), so ``k`` is accepted within 0.1%, and the
output frame time is then exactly ``1 / fps``.  Otherwise frames are sampled every
``1 / fps`` seconds from the first, rotations by spherical linear interpolation (slerp) of the
sign-continuous quaternions, the root translation linearly.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vrmltools.mocap.kinematics import quaternion_continuous, quaternion_normalize
from vrmltools.mocap.skeletons import HanimSkeleton

DECIMATION_TOLERANCE = 1e-3  # relative: how far source/target may be from a whole number


MAX_CLIP_FRAMES = 100_000  # frames written per clip: 55 min at 30 frames/s, ~1 GB to make


class FrameRateError(ValueError):
    """The frame rate asked for cannot be made (not above 0, or too many frames)."""


class ClipLengthError(FrameRateError):
    """The clip at that frame rate has more than :data:`MAX_CLIP_FRAMES` frames."""


def decimation_step(frame_time: float, fps: float) -> int | None:
    """``k`` when the source rate is ``k`` times ``fps`` (within the tolerance), else None."""
    ratio = 1.0 / (frame_time * fps)
    step = round(ratio)
    if step >= 1 and abs(ratio - step) <= DECIMATION_TOLERANCE * step:
        return step
    return None


def resample(skeleton: HanimSkeleton, fps: float) -> HanimSkeleton:
    """The clip at ``fps`` frames per second (see the module notes)."""
    if not fps > 0:
        raise FrameRateError(f"the frame rate must be positive, not {fps}")
    seconds = skeleton.n_frames * skeleton.frame_time
    if seconds * fps > MAX_CLIP_FRAMES:  # a bound on memory and on the world written
        raise ClipLengthError(
            f"{fps:g} frames/s makes {seconds * fps:.3g} frames of a {seconds:g} s clip "
            f"({skeleton.n_frames} frames of {skeleton.frame_time:g} s; at most "
            f"{MAX_CLIP_FRAMES:,})"
        )
    step = decimation_step(skeleton.frame_time, fps)
    if step is not None:
        return replace(
            skeleton,
            rotations=skeleton.rotations[::step],
            translation=skeleton.translation[::step],
            frame_time=1.0 / fps,
        )
    positions = np.arange(0.0, skeleton.n_frames - 1 + 1e-9, 1.0 / (fps * skeleton.frame_time))
    low = np.minimum(np.floor(positions).astype(np.intp), max(skeleton.n_frames - 2, 0))
    high = np.minimum(low + 1, skeleton.n_frames - 1)
    weight = (positions - low)[:, None]
    translation = (1 - weight) * skeleton.translation[low] + weight * skeleton.translation[high]
    rotations = slerp(skeleton.rotations[low], skeleton.rotations[high], weight[:, :, None])
    return replace(
        skeleton,
        rotations=quaternion_continuous(rotations),
        translation=translation,
        frame_time=1.0 / fps,
    )


def slerp(a: np.ndarray, b: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Spherical interpolation from unit quaternions ``a`` to ``b`` (..., 4), the short way."""
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    angle = np.arccos(dot)
    sin = np.sin(angle)
    close = sin < 1e-9  # nearly equal: linear interpolation is exact enough
    safe = np.where(close, 1.0, sin)
    wa = np.where(close, 1 - weight, np.sin((1 - weight) * angle) / safe)
    wb = np.where(close, weight, np.sin(weight * angle) / safe)
    return quaternion_normalize(wa * a + wb * b)
