"""Reduced-order dynamics, thruster allocation, friction-cone metrics, servo power and the
support's geometry: numpy, with numba-compiled kernels (``husky_gym.compiled``) whose readable
forms are in ``dynamics.reference``. Imports neither mujoco nor gymnasium."""
