"""Numpy-only gait generation: Bezier curves, gait tables, the scheduler and leg kinematics.

Nothing in this package imports mujoco or gymnasium.
"""
