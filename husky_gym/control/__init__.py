"""Controllers acting on the thrusters, batched over robots: the roll PID, Stabilize, the
linearised and thrust MPC and the explicit reference governor. Imports neither mujoco nor
gymnasium."""
