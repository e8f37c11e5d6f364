"""The events a gait is made for: one registry row each (name, units, travel rule, symmetry,
default start gait and optimiser).

Everything that depends on the event reads it from here, so a new event is one row
(and, if its travel rule is new, one branch of :func:`~firmware_tools.model.fitness.stance_travel`).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Travel rules understood by the (compiled) fitness: the foot's x, or its yaw about O.
TRAVEL_X, TRAVEL_YAW = 0, 1


@dataclass(frozen=True)
class EventSpec:
    name: str
    travel: int  # TRAVEL_X (a sprint's metres) or TRAVEL_YAW (a rotation's radians)
    speed_unit: str  # of the score and speeds
    travel_unit: str  # of a cycle's travel
    travel_name: str  # what a run's travel is called in reports
    symmetry: str  # the symmetry a --symmetric search keeps (optimise.base)
    start_gait: str  # the packaged gait an optimisation starts from by default
    default_optimiser: str  # the better one at 10,000 evaluations (bench_optimisers)
    trot_stride: float  # m: the starting trot's stance stroke (`trot`'s default)

    @property
    def rotation(self) -> bool:
        return self.travel == TRAVEL_YAW


EVENTS: dict[str, EventSpec] = {
    # The sprint trot's stroke is 18 mm: at v_m 3 a 20 mm stroke in 4 moves lets the stance
    # feet slip 3.8 mm (over slip_tol) while a group waits for its pair; 18 mm, 0.24 mm.
    "sprint": EventSpec("sprint", TRAVEL_X, "m/s", "m", "distance", "mirror", "trot-sprint",
                        "cmaes", 0.018),
    "rotation": EventSpec("rotation", TRAVEL_YAW, "rad/s", "rad", "angle", "turn",
                          "trot-rotation", "cmaes", 0.02),
}
EVENT_NAMES: tuple[str, ...] = tuple(EVENTS)


def event_spec(name: str) -> EventSpec:
    """The registry row of ``name``; ValueError naming the known events otherwise."""
    try:
        return EVENTS[name]
    except KeyError:
        raise ValueError(f"unknown event {name!r} (expected one of {', '.join(EVENTS)})") from None
