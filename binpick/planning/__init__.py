"""Grasps to timed motion: the arm's kinematic chain and IK (kinematics.py), ruckig trajectories (motion.py)."""
