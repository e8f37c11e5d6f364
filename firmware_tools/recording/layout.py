"""The viewer layouts every recording carries (rerun blueprints).

Without one, rerun's heuristic gives 9-10 tiles arranged differently on each load, one
series per tile, with titles cut short. A run, a simulation or a physics check opens
as: the robot in 3D in the world frame (the body's pose and path, legs, feet, CG,
support; on the physics also MuJoCo's contacts and their normal forces) beside one
plot per leg holding the setpoints and feedback of its three joints together, the
events table, and the stability distance (and on the physics the joint torques); an
optimisation as one plot of best-so-far, the 5 best and the mean. The time panel opens
on the ``time`` timeline, which holds the whole run (start-pose move and stop too).
"""

from __future__ import annotations

from typing import Any

from firmware_tools import LEGS

ROBOT_VIEW = "robot in the world: body pose and path, feet, CG, support"
PHYSICS_ROBOT_VIEW = ROBOT_VIEW + ", MuJoCo contacts and normal forces"
TORQUE_VIEW = "joint torques, MuJoCo (N·m)"


def leg_view_name(leg: str, with_feedback: bool = True) -> str:
    """The title of a leg's joint plot (what the viewer and the browser check show)."""
    what = "setpoint and feedback" if with_feedback else "setpoint"
    return f"{leg} joints: q1 q2 q3 {what} (rad)"


def run_blueprint(with_feedback: bool = True, physics: bool = False) -> Any:
    """The layout of a run, a simulation (``with_feedback=False``) or a physics check
    (``physics=True``: the contacts in the 3D view, a joint torque plot)."""
    import rerun.blueprint as rrb

    legs = [rrb.TimeSeriesView(origin=f"/joints/{leg}", name=leg_view_name(leg, with_feedback))
            for leg in LEGS]
    robot = rrb.Spatial3DView(origin="/", contents=["/robot/**", "/world/**"],
                              name=PHYSICS_ROBOT_VIEW if physics else ROBOT_VIEW)
    below = [rrb.TextLogView(origin="/events", name="events"),
             rrb.TimeSeriesView(origin="/stability", name="stability distance (m)")]
    shares = [3, 2, 1]
    if physics:
        below.append(rrb.TimeSeriesView(origin="/torques", name=TORQUE_VIEW))
        shares = [3, 2, 1, 1]
    left = rrb.Vertical(robot, *below, row_shares=shares)
    return rrb.Blueprint(rrb.Horizontal(left, rrb.Vertical(*legs), column_shares=[3, 2]),
                         rrb.TimePanel(state="collapsed", timeline="time"),
                         collapse_panels=True)


def optimiser_blueprint() -> Any:
    """The layout of an optimisation: best so far, the 5 best and the mean per generation."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.TimeSeriesView(origin="/optimiser",
                                            name="score per generation: best so far, best 5, "
                                            "mean"), collapse_panels=True)


def view_names(blueprint: Any) -> list[str]:
    """The names of a blueprint's views, depth first (what a viewer shows as titles)."""
    out: list[str] = []

    def walk(part: Any) -> None:
        name = getattr(part, "name", None)
        if name is not None and type(part).__name__.endswith("View"):
            out.append(str(name))
        for child in getattr(part, "contents", []) or []:
            if not isinstance(child, str) and hasattr(child, "__dict__"):
                walk(child)

    walk(blueprint.root_container)
    return out
