"""Physical constants shared by the models (SI units)."""

GRAVITY_M_S2 = 9.81
"""Standard gravity used throughout the models and the simulator (m/s²)."""
