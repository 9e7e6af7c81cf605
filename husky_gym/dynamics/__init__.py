"""numpy-only: reduced-order dynamics, thruster allocation, friction-cone metrics."""
