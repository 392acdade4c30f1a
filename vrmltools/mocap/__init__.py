"""Motion capture input: BVH reading, Euler/quaternion kinematics, H-Anim 1.1 mapping."""
