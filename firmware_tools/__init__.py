"""firmware_tools: gait optimisation, calibration, CAN runtime and logging for a 12-servo quadruped.

Arrays are shaped ``(..., leg, joint)`` in the fixed leg order ``FL, FR, RL, RR``;
units are SI (metres, radians, seconds, kilograms) everywhere.
"""

__version__ = "0.1.0"

LEGS: tuple[str, ...] = ("FL", "FR", "RL", "RR")
JOINTS: tuple[str, ...] = ("q1", "q2", "q3")

__all__ = ["JOINTS", "LEGS", "__version__"]
