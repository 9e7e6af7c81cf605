"""Numpy-only controllers acting on the thrusters (roll PID and, later, the linearised MPC)."""
