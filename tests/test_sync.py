"""SPEC §5 synchronisation on a small hand-built gait whose event times are worked out by hand.

Only q1 moves, so every foot stays at the same height (z does not depend on q1)
and the gait is valid throughout; each move lasts a known number of steps
because its size is (n - 0.5) motor steps (v_m·dt = 0.015 rad for the default robot).

RP = [T, T, F, F]: s0 = 0, s1 = 1; waypoint 1 -> 2 is the lift-off, 0 the touch-down.
Group A (FL, RR) moves 0->1: 2 steps, 1->2: 1, 2->3: 2, 3->0: 1.
Group B (FR, RL) moves 0->1: 2 steps, 1->2: 3, 2->3: 3, 3->0: 2.

By hand (n = step number, events of steps 1-2 and 4 of that step):
  n=1  A advances to 1 (dephased start: A at s0 starts its stance);
       B lifts off to 2 at once (B starts at s1 and A is all grounded).
  n=2  A reaches 1.
  n=3  A wants to lift off but B is not grounded: it waits (n = 3..8).
  n=4  B advances to 3.      n=7  B advances to 0.
  n=8  B reaches 0: touch-down (step 4 of the same step).
  n=9  A sees B grounded in the snapshot: lifts off to 2; B advances to 1.
  n=10 A advances to 3.  n=11: B wants to lift off, A not grounded: waits.
  n=12 A advances to 0 and touches down; every leg has 4 advances: cycle end.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from firmware_tools.model.engine import GaitEngine
from firmware_tools.model.gait import make_gait
from firmware_tools.model.robot import load_robot
from firmware_tools.sim.reference import simulate
from tests.conftest import GAITS

_DEFAULT = load_robot(GAITS / "robot.yaml")
STEP = _DEFAULT.v_m * _DEFAULT.dt  # one motor step of the default robot (0.015 rad)


def q1_path(durations: list[int]) -> list[float]:
    q = [0.0]
    signs = [1, 1, -1]
    for d, s in zip(durations[:3], signs, strict=True):
        q.append(q[-1] + s * (d - 0.5) * STEP)
    return q


def sync_gait(robot):
    a = q1_path([2, 1, 2, 1])  # 0, 1.5, 2, 0.5 steps -> back to 0 in 1 step
    b = q1_path([2, 3, 3, 2])  # 0, 1.5, 4, 1.5 steps -> back to 0 in 2 steps
    legs = []
    for path in (a, b, b, a):  # FL (A), FR (B), RL (B), RR (A)
        legs.append([[v, 0.3, 1.5] for v in path])
    return make_gait("sync", "sprint", [True, True, False, False], np.array(legs), robot)


def test_move_durations_are_as_designed():
    a = q1_path([2, 1, 2, 1])
    assert abs(a[3] - a[0]) <= STEP  # the closing move takes one step
    b = q1_path([2, 3, 3, 2])
    assert STEP < abs(b[3] - b[0]) <= 2 * STEP


def test_event_times_worked_out_by_hand(robot):
    gait = sync_gait(robot)
    log = []
    ev = simulate(gait, robot, on_step=lambda s: log.extend(
        (s.n, e.describe()) for e in s.events))
    expected = [
        (1, "FL advance -> waypoint 1"),
        (1, "FR lift-off -> waypoint 2"),
        (1, "RL lift-off -> waypoint 2"),
        (1, "RR advance -> waypoint 1"),
        (4, "FR advance -> waypoint 3"),
        (4, "RL advance -> waypoint 3"),
        (7, "FR advance -> waypoint 0"),
        (7, "RL advance -> waypoint 0"),
        (8, "FR touch-down -> waypoint 0"),
        (8, "RL touch-down -> waypoint 0"),
        (9, "FL lift-off -> waypoint 2"),
        (9, "FR advance -> waypoint 1"),
        (9, "RL advance -> waypoint 1"),
        (9, "RR lift-off -> waypoint 2"),
        (10, "FL advance -> waypoint 3"),
        (10, "RR advance -> waypoint 3"),
        (12, "FL advance -> waypoint 0"),
        (12, "RR advance -> waypoint 0"),
        (12, "FL touch-down -> waypoint 0"),
        (12, "RR touch-down -> waypoint 0"),
        (12, "cycle complete"),
    ]
    assert log == expected
    assert ev.valid and ev.steps == 12
    assert ev.cycle_time == pytest.approx(12 * robot.dt, abs=1e-15)


def test_lift_off_waits_for_the_other_group_and_uses_the_snapshot(robot):
    gait = sync_gait(robot)
    grounded_at = {}
    simulate(gait, robot, on_step=lambda s: grounded_at.setdefault(s.n, s.grounded.copy()))
    # A (FL, RR) stays grounded while B swings (n = 1..8) although it reached its
    # lift-off waypoint at n = 2; B is grounded again from n = 8; A lifts at n = 9.
    for n in range(1, 8):
        assert grounded_at[n].tolist() == [True, False, False, True], n
    assert grounded_at[8].tolist() == [True] * 4
    assert grounded_at[9].tolist() == [False, True, True, False]
    # B reached its own lift-off waypoint at n = 10 but A swings until n = 12.
    assert grounded_at[11].tolist() == [False, True, True, False]
    assert grounded_at[12].tolist() == [True, True, True, True]


def test_engine_alone_gates_lift_off_on_the_snapshot():
    eng = GaitEngine((True, True, False, False), "report")
    assert eng.k.tolist() == [0, 1, 1, 0] and eng.grounded.all()
    eng.advance(np.ones(4, bool))
    assert eng.k.tolist() == [1, 2, 2, 1]
    assert eng.grounded.tolist() == [True, False, False, True]
    # A at its lift-off waypoint, B still swinging: nothing moves for A.
    events = eng.advance(np.array([True, False, False, True]))
    assert events == [] and eng.k.tolist() == [1, 2, 2, 1]
    # Both groups ready in the same snapshot: both go (snapshot semantics).
    eng2 = GaitEngine((True, True, False, False), "report")
    eng2.k[:] = [1, 1, 1, 1]
    eng2.advance(np.ones(4, bool))
    assert eng2.grounded.tolist() == [False] * 4


def test_touch_down_only_at_the_touch_down_waypoint():
    eng = GaitEngine((True, True, False, False), "report")
    eng.advance(np.ones(4, bool))  # B lifts off to 2
    eng.touch_down(np.ones(4, bool))
    assert eng.grounded.tolist() == [True, False, False, True]  # 2 is a swing waypoint
    eng.k[1] = 0
    eng.touch_down(np.array([False, True, False, False]))
    assert eng.grounded.tolist() == [True, True, False, True]


def test_pair_rule_lifts_a_group_off_together():
    """Under the pair rule (SPEC §5) a leg at its lift-off waypoint waits for its partner
    (the other leg of its diagonal group) to reach the same waypoint; under the report's
    rule it goes alone. rp = (T, T, F, F): waypoint 1 is the lift-off waypoint."""
    rp = (True, True, False, False)
    for sync, want_k, want_grounded in (
        ("report", [2, 1, 1, 0], [False, True, True, True]),  # FL goes alone
        ("pair", [1, 1, 1, 0], [True] * 4),  # FL waits for RR
    ):
        eng = GaitEngine(rp, sync)
        eng.k[:] = [1, 1, 1, 0]  # FL on the lift-off waypoint, RR (its partner) one behind
        reached = np.array([True, False, False, False])
        eng.advance(reached)
        assert eng.k.tolist() == want_k and eng.grounded.tolist() == want_grounded, sync
    # RR gets there: both leave together, in the same step
    eng = GaitEngine(rp, "pair")
    eng.k[:] = [1, 1, 1, 1]
    events = eng.advance(np.array([True, False, False, True]))
    assert [(e.kind, e.leg) for e in events] == [("lift-off", 0), ("lift-off", 3)]
    assert eng.grounded.tolist() == [False, True, True, False]
    # a partner that reached a *different* waypoint (drifted out of phase) does not count
    eng = GaitEngine(rp, "pair")
    eng.k[:] = [1, 1, 1, 0]
    eng.advance(np.array([True, False, False, True]))
    assert eng.k.tolist() == [1, 1, 1, 1] and eng.grounded.all()  # RR moved on 0 -> 1 only


def test_gait_files_name_their_lift_off_rule(tmp_path, trot_sprint, robot):
    from firmware_tools.model.gait import load_gait

    assert trot_sprint.sync == "pair"  # the trots are made for the pair rule
    data = yaml.safe_load((GAITS / "trot-sprint.yaml").read_text())
    del data["sync"]  # a file written before the rule existed: the report's
    (tmp_path / "old.yaml").write_text(yaml.safe_dump(data))
    assert load_gait(tmp_path / "old.yaml", robot).sync == "report"
    pair = trot_sprint.with_waypoints(trot_sprint.waypoints, sync="pair")
    pair.save(tmp_path / "g.yaml")
    assert load_gait(tmp_path / "g.yaml", robot).sync == "pair"
    text = (tmp_path / "g.yaml").read_text().replace("sync: pair", "sync: sometimes")
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(Exception, match="sync: must be one of pair, report"):
        load_gait(tmp_path / "bad.yaml", robot)
