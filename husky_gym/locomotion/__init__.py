"""Gait generation: Bezier curves, gait tables, the scheduler, leg kinematics and limits; numpy,
with numba-compiled kernels (``husky_gym.compiled``).

Nothing in this package imports mujoco or gymnasium.
"""
