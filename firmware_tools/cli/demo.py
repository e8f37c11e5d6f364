"""``firmware-tools demo`` (what ``make demo`` runs): the whole chain on the virtual bus.

Evaluate the shipped gaits, and play the sprint and rotation on the physics; on
the emulated robot (a seeded hidden mounting), calibrate with the emulated
operator; upload the shipped sprint and rotation; run each for a few cycles with
a rerun log and a CAN trace; say where everything went and how to replay it.
"""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path

import numpy as np

from firmware_tools.calibration.file import random_mounting
from firmware_tools.calibration.jig import load_jig
from firmware_tools.calibration.procedure import calibrate, format_table
from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.cli.evaluate import format_evaluation
from firmware_tools.io.errors import UserError
from firmware_tools.io.paths import packaged_gait
from firmware_tools.model.gait import load_gait
from firmware_tools.model.robot import load_robot
from firmware_tools.recording.rerun import RunRecorder
from firmware_tools.runtime.loop import Runtime, RuntimeSettings
from firmware_tools.runtime.plausibility import emulated_bounds
from firmware_tools.runtime.store import (
    DEFAULT_MIN_SUCCESS,
    UploadRefused,
    check_robustness,
    resolve,
    upload,
)
from firmware_tools.servos.canbus import CanTrace, ServoBus
from firmware_tools.sim.reference import simulate

SHIPPED = ("trot-sprint", "trot-rotation", "sprint", "rotation")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "demo",
                       description="Evaluate, calibrate, upload and run the shipped gaits on the "
                       "emulated robot, with rerun logs and CAN traces.")
    add_robot_option(p)
    p.add_argument("--out", default="out/demo", metavar="DIR",
                   help="where the demo writes (default out/demo)")
    p.add_argument("--emulator-seed", type=int, default=7, help="hidden mounting seed (7)")
    p.add_argument("--cycles", type=int, default=5, help="gait cycles per run (5)")
    return p


def _section(title: str) -> None:
    print(f"\n== {title}")


def replay_hint(out: Path) -> str:
    """The closing hint: the command that replays the sprint run just written under
    ``out`` (the real ``--out``, quoted for a shell), so it can be pasted as it is."""
    rrd = shlex.quote(str(out / "sprint.rrd"))
    return (f"replay a run:   .venv/bin/firmware-tools replay {rrd}   "
            "(--web for the web viewer, --summary for text)")


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    robot = load_robot(args.robot)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot make the folder: {exc.strerror or exc}") from None
    print(f"robot {robot.name!r} ({robot.source}), sha256 {robot.sha256[:16]}…")

    _section("1. evaluate the shipped gaits (simulator, grounded fitness)")
    for name in SHIPPED:
        path = packaged_gait(name)
        if path.exists():
            print(format_evaluation(simulate(load_gait(path, robot), robot), name))

    _section("1b. the shipped sprint and rotation on the physics (MuJoCo, the check's 20 "
             "cycles, the runtime's own setpoints)")
    from firmware_tools.physics.check import physics_check

    for name in ("sprint", "rotation"):
        print(physics_check(load_gait(packaged_gait(name), robot), robot,
                            cycles=20).format())

    truth = random_mounting(np.random.default_rng(args.emulator_seed), robot)
    from hil.emulator import EmulatedRobot
    from hil.operator import EmulatedOperator

    with EmulatedRobot(robot.servo_map, robot.actuator, truth) as emu:
        channels = emu.bus_channels()
        _section(f"2. calibrate the emulated robot (hidden mounting, seed {args.emulator_seed})")
        trace = CanTrace(out / "calibrate.log")
        try:
            with ServoBus.open(robot.servo_map, robot.actuator, interface="virtual",
                               channels=channels, trace=trace) as bus:
                operator = EmulatedOperator(emu, robot, np.random.default_rng(args.emulator_seed))
                result = calibrate(bus, robot, load_jig(None, robot), operator, [0, 1, 2, 3])
        finally:
            trace.close()
        cal_path = result.calibration.save(out / "calibration.yaml")
        print(format_table(result.legs))
        err = np.abs(result.calibration.offset - truth.offset).max()
        same = bool(np.array_equal(result.calibration.sign, truth.sign))
        print(f"wrote {cal_path}: signs {'all recovered' if same else 'WRONG'}, largest offset "
              f"error {err * 1000:.2f} mrad against the hidden mounting")

        _section("3. upload the shipped sprint and rotation")
        store = out / "store"
        for name in ("sprint", "rotation"):
            entry = upload(packaged_gait(name), robot, result.calibration, store)
            print(f"installed {entry.name!r} ({entry.event}, score {entry.score:+.4f}) "
                  f"sha256 {entry.sha256[:12]} in {store}")
            # Installed as `upload --force` would: `upload` refuses a gait without a good
            # robustness report, and the shipped gaits may carry none; the demo says so.
            try:
                check_robustness(load_gait(packaged_gait(name), robot), robot,
                                 DEFAULT_MIN_SUCCESS)
            except UploadRefused as exc:
                why = str(exc).split(": ", 1)[-1].split("; ", 1)[0]
                print(f"warning: {name!r} installed as `upload --force` would ({why}); "
                      "`firmware-tools upload` refuses it")

        code = 0
        for name in ("sprint", "rotation"):
            _section(f"4. run {name!r} for {args.cycles} cycles at 200 Hz")
            gait = resolve(name, store, robot)
            rec = RunRecorder(out / f"{name}.rrd", robot, gait, 200.0)
            trace = CanTrace(out / f"{name}.log")
            emu.rest()  # set down at rest on its four feet, as a run's pre-flight expects
            try:
                with ServoBus.open(robot.servo_map, robot.actuator, interface="virtual",
                                   channels=channels, trace=trace) as bus:
                    rt = Runtime(gait, robot, result.calibration, bus,
                                 RuntimeSettings(cycles=args.cycles), rec, feet_check=True)
                    rt.bounds = emulated_bounds(rt.bounds)  # servos in this process
                    summary = rt.run()
            finally:
                rec.close()
                trace.close()
            print(summary.format())
            print(f"rerun log {out / f'{name}.rrd'}, CAN trace {out / f'{name}.log'} "
                  f"({trace.frames} frames)")
            code = code or summary.exit_code

    _section("where everything went")
    for p in sorted(out.rglob("*")):
        if p.is_file():
            print(f"  {p}  ({p.stat().st_size:,} bytes)")
    print(replay_hint(out))
    print(f"demo done in {time.perf_counter() - t0:.1f} s")
    return code
