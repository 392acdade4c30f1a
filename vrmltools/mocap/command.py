"""``vrmltools bvh IN.bvh -o OUT.wrl``: motion capture to an H-Anim 1.1 humanoid."""

from __future__ import annotations

import argparse

from vrmltools.cliutil import EXIT_OK, UsageError, check_output, emit, positive
from vrmltools.mocap import DEFAULT_FPS

# The converter is imported when the command runs: every vrmltools command builds this
# parser, and start-up time counts on small files.


def add_commands(sub: argparse._SubParsersAction) -> None:
    bvh = sub.add_parser(
        "bvh",
        help="convert a BVH motion-capture clip to an H-Anim 1.1 humanoid (VRML97)",
        description="Convert a BVH clip (CMU MotionBuilder, 3dsMax or Daz/Poser release, or "
        "any rig with --map and --scale) to an animated H-Anim 1.1 humanoid in metres, +Y up, "
        "facing +Z.",
    )
    bvh.add_argument("input", metavar="IN.bvh")
    bvh.add_argument("-o", "--output", required=True, metavar="OUT.wrl")
    bvh.add_argument(
        "--fps",
        type=positive,
        default=DEFAULT_FPS,
        help="output frame rate (default 30; an exact decimation where it divides the source)",
    )
    bvh.add_argument(
        "--scale", type=scale, metavar="S", help="metres per BVH unit (default: the family's)"
    )
    bvh.add_argument(
        "--map",
        metavar="FILE",
        help="joint table for other rigs: TAB-separated bvh_joint, hanim_joint[, note]",
    )
    bvh.add_argument(
        "--keep-lead-in", action="store_true", help="keep the reference / blend-in frames"
    )
    bvh.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    bvh.set_defaults(run=cmd_bvh)


MAX_SCALE = 1e6  # metres per BVH unit: past this every figure is a planet, and sums overflow


def scale(text: str) -> float:
    """An argparse type: metres per BVH unit, above 0 and at most :data:`MAX_SCALE`."""
    value = positive(text)
    if value > MAX_SCALE:
        raise argparse.ArgumentTypeError(f"{text} metres per unit is past {MAX_SCALE:g}")
    return value


def cmd_bvh(args: argparse.Namespace) -> int:
    from vrmltools.errors import BvhError, Location
    from vrmltools.io import write_text
    from vrmltools.mocap.bvh import read_bvh
    from vrmltools.mocap.convert import Options, convert_bvh, read_mapping
    from vrmltools.mocap.humanoid import channel_count
    from vrmltools.mocap.resample import MAX_CLIP_FRAMES, ClipLengthError, FrameRateError
    from vrmltools.writers.vrml97 import dump

    check_output(args.output, [args.input, *([args.map] if args.map else [])], args.force)
    clip = read_bvh(args.input)
    mapping = read_mapping(args.map) if args.map else None
    options = Options(args.fps, args.scale, mapping, args.keep_lead_in)
    try:
        result = convert_bvh(clip, options, filename=args.input)
    except ClipLengthError as long:
        if clip.duration * DEFAULT_FPS <= MAX_CLIP_FRAMES:  # --fps made it so
            raise UsageError(f"--fps: {long}") from None
        raise BvhError(
            f"the clip is too long to convert: {long}",
            Location(args.input),
            code="B109",
            hint="is its Frame Time right? (real clips take 1/120 to 1/24 s a frame)",
        ) from None
    except FrameRateError as mistake:
        raise UsageError(f"--fps: {mistake}") from None
    emit([*clip.diagnostics, *result.diagnostics])
    write_text(args.output, dump(result.scene))
    skeleton = result.skeleton
    print(
        f"{args.output}: {skeleton.family}, {len(skeleton.joints)} joints, "
        f"{channel_count(result.figure)} channels, {skeleton.n_frames} frames at "
        f"{1 / skeleton.frame_time:g} fps, {result.lead_in} lead-in frames dropped, "
        f"{result.height_m:.2f} m to the highest End Site"
    )
    return EXIT_OK
