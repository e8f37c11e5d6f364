"""The physics check: gait tables played on a MuJoCo model of the robot.

``model`` builds the MJCF from the robot description; ``bus`` is a ServoBus that
steps MuJoCo instead of talking CAN, so the very runtime that drives the robot
drives the physics; ``check`` runs a gait and reports what really happened.
"""
