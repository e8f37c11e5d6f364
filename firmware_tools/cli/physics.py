"""``firmware-tools physics GAIT.yaml``: play a gait on the MuJoCo model and say what it did."""

from __future__ import annotations

import argparse
import json

from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.io.errors import UserError
from firmware_tools.io.outputs import check_outputs
from firmware_tools.io.paths import gait_file
from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "physics",
        description="Stream the setpoints the runtime would (gait engine, SPEC §3 references, "
        "feedback from the simulated joints) to a MuJoCo model generated from the robot "
        "description, and report distance, drift, yaw, speed against the model's, roll / pitch, "
        "stance slip and whether it fell, with feasibility figures (peak torque against the "
        "servos' torque-speed line, peak joint speed, time with no foot down, stance slip "
        "speed, impact force) and the static-walking figures (the fraction of ticks with 0-4 "
        "feet loaded, flight, the CG outside the loaded feet's support, the longest flight) "
        "with the verdict of the robot's physics: bounds (SPEC §6c). Ends with one verdict "
        "line: PASS (exit 0) when it neither falls nor faults, walks statically and makes at "
        "least 70 %% of the model's speed, else FAIL (exit 1). Deterministic.")
    p.add_argument("gait", metavar="GAIT.yaml")
    add_robot_option(p)
    p.add_argument("--cycles", type=int, default=20, help="gait cycles (20)")
    p.add_argument("--rate", type=float, default=200.0, help="control rate, Hz (200)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--log", metavar="FILE.rrd", help="record it for the rerun viewer")
    p.add_argument("--evaluator", choices=("runtime", "fast"), default="runtime",
                   help="runtime: the Python runtime on the simulated servos (the reference, "
                   "default); fast: the same rules compiled, the same figures (docs/PHYSICS.md)")
    p.add_argument("--convergence", action="store_true",
                   help="also run it at half the MuJoCo timestep and report both speeds and "
                   "their difference (the bar: 10 %%; exit 1 when not met)")
    return p


def run(args: argparse.Namespace) -> int:
    try:
        from firmware_tools.physics.bus import steps_per_period
        from firmware_tools.physics.check import physics_check, physics_verdict
        from firmware_tools.physics.model import TIMESTEP
    except ImportError as exc:  # mujoco missing
        raise UserError(f"the physics check needs the mujoco package: {exc}") from None
    if args.cycles < 1:
        raise UserError(f"--cycles must be at least 1, got {args.cycles}")
    if args.evaluator == "fast" and args.log:
        raise UserError("--log records the runtime's ticks: use it with --evaluator runtime "
                        "(the fast evaluator keeps no per-tick record)")
    # The rate before anything is read or written (the recorder sizes its batches by it):
    # MuJoCo has no bus, so the only limit is a whole number of timesteps per period.
    steps_per_period(args.rate, TIMESTEP)
    robot = load_robot(args.robot)
    gait = load_gait(gait_file(args.gait), robot)
    check_outputs({"--log": args.log}, {"GAIT": gait.source, "--robot": robot.source})
    recorder = None
    if args.log:
        from firmware_tools.recording.rerun import RunRecorder

        recorder = RunRecorder(args.log, robot, gait, args.rate, physics=True)
    try:
        if args.evaluator == "fast":
            from firmware_tools.physics.fast import fast_check

            res = fast_check(gait, robot, cycles=args.cycles, rate=args.rate)
        else:
            res = physics_check(gait, robot, cycles=args.cycles, rate=args.rate,
                                recorder=recorder)
    finally:
        if recorder is not None:
            recorder.close()  # what is buffered, to the file
    conv = None
    if args.convergence:
        from firmware_tools.physics.feasibility import convergence

        conv = convergence(gait, robot, cycles=args.cycles, rate=args.rate, coarse=res)
    passed, verdict = physics_verdict(res, robot.static_bounds)
    if conv is not None and not conv.passed:
        head, rest = verdict.split("): ", 1)
        verdict = f"verdict: FAIL (exit 1): not converged at half the timestep; {rest}"
        passed = False
    if args.json:
        out = res.to_dict()
        if conv is not None:
            out["convergence"] = conv.to_dict()
        out["verdict"] = {"passed": passed, "line": verdict}
        print(json.dumps(out))
    else:
        print(res.format())
        print(res.format_feasibility())
        print(res.format_support())
        if conv is not None:
            print(conv.format())
        if args.log:
            print(f"rerun log: {args.log}")
        print(verdict)
    return 0 if passed else 1
