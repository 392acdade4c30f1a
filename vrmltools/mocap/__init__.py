"""Motion capture input: BVH reading, Euler/quaternion kinematics, H-Anim 1.1 mapping."""

DEFAULT_FPS = 30.0  # the paper streams full frames at 30 frames/s
