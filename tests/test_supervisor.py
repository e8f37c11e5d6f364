"""The safety supervisor alone, driven tick by tick: no loop, no transport, no clock.

Each bound is counted in ticks (``RuntimeSettings.ticks``), so each test steps the
supervisor up to one tick short of its bound (no fault), then one more (the fault,
with its reason), and checks that one good tick in between starts the count again.
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.runtime.supervisor import SafetyFault, Supervisor


def describe(j: int) -> str:
    return f"joint{j}"


def make(**kw) -> Supervisor:
    return Supervisor(RuntimeSettings(**kw), describe)


ALL = np.ones(12, dtype=bool)


def test_settings_count_ticks():
    s = RuntimeSettings(rate=200.0)
    assert s.ticks(0.1) == 20 and s.ticks(1.0) == 200 and s.ticks(0.0) == 1
    assert RuntimeSettings(rate=500.0).ticks(0.05) == 25
    assert RuntimeSettings(rate=3.0).ticks(0.5) == 2  # rounded, not truncated (1.5 -> 2)


def test_missed_replies_in_a_row():
    sup = make(missed_ticks=5)
    got = ALL.copy()
    got[7] = False
    for _ in range(4):
        sup.replies(got)
    sup.replies(ALL)  # one reply: the count starts again
    assert sup.missed[7] == 0
    for _ in range(4):
        sup.replies(got)
    assert sup.missed[7] == 4
    with pytest.raises(SafetyFault, match=r"^servo joint7 missed 5 replies in a row$"):
        sup.replies(got)


def test_missed_replies_names_the_servo_that_missed_most():
    sup = make(missed_ticks=3)
    a, b = ALL.copy(), ALL.copy()
    a[2] = False
    b[2] = b[9] = False
    sup.replies(a)
    sup.replies(b)
    with pytest.raises(SafetyFault, match="servo joint2 missed 3"):
        sup.replies(b)


def test_tracking_error_above_its_bound_for_its_time():
    sup = make(rate=200.0, track_tol=0.1, track_time=0.02)  # 4 ticks
    ref = np.zeros((4, 3))
    fresh = np.ones((4, 3), dtype=bool)
    bad = ref.copy()
    bad[2, 1] = 0.15
    on_tol = ref.copy()
    on_tol[2, 1] = 0.1  # at the bound is not above it
    for _ in range(3):
        sup.tracking(bad, ref, fresh)
    sup.tracking(on_tol, ref, fresh)
    assert sup.track_bad == 0
    for _ in range(3):
        sup.tracking(bad, ref, fresh)
    with pytest.raises(SafetyFault, match=r"^tracking error of RL q2 above 0.1 rad for 0.02 s$"):
        sup.tracking(bad, ref, fresh)
    assert sup.max_tracking_error == pytest.approx(0.15, abs=1e-15)


def test_tracking_error_counts_only_joints_that_replied():
    sup = make(rate=200.0, track_tol=0.1, track_time=0.01)  # 2 ticks
    ref = np.zeros((4, 3))
    stale = ref.copy()
    stale[0, 0] = 5.0  # the last known value of a joint that did not reply
    fresh = np.ones((4, 3), dtype=bool)
    fresh[0, 0] = False
    for _ in range(10):
        sup.tracking(stale, ref, fresh)
    assert sup.track_bad == 0 and sup.max_tracking_error == 0.0


def test_reach_timeout():
    sup = make(rate=200.0, reach_timeout=0.05)  # 10 ticks
    target = np.zeros((4, 3))
    fb = target.copy()
    fb[1, 2] = -0.2
    on = np.array([False, True, False, False])
    not_at = np.array([True, False, True, True])
    for _ in range(9):
        sup.reach(on, not_at, fb, target)
    # a leg whose reference is not on its waypoint yet is not waiting
    sup.reach(np.zeros(4, dtype=bool), not_at, fb, target)
    assert sup.waiting[1] == 0
    for _ in range(9):
        sup.reach(on, not_at, fb, target)
    with pytest.raises(SafetyFault, match=r"^tracking error: FR did not reach its waypoint within "
                                          r"0.05 s \(q3 off by 0.200 rad\)$"):
        sup.reach(on, not_at, fb, target)


def test_reach_reached_resets():
    sup = make(rate=200.0, reach_timeout=0.02)  # 4 ticks
    target = np.zeros((4, 3))
    on = np.ones(4, dtype=bool)
    none = np.zeros(4, dtype=bool)
    for _ in range(3):
        sup.reach(on, none, target, target)
    sup.reach(on, on, target, target)
    assert not sup.waiting.any()
    for _ in range(3):
        sup.reach(on, none, target, target)
    with pytest.raises(SafetyFault, match="FL did not reach"):  # the first late leg
        sup.reach(on, none, target, target)


def test_overrun_streak():
    sup = make(rate=500.0, overrun_streak=3)
    sup.overrun(True)
    sup.overrun(True)
    sup.overrun(False)
    assert sup.overrun_run == 0
    sup.overrun(True)
    sup.overrun(True)
    with pytest.raises(SafetyFault, match=r"^3 overruns in a row at 500 Hz$"):
        sup.overrun(True)


def test_servo_health_names_a_fault_in_the_reporting_joints_protocol():
    """On the mixed robot the same bits mean "not calibrated" to a CyberGear servo and
    nothing to an MIT one: the health check asks for the names of the joint that
    reported them."""
    import yaml

    from firmware_tools.io.paths import packaged
    from firmware_tools.model.robot import robot_from_dict
    from firmware_tools.runtime.supervisor import ServoHealth
    from firmware_tools.servos import cybergear as cg
    from firmware_tools.servos.canbus import ServoBus

    path = packaged("robot-mixed.yaml")
    robot = robot_from_dict(yaml.safe_load(path.read_text()), path)
    bus = ServoBus(robot.servo_map, robot.actuator, {})
    health = ServoHealth(bus.map.describe, bus.describe_faults, 80.0)
    for joint, names in ((7, "not calibrated"), (0, f"fault bits 0x{cg.UNCALIBRATED:x}")):
        faults = np.zeros(12, dtype=np.int64)
        faults[joint] = cg.UNCALIBRATED
        with pytest.raises(SafetyFault) as err:
            health.check(None, faults, lambda w: None)
        assert str(err.value) == f"servo {robot.servo_map.describe(joint)} reports {names}"
