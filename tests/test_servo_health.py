"""What the servos say of themselves: a reported fault ends the run safely, a hot servo is a
warning, and a run is judged on its missed replies (runtime section thresholds)."""

from __future__ import annotations

import copy

import numpy as np
import yaml

from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, robot_from_dict
from firmware_tools.runtime.loop import EXIT_FAULT, EXIT_OK, RuntimeSettings
from hil.faults import SimServos
from tests.test_safety import all_exited, sim_run


class ReportingServos(SimServos):
    """Ideal servos that also report a temperature and, from a given cycle on, fault bits."""

    temperature = 40.0
    fault_from: int | None = None
    cycles = 0

    def collect(self, deadline=None):
        res = super().collect(deadline)
        self.cycles += 1
        res.temperature = np.full(12, self.temperature)
        res.temperature[4] = self.temperature + 35.0  # FR q2 runs hot
        res.faults = np.zeros(12, dtype=np.int64)
        if self.fault_from is not None and self.cycles >= self.fault_from:
            res.faults[7] = 1 << 2
        return res

    def describe_faults(self, faults, joint=None):
        return ["over-temperature"] if faults & (1 << 2) else []


def test_a_reported_fault_ends_the_run_in_the_safe_stop(robot, trot_sprint):
    def arm(bus, hook, clock):
        bus.fault_from = 200

    summary, bus, _ = sim_run(robot, trot_sprint, RuntimeSettings(cycles=3), before=arm,
                              bus_cls=ReportingServos)
    assert summary.exit_code == EXIT_FAULT
    assert "servo RL q2 (id 8 on can0) reports over-temperature" in summary.stop
    assert all_exited(bus)


def test_a_hot_servo_is_a_warning_once(robot, trot_sprint):
    summary, bus, _ = sim_run(robot, trot_sprint, RuntimeSettings(cycles=2),
                              bus_cls=ReportingServos)
    assert summary.exit_code == EXIT_OK, summary.stop
    hot = [w for w in summary.warnings if "°C" in w]
    assert hot == ["servo FR q2 (id 5 on can0) at 75 °C, above 70 °C"]  # 40 + 35, once


def test_missed_replies_are_judged_against_the_runtime_thresholds(robot, trot_sprint):
    data = copy.deepcopy(yaml.safe_load(DEFAULT_ROBOT_PATH.read_text()))
    data["runtime"] = {"warn_missed": 0.01, "fault_missed": 0.02}
    strict = robot_from_dict(data, DEFAULT_ROBOT_PATH)

    def intermittent(bus, hook, clock):
        bus.inject(3, "intermittent", every=3)  # one reply in 3 lost: 1/36 of all replies

    summary, bus, _ = sim_run(strict, trot_sprint, RuntimeSettings(cycles=2),
                              before=intermittent)
    assert summary.exit_code == EXIT_FAULT
    assert any(f.startswith("missed replies: 2.") and "fault threshold 2%" in f
               for f in summary.faults), summary.faults
    data["runtime"] = {"warn_missed": 0.01, "fault_missed": 0.10}
    summary, _, _ = sim_run(robot_from_dict(data, DEFAULT_ROBOT_PATH), trot_sprint,
                            RuntimeSettings(cycles=2), before=intermittent)
    assert summary.exit_code == EXIT_OK, summary.stop
    assert any(w.startswith("missed replies: 2.") for w in summary.warnings)


def test_the_live_line_shows_progress(robot, trot_sprint):
    from firmware_tools.calibration.file import random_mounting
    from firmware_tools.cli.run import format_status
    from firmware_tools.runtime.loop import Runtime
    from hil.faults import SimClock
    from tests.test_safety import FOLDED

    clock = SimClock()
    mounting = random_mounting(np.random.default_rng(5), robot)
    bus = ReportingServos(robot.servo_map, mounting, FOLDED, 1 / 200, clock)
    rt = Runtime(trot_sprint, robot, mounting, bus, RuntimeSettings(cycles=3), clock=clock,
                 realtime=False)
    seen = []
    rt.on_status = seen.append
    summary = rt.run()
    assert summary.exit_code == EXIT_OK, summary.stop
    assert len(seen) == summary.ticks // rt.status_every  # every 0.25 s of gait
    cycles = [st["cycle"] for st in seen]
    assert cycles == sorted(cycles) and cycles[-1] >= 2
    line = format_status(seen[-1])
    assert line.startswith(f"cycle {cycles[-1]}  ") and "hottest FR q2 75 °C" in line
    assert "s left" in line and "overruns" in line and "missed" in line


def test_runs_on_the_in_process_emulator_are_judged_as_such(robot):
    from firmware_tools.runtime.plausibility import emulated_bounds, start_bounds

    b = start_bounds(robot)
    e = emulated_bounds(b)
    assert (b.fault_missed, b.fault_overruns) == (0.10, 0.10)
    assert (e.fault_missed, e.fault_overruns) == (0.5, 0.5)  # half the run, not 10 %
    assert (e.warn_missed, e.warn_overruns) == (b.warn_missed, b.warn_overruns)  # still warned
