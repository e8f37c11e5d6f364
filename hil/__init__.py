"""Hardware in the loop, without the hardware: an emulated robot on a python-can bus.

``emulator``: 12 emulated MIT servos with joint dynamics, the robot's hidden
mounting and fault injection. ``operator``: the emulated calibration operator.
"""
