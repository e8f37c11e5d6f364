"""The report's lift-off rule livelocks on the physics under a small perturbation; the pair
rule does not (SPEC §5), and the runtime's livelock watch ends such a run safely."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firmware_tools.model.gait import load_gait
from firmware_tools.model.phases import REPORT_GROUPS, Phases
from firmware_tools.runtime.supervisor import LivelockWatch, SafetyFault

GROUP = Phases(REPORT_GROUPS, (0, 0)).group_of  # the report's diagonal groups

DATA = Path(__file__).parent / "data"

pytest.importorskip("mujoco")


def repeated_lift_offs(events) -> int:
    """Lift-offs of a leg with no lift-off of the other group since its own previous one:
    a group held down while the other trots alone."""
    since = {leg: None for leg in range(4)}  # other group's lift-offs since this leg's last
    count = 0
    for _, e in events:
        if e.kind != "lift-off":
            continue
        if since[e.leg] == 0:
            count += 1
        since[e.leg] = 0
        for leg in range(4):
            if GROUP[leg] != GROUP[e.leg] and since[leg] is not None:
                since[leg] += 1
    return count


def test_report_rule_livelocks_and_pair_rule_does_not():
    """On the physical servo (XL430 class) the livelock needs a gait that lets a group's two
    legs drift apart: the stage-0 sprint (the former shipped sprint's waypoints, searched
    on the grounded fitness for v_m 3; a copy in tests/data) with its CoG 1 cm left, one of
    issue 13's perturbations. The report's rule lifts one group again and again while the
    other is held down and dragged; the pair rule never does, and walks faster.

    As when issue 13 found the livelock: without the stance feed-forward
    (``actuator.stance_feedforward: 0``) and at the former reach tolerance (0.03 rad).
    The feed-forward keeps the loaded legs on their waypoints, and the tolerance of 0.05
    lets a drooping leg move on: with either, this perturbation no longer parts the
    group's legs enough to show it."""
    from firmware_tools.physics.check import physics_run
    from firmware_tools.physics.perturb import Perturbation
    from tests.conftest import robot_with

    robot = robot_with(actuator={"stance_feedforward": 0.0})
    assert robot.actuator.stance_feedforward == 0.0
    gait = load_gait(DATA / "livelock-sprint.yaml", robot)
    left = Perturbation("CoG 1 cm left", cog=(0.0, 0.01, 0.0))
    report, rs = physics_run(gait.with_waypoints(gait.waypoints, sync="report"), robot,
                             cycles=20, perturbation=left, reach_tol=0.03)
    pair, ps = physics_run(gait.with_waypoints(gait.waypoints, sync="pair"), robot, cycles=20,
                           perturbation=left, reach_tol=0.03)
    # the report's rule: a group lifts off again with no lift-off of the other in between
    assert repeated_lift_offs(rs.events) >= 3, rs.events[:20]
    # the pair rule: every group lift-off follows one of the other group, no livelock
    assert repeated_lift_offs(ps.events) == 0
    assert "livelock" not in (ps.stop or "") and not pair.fell and pair.cycles == 20
    assert pair.ratio > report.ratio + 0.05, (pair.ratio, report.ratio)  # the drag costs


def test_repeated_lift_off_count_is_per_group_alternation():
    from firmware_tools.model.engine import EngineEvent

    def lift(leg):
        return (0, EngineEvent("lift-off", leg, 0))

    # pair lift-offs alternating A (0, 3) and B (1, 2): none repeated
    assert repeated_lift_offs([lift(0), lift(3), lift(1), lift(2), lift(3), lift(0)]) == 0
    # FL lifts twice while B never lifted in between: one
    assert repeated_lift_offs([lift(0), lift(1), lift(0), lift(0)]) == 1


def test_livelock_watch_counts_ticks_of_a_grounded_ready_group():
    watch = LivelockWatch(stance_ticks=10, factor=3.0)  # limit: 30 ticks
    down = np.array([True, False, False, True])  # A down, B swinging
    ready = np.ones(4, bool)
    for _ in range(30):
        watch.tick(down, ready, 200.0)
    with pytest.raises(SafetyFault,
                       match=r"livelock: group A \(FL, RR\) held grounded for 0.15 s"):
        watch.tick(down, ready, 200.0)
    watch = LivelockWatch(stance_ticks=10)
    for i in range(100):  # groups alternate every 20 ticks: never a fault
        a = (i // 20) % 2 == 0
        watch.tick(np.array([a, not a, not a, a]), ready, 200.0)
    # a grounded group whose leg waits for its own servos (a stuck joint) is not held by the
    # other group: the reach timeout judges it, the watch does not count it
    watch = LivelockWatch(stance_ticks=10)
    for _ in range(100):
        watch.tick(down, np.array([True, True, True, False]), 200.0)
    assert watch.held_for.tolist() == [0, 0]
    # a stuck joint in the other group (B's FR waits for its servos) holds A down: paused,
    # for the reach timeout to name the joint
    watch = LivelockWatch(stance_ticks=10)
    for _ in range(100):
        watch.tick(down, ready, 200.0, waiting=np.array([False, True, False, False]))
    assert watch.held_for.tolist() == [0, 0]
