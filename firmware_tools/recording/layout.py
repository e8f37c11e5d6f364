"""The viewer layouts every recording carries (rerun blueprints).

Without one, rerun's heuristic gives 9-10 tiles arranged differently on each load, one
series per tile, with titles cut short. A run, a simulation or a physics check opens
as: the robot in 3D in the world frame (the body's pose and path, legs, feet, CG,
support; on the physics also MuJoCo's contacts and their normal forces) beside one
plot per leg holding the setpoints and feedback of its three joints together, the
events table, and the stability distance (and on the physics the CG's distance to the
loaded feet's support beside it, the joint torques, and the loaded feet with each foot's
normal force: where the robot flies); beside the 3D view the support from above (the
feet, the CG and the grounded feet's support; on the physics also the loaded feet's
outline and the CG on the floor, green inside, red outside), and above the leg plots
which group is in the air and the grounded feet; an
optimisation as one plot of best-so-far, the 5 best and the mean. The time panel opens
on the ``time`` timeline, which holds the whole run (start-pose move and stop too),
at its end (the plots whole; scrub back from there).
"""

from __future__ import annotations

from typing import Any

from firmware_tools import LEGS

ROBOT_VIEW = "robot in the world: body pose and path, feet, CG, support"
PHYSICS_ROBOT_VIEW = ROBOT_VIEW + ", MuJoCo contacts and normal forces"
TORQUE_VIEW = "joint torques, MuJoCo (N·m)"
CONTACT_VIEW = "MuJoCo: feet loaded (count, 1/0 per foot), floor normal force per foot (N)"
SUPPORT_VIEW = "support from above: feet, CG, grounded feet's support"
PHYSICS_SUPPORT_VIEW = SUPPORT_VIEW + "; MuJoCo's loaded feet and CG on the floor " \
    "(green inside, red outside by more than d_zs)"
GAIT_VIEW = "gait: group in the air (0 = A, 1 = B, ...; -1 none), grounded feet (1/0)"


def leg_view_name(leg: str, with_feedback: bool = True) -> str:
    """The title of a leg's joint plot (what the viewer and the browser check show)."""
    what = "setpoint and feedback" if with_feedback else "setpoint"
    return f"{leg} joints: q1 q2 q3 {what} (rad)"


def run_blueprint(with_feedback: bool = True, physics: bool = False) -> Any:
    """The layout of a run, a simulation (``with_feedback=False``) or a physics check
    (``physics=True``: the contacts in the 3D view, a joint torque plot)."""
    import rerun.blueprint as rrb
    import rerun.blueprint.encodings as rrbe

    legend = rrb.PlotLegend(corner="RightTop")
    legs = [rrb.TimeSeriesView(origin=f"/joints/{leg}", name=leg_view_name(leg, with_feedback),
                               plot_legend=legend) for leg in LEGS]
    # The floor as the view's own grid (10 cm), the camera behind and left of the start,
    # following the body as it travels.
    robot = rrb.Spatial3DView(
        origin="/", contents=["/robot/**", "/world/**"],
        name=PHYSICS_ROBOT_VIEW if physics else ROBOT_VIEW,
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.1),
        eye_controls=rrb.EyeControls3D(position=(-0.4, -0.55, 0.32), look_target=(0.0, 0.0, 0.08),
                                       eye_up=(0.0, 0.0, 1.0), tracking_entity="/robot"))
    # The support seen from straight above (a hair behind, so the orbit keeps x up the
    # screen), following the body: the model's feet, CG and support; MuJoCo's on the floor.
    support = rrb.Spatial3DView(
        origin="/", contents=["/robot/feet/**", "/robot/cg", "/robot/support",
                              "/world/support/**"],
        name=PHYSICS_SUPPORT_VIEW if physics else SUPPORT_VIEW,
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.05),
        eye_controls=rrb.EyeControls3D(position=(-0.02, 0.0, 0.75), look_target=(0.0, 0.0, 0.0),
                                       eye_up=(0.0, 0.0, 1.0), tracking_entity="/robot"))
    gait = rrb.TimeSeriesView(origin="/gait", name=GAIT_VIEW, plot_legend=legend)
    events = rrb.TextLogView(origin="/events", name="events", columns=rrb.TextLogColumns(
        timeline_columns=[rrbe.TimelineColumn("time")],
        text_log_columns=[rrbe.TextLogColumn("entitypath", visible=False),
                          rrbe.TextLogColumn("loglevel"), rrbe.TextLogColumn("body")]))
    below = [events,
             rrb.TimeSeriesView(origin="/stability", name="stability distance (m)")]
    shares = [3, 2, 1]
    if physics:
        below.append(rrb.TimeSeriesView(origin="/torques", name=TORQUE_VIEW, plot_legend=legend))
        below.append(rrb.TimeSeriesView(origin="/contact", name=CONTACT_VIEW,
                                        plot_legend=legend))
        shares = [3, 2, 1, 1, 1]
    left = rrb.Vertical(rrb.Horizontal(robot, support, column_shares=[3, 2]), *below,
                        row_shares=shares)
    return rrb.Blueprint(rrb.Horizontal(left, rrb.Vertical(gait, *legs), column_shares=[3, 2]),
                         rrb.TimePanel(state="collapsed", timeline="time", play_state="following"),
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
