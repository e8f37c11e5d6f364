"""``firmware-tools servos``: ask every servo where it is (torque off) and show the bus load;
``--watch`` refreshes it, ``servos jog`` moves one joint, ``servos zero`` sets one zero,
``servos set-id`` gives one servo a new CAN id (CyberGear / RobStride)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from firmware_tools.calibration.file import Calibration
from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.cli._bus import BusSession, add_bus_options, describe_bus, open_bus, real_bus
from firmware_tools.cli._confirm import confirm
from firmware_tools.cli._servotools import (
    DEFAULT_KP_FRACTION,
    DEFAULT_SPEED_FRACTION,
    JOG_TOL,
    MAX_SPEED_FRACTION,
)
from firmware_tools.io.errors import UserError
from firmware_tools.io.outputs import check_outputs
from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, RobotDescription, load_robot
from firmware_tools.runtime.settings import RuntimeSettings
from firmware_tools.servos.factory import check_rate


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "servos",
        description="Send one torque-off command to each of the 12 servos and print, per "
        "joint, its raw angle, its model angle through the calibration (when there is one), "
        "velocity, torque, and temperature and faults where the protocol carries them; exit 1 "
        "listing the servos that did not answer. --watch refreshes the table until Ctrl-C "
        "(exit 0; torque off throughout). `servos jog JOINT --by RAD` (or --to RAD) moves one "
        "joint within its limits at a safe speed and gain, checks that it arrived, then "
        "--hold keeps it or it is released (damping, then motor mode off); `servos zero "
        "JOINT|ID` makes a servo's present position its zero, after a typed `yes` or --yes; "
        "`servos set-id JOINT|ID --new-id N` gives a CyberGear / RobStride servo a new CAN "
        "id (likewise confirmed). A fault, missed replies or Ctrl-C during a move end in "
        "the runtime's safe stop. "
        "`servos jog --help`, `servos zero --help` and `servos set-id --help` list their own "
        "options.")
    _shared_options(p)
    w = p.add_argument_group("watch")
    w.add_argument("--watch", action="store_true",
                   help="refresh the table until Ctrl-C (on a terminal in place; otherwise "
                   "one table per refresh)")
    w.add_argument("--interval", type=float, default=0.5, metavar="S",
                   help="seconds between refreshes (0.5; 0.05-60)")
    w.add_argument("--count", type=int, metavar="N", help="stop after N refreshes")
    actions = p.add_subparsers(dest="action", metavar="{jog,zero,set-id}",
                               help="jog one joint, zero one servo, or set one servo's CAN id "
                               "(default: read them all)")
    p.set_defaults(action=None, joint=None, by=None, to=None, speed=None, kp=None, kd=None,
                   tol=None, hold=0.0, yes=False, new_id=None)
    for name, action in (*((o, "jog") for o in _JOG_ONLY), ("--yes", "zero"),
                         ("--new-id", "set-id")):
        p.add_argument(name, nargs="?", action=_OnlyFor, help=argparse.SUPPRESS,
                       default=argparse.SUPPRESS, const=action)
    jog = actions.add_parser(
        "jog", help="move one joint, then release or hold it",
        description="Move one joint within its limits at a safe speed and gain, check that it "
        "arrived, then --hold keeps it or it is released (damping, then motor mode off). The "
        "other 11 servos get torque-off commands only. A fault, missed replies or Ctrl-C "
        "during the move end in the runtime's safe stop. Needs a calibration (model angles).",
        epilog="exit codes: 0 done, 2 refused (nothing moved), 3 safety stop or not arrived, "
        "5 exit from motor mode not acknowledged, 130 Ctrl-C during the move.")
    jog.add_argument("joint", metavar="JOINT", help="the joint, as LEG.JOINT (FL.q2)")
    g = jog.add_mutually_exclusive_group()
    g.add_argument("--by", type=float, metavar="RAD", help="move the joint by RAD (model angle)")
    g.add_argument("--to", type=float, metavar="RAD", help="move the joint to RAD (model angle)")
    v_m = load_robot(DEFAULT_ROBOT_PATH).v_m
    jog.add_argument("--speed", type=float, metavar="RAD/S",
                     help=f"reference speed (default {DEFAULT_SPEED_FRACTION:g}·v_m: "
                     f"{DEFAULT_SPEED_FRACTION * v_m:g} rad/s on the shipped robot, motor.v_m "
                     f"{v_m:g}; at most {MAX_SPEED_FRACTION:g}·v_m)")
    jog.add_argument("--kp", type=float,
                     help=f"position gain (default {DEFAULT_KP_FRACTION:g}·actuator.run_kp; "
                     "at most run_kp)")
    jog.add_argument("--kd", type=float, help="damping gain (default actuator.run_kd)")
    jog.add_argument("--tol", type=float, metavar="RAD",
                     help=f"the joint must arrive within this (default {JOG_TOL:g} rad; a "
                     f"gait's reach tolerance, {RuntimeSettings.reach_tol:g} rad, allows for a "
                     "loaded stance leg's droop)")
    jog.add_argument("--hold", type=float, nargs="?", const=math.inf, default=0.0,
                     metavar="S", help="after arriving, hold the joint (S seconds, or until "
                     "Ctrl-C without S); default: release it at once")
    jog.add_argument("--yes", action="store_true",
                     help="on a real bus, move without the typed `yes` (needed when there is "
                     "no terminal)")
    _shared_options(jog, under_action="jog")
    zero = actions.add_parser(
        "zero", help="make one servo's present position its zero",
        description="Make a servo's present position its zero, after a typed `yes` (or "
        "--yes). The calibration of that joint is then wrong (its offset was measured from "
        "the old zero): recalibrate after.")
    zero.add_argument("joint", metavar="JOINT|ID",
                      help="the joint, as LEG.JOINT (FL.q2), or its CAN id (5, or can0:5)")
    zero.add_argument("--yes", action="store_true",
                      help="zero without asking (needed when there is no terminal)")
    _shared_options(zero, under_action="zero")
    set_id = actions.add_parser(
        "set-id", help="give one CyberGear / RobStride servo a new CAN id",
        description="Give one servo a new CAN id with its protocol's set-id frame (CyberGear "
        "/ RobStride communication type 7), after a typed `yes` (or --yes), then read it "
        "back at the new id. The robot description is not changed: the command prints the "
        "servos.joints line to change in robot.yaml. Refused (nothing sent) for an id out of "
        "the protocol's range, one another joint of the robot description or another servo "
        "on the channel already has, and for the MIT protocol (its ids are set with the "
        "vendor's tool).",
        epilog="exit codes: 0 set and read back, 1 not confirmed or no reply (before "
        "sending), 2 refused (one line, nothing sent), 3 sent but not read back at the new id.")
    set_id.add_argument("joint", metavar="JOINT|ID",
                        help="the joint, as LEG.JOINT (FL.q2), or its CAN id (5, or can0:5)")
    set_id.add_argument("--new-id", type=int, required=True, metavar="N",
                        help="the servo's new CAN id (CyberGear / RobStride: 1-127)")
    set_id.add_argument("--yes", action="store_true",
                        help="set it without asking (needed when there is no terminal)")
    _shared_options(set_id, under_action="set-id")
    return p


def _shared_options(p: argparse.ArgumentParser, under_action: str | None = None) -> None:
    """The options of every form of ``servos``: before the action (``servos --robot R jog
    ...``) or after it (``servos jog FL.q2 --robot R``). Under an action they have no
    default, so that one given before the action is not replaced by it; --json (the
    table's) is not under either action, --rate (the loop rate) only under jog."""
    first = len(p._actions)
    add_robot_option(p)
    add_bus_options(p)
    p.add_argument("--calibration", metavar="CAL.yaml",
                   help="for model angles (default: the robot folder's calibration, if any; "
                   "jog needs one)")
    if under_action in (None, "jog"):
        p.add_argument("--rate", type=float, default=RATE,
                       help="cycle rate to check against each channel's capacity, and jog's "
                       f"loop rate ({RATE:g} Hz)")
    if under_action is None:
        p.add_argument("--json", action="store_true",
                       help="print one JSON object (with --watch: one per line per refresh)")
    if under_action:
        for action in p._actions[first:]:
            action.default = argparse.SUPPRESS


#: The cycle rate checked against the bus, and jog's loop rate (Hz).
RATE = 200.0
_JOG_ONLY = ("--by", "--to", "--speed", "--kp", "--kd", "--tol", "--hold")


class _OnlyFor(argparse.Action):
    """An option of one action given before it, or without it (``servos --by 0.1``): one
    line saying where it goes, instead of argparse's word for the stray value."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        parser.error(f"{option_string} is for `servos {self.const}`: `servos {self.const} "
                     f"{'JOINT' if self.const == 'jog' else 'JOINT|ID'} {option_string} ...`")



def _calibration(args: argparse.Namespace, robot: RobotDescription):  # noqa: ANN202
    from firmware_tools.calibration.file import default_calibration_path, load_calibration

    path = Path(args.calibration) if args.calibration else default_calibration_path(robot)
    if not path.exists():
        if args.calibration:
            raise UserError(f"--calibration {path}: no such file")
        return None
    return load_calibration(path, robot)


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def run(args: argparse.Namespace) -> int:
    if not (args.rate > 0 and math.isfinite(args.rate)):
        raise UserError(f"--rate must be a positive number of Hz, got {args.rate}")
    # --by ... --hold are options of `servos jog` only, --yes of `servos zero` (argparse
    # refuses them elsewhere); --watch and --count, given before an action, are not.
    if args.action is not None and (args.watch or args.count is not None):
        raise UserError(f"--watch and --count are for reading the servos, not `servos "
                        f"{args.action}`")
    robot = load_robot(args.robot)
    cal = _calibration(args, robot)
    check_outputs({"--can-log": args.can_log},
                  {"--robot": robot.source, "--emulator-truth": args.emulator_truth,
                   "--calibration": cal.source if cal is not None else None})
    if args.action == "jog":
        return _jog(args, robot, cal)
    if args.action == "zero":
        return _zero(args, robot, cal)
    if args.action == "set-id":
        return _set_id(args, robot)
    if args.watch or args.count is not None:
        return _watch(args, robot, cal)
    with open_bus(args, robot) as s:
        snap = _snapshot(s, robot, cal, args.rate)
        _show(snap, args, robot, cal)
        if snap["missing"]:
            return 1
    if args.can_log and not args.json:
        print(f"CAN trace: {args.can_log}")
    return 0


def _snapshot(s: BusSession, robot: RobotDescription, cal: Calibration | None,
              rate: float) -> dict:
    """One torque-off read of every servo, as the table and --json show it."""
    from firmware_tools.cli._servotools import read_all

    res = read_all(s.bus)
    model = (cal.to_model(res.position.reshape(4, 3)).reshape(12) if cal is not None
             else np.full(12, np.nan))
    temp = res.temperature if res.temperature is not None else np.full(12, np.nan)
    faults = res.faults if res.faults is not None else np.zeros(12, dtype=int)
    joints = []
    for k in range(12):
        ch, sid = robot.servo_map.joints[k]
        joints.append({
            "joint": robot.servo_map.joint_name(k), "channel": ch, "id": sid,
            "replied": k not in res.missing, "raw": _num(res.position[k]),
            "model": _num(model[k]), "velocity": _num(res.velocity[k]),
            "torque": _num(res.torque[k]), "temperature": _num(temp[k]),
            "protocol": robot.servo_map.protocol_of(k),
            "faults": (s.bus.describe_faults(int(faults[k]), joint=k) if k not in res.missing
                       else []),
        })
    loads = [{"channel": ld.channel, "servos": ld.servos, "bits_per_cycle": ld.bits_per_cycle,
              "load": ld.load_at(rate), "max_rate": ld.max_rate,
              "ok": ld.max_rate >= rate} for ld in s.bus.load()]
    c = s.bus.counters
    counters = {"sent": c.sent, "received": c.received, "unknown": c.unknown,
                "malformed": c.malformed, "stale": c.stale}
    # "protocol": servos.protocol (the default); on a mixed robot each joint says its own
    # (joints[k]["protocol"]) and "protocols" lists them all.
    return {"robot": robot.name, "protocol": robot.servo_map.protocol,
            "protocols": list(robot.servo_map.protocols),
            "calibration": str(cal.source) if cal is not None else None,
            "rate": rate, "joints": joints, "channels": loads,
            "frames": counters, "missing": [j["joint"] for j in joints if not j["replied"]],
            "_missing": list(res.missing),
            # the bus's own words: the joints, and for servos never heard from what to check
            "_missing_text": s.bus.describe_missing(res.missing) if res.missing else ""}


def _show(snap: dict, args: argparse.Namespace, robot: RobotDescription,
          cal: Calibration | None) -> None:
    if args.json:
        print(json.dumps({k: v for k, v in snap.items() if not k.startswith("_")}), flush=True)
        return
    _print_table(snap["joints"], cal is not None)
    for ld in snap["channels"]:
        print(f"channel {ld['channel']}: {ld['servos']} servos, {ld['bits_per_cycle']} "
              f"bits/cycle, {ld['load']:.0%} at {args.rate:g} Hz (max "
              f"{ld['max_rate']:.0f} Hz) {'ok' if ld['ok'] else 'TOO SLOW'}")
    print("frames: " + ", ".join(f"{v} {k}" for k, v in snap["frames"].items()))
    if snap["missing"]:
        print(f"no reply from: {snap['_missing_text']}")
    sys.stdout.flush()


def _watch(args: argparse.Namespace, robot: RobotDescription, cal: Calibration | None) -> int:
    """The table, refreshed every --interval until Ctrl-C (exit 0) or --count tables;
    torque off throughout (reads only) and motor mode off on every servo at the end."""
    from firmware_tools.cli._servotools import StopFlag, exit_all, stop_signals

    if not (0.05 <= args.interval <= 60):
        raise UserError(f"--interval must be 0.05-60 s, got {args.interval}")
    if args.count is not None and args.count < 1:
        raise UserError(f"--count must be at least 1, got {args.count}")
    tty = sys.stdout.isatty() and not args.json
    code = 0
    n = 0
    with open_bus(args, robot) as s, stop_signals(StopFlag()) as stop:
        try:
            t0 = time.perf_counter()
            while not stop.interrupt and not stop.abort:
                snap = _snapshot(s, robot, cal, args.rate)
                n += 1
                if tty:
                    print("\x1b[H\x1b[2J", end="")
                if not args.json:
                    print(f"servos, read {n} at {time.perf_counter() - t0:.1f} s (every "
                          f"{args.interval:g} s; Ctrl-C stops)")
                _show(snap, args, robot, cal)
                if not args.json and not tty:
                    print()
                code = 1 if snap["missing"] else 0
                if args.count is not None and n >= args.count:
                    break
                end = time.perf_counter() + args.interval
                while not stop.interrupt and not stop.abort and (
                        left := end - time.perf_counter()) > 0:
                    time.sleep(min(left, 0.05))
        finally:
            silent = exit_all(s.bus)
    if stop.abort:
        print(f"stopped by {stop.abort} after {n} reads; torque off", file=sys.stderr)
        return 3
    if stop.interrupt:
        print(f"stopped after {n} reads; torque off", file=sys.stderr)
        code = 0
    if silent:
        print(f"no acknowledgement of motor mode off from "
              f"{', '.join(robot.servo_map.describe(k) for k in silent)}", file=sys.stderr)
    return code


def _jog(args: argparse.Namespace, robot: RobotDescription, cal: Calibration | None) -> int:
    from firmware_tools.cli._servotools import Jog, StopFlag, jog_options, parse_joint, stop_signals
    from firmware_tools.runtime.plausibility import check_calibration, check_rate_against_watchdog

    joint = parse_joint(args.joint, robot)
    if args.by is None and args.to is None:
        raise UserError("servos jog: say where to: --by RAD or --to RAD (model angle)")
    if cal is None:
        raise UserError("servos jog moves a joint in model angles and needs a calibration: "
                        "--calibration CAL.yaml, or `firmware-tools calibrate` first")
    check_calibration(cal, robot)
    check_rate(robot, args.rate)
    check_rate_against_watchdog(args.rate, robot.actuator.watchdog)
    opts = jog_options(robot, args.speed, args.kp, args.kd, args.tol, args.hold, args.rate)
    if real_bus(args):
        move = f"by {args.by:+g} rad" if args.by is not None else f"to {args.to:g} rad"
        then = ("then held" + (f" {opts.hold:g} s" if math.isfinite(opts.hold) else
                               " until Ctrl-C")) if opts.hold else "then released"
        lines = [f"about to move {robot.servo_map.describe(joint)} on a real bus: {move} "
                 f"(model angle) at {opts.speed:g} rad/s, kp {opts.kp:g}, kd {opts.kd:g}, "
                 f"{then}",
                 f"  robot {robot.name!r} ({robot.source}), calibration {cal.source}, "
                 f"{args.rate:g} Hz, {describe_bus(args)}"]
        if not confirm("servos jog", lines, args.yes, prompt="Type yes to move it: "):
            print("servos jog: not armed: nothing moved", file=sys.stderr)
            return 2
    with open_bus(args, robot) as s, stop_signals(StopFlag()) as stop:
        res = Jog(s.bus, robot, cal, joint, opts, stop,
                  say=lambda t: print(t, flush=True)).run(args.by, args.to)
    print(res.message, file=sys.stderr if res.code else sys.stdout, flush=True)
    if args.can_log:
        print(f"CAN trace: {args.can_log}")
    return res.code


def _zero(args: argparse.Namespace, robot: RobotDescription, cal: Calibration | None) -> int:
    """Set one servo's mechanical zero at its present position, after a confirmation; the
    calibration of that joint is then wrong (its offset was measured from the old zero)."""
    from firmware_tools.cli._servotools import exit_all, parse_joint, read_all

    joint = parse_joint(args.joint, robot, ids=True)
    name = robot.servo_map.describe(joint)
    cal_note = f" ({cal.source})" if cal is not None and cal.source else ""
    lines = [] if args.yes else [f"This makes the present position of {name} its zero. The "
                                 f"calibration{cal_note} of that joint becomes invalid: "
                                 "recalibrate after."]
    if not confirm(f"servos zero {args.joint}", lines, args.yes, prompt="Type yes to zero it: ",
                   nothing="nothing sent"):
        print("not zeroed: nothing sent", file=sys.stderr)
        return 1
    with open_bus(args, robot) as s:
        try:
            before = read_all(s.bus)
            if joint in before.missing:
                print(f"no reply from {name}: not zeroed; check its power, wiring and id",
                      file=sys.stderr)
                return 1
            res = s.bus.set_zero([joint])
            for _ in range(2):
                if joint not in res.missing:
                    break
                res = s.bus.set_zero([joint])
            after = read_all(s.bus)
        finally:
            exit_all(s.bus)
    if joint in res.missing:
        print(f"{name} did not acknowledge the set-zero frame: read it again "
              "(`firmware-tools servos`) to see whether it took", file=sys.stderr)
        return 3
    now = after.position[joint]
    print(f"{name}: zero set at its present position (servo angle was "
          f"{before.position[joint]:+.4f} rad, now {now:+.4f} rad)")
    which = f"the calibration{cal_note}" if cal_note else "any calibration"
    print(f"warning: {which} of {robot.servo_map.joint_name(joint)} is no longer valid (its "
          "offset was measured from the old zero): recalibrate (`firmware-tools calibrate`) "
          "before `upload` or `run`", file=sys.stderr)
    return 0


def _set_id_refusal(robot: RobotDescription, joint: int, new_id: int) -> str | None:
    """Why ``servos set-id`` must not give ``joint``'s servo ``new_id`` (from the robot
    description alone), or None."""
    from firmware_tools.servos.factory import build_protocols

    m = robot.servo_map
    name = m.describe(joint)
    ch, old = m.joints[joint]
    proto = build_protocols(m, robot.actuator, robot)[m.protocol_of(joint)]
    if (why := proto.set_id_refusal()) is not None:
        return f"{name}: {why}"
    ids = proto.settable_ids
    if new_id not in ids:
        family = {"cybergear": "CyberGear / RobStride"}.get(proto.name, proto.name)
        return (f"--new-id {new_id}: a {family} servo's CAN id is {ids.start}-"
                f"{ids.stop - 1}; pick a free one in that range")
    if new_id == old:
        return f"{name} already has id {new_id}: nothing to do"
    if new_id == m.master_id:
        return (f"--new-id {new_id} is the host's id (servos.master_id) on {ch}; pick another")
    for k, (c, sid) in enumerate(m.joints):
        if c == ch and sid == new_id:
            return (f"--new-id {new_id} is already {m.joint_name(k)}'s id on {ch} in the "
                    f"robot description: pick a free id (or move that one first)")
    return None


def _set_id(args: argparse.Namespace, robot: RobotDescription) -> int:
    """Give one servo a new CAN id (its protocol's set-id frame), after a confirmation, and
    read it back there; print the robot.yaml line to change."""
    from firmware_tools.cli._servotools import exit_all, parse_joint, read_all

    joint = parse_joint(args.joint, robot, ids=True)
    new = args.new_id
    if (why := _set_id_refusal(robot, joint, new)) is not None:
        raise UserError(f"set-id: {why}")
    m = robot.servo_map
    name = m.describe(joint)
    ch, old = m.joints[joint]
    lines = [f"This gives {name} the CAN id {new} (it takes it at once). The robot "
             f"description ({robot.source}) must then say {new} for "
             f"{m.joint_name(joint)}: the line to change is printed after."]
    if not confirm(f"servos set-id {args.joint}", lines, args.yes,
                   prompt="Type yes to set it: ", nothing="nothing sent"):
        print("id not set: nothing sent", file=sys.stderr)
        return 1
    with open_bus(args, robot) as s:
        try:
            before = read_all(s.bus)
            if joint in before.missing:
                print(f"no reply from {name}: id not set; check its power, wiring and id",
                      file=sys.stderr)
                return 1
            if s.bus.probe(joint, new) is not None:
                raise UserError(f"set-id: a servo already answers at id {new} on {ch}: id "
                                "not set (nothing sent to it); pick a free id")
            announced, reply = s.bus.set_servo_id(joint, new)
        finally:
            exit_all(s.bus)
    if reply is None:
        said = "announced it but " if announced else ""
        print(f"{name}: sent the set-id frame ({old} -> {new}); the servo {said}did not answer "
              f"at id {new}: read the channel (`firmware-tools servos`) at both ids to see "
              "which it has", file=sys.stderr)
        return 3
    print(f"{name}: CAN id {old} -> {new}; it answers at id {new} (servo angle "
          f"{reply.position:+.4f} rad)")
    print(_robot_yaml_line(robot, joint, new))
    return 0


def _robot_yaml_line(robot: RobotDescription, joint: int, new_id: int) -> str:
    """The servos.joints line of robot.yaml with ``joint``'s id changed, as the shipped
    files write it (``FL: [[can0, 1], [can0, 2], [can0, 3]]``; ``[can1, 9, cybergear]``
    for a joint that names its own protocol)."""
    m = robot.servo_map
    leg = joint // 3
    cells = []
    for k in range(leg * 3, leg * 3 + 3):
        ch, sid = m.joints[k]
        own = (f", {m.protocol_of(k)}" if m.protocol_field(k).startswith("servos.joints")
               else "")  # a joint that names its own protocol keeps it
        cells.append(f"[{ch}, {new_id if k == joint else sid}{own}]")
    leg_name = m.joint_name(joint).split()[0]
    return (f"now change servos.joints in {robot.source}: {leg_name}: [{', '.join(cells)}] "
            f"(the {m.joint_name(joint)} entry: id {m.joints[joint][1]} -> {new_id})")


def _cell(v: float | None, fmt: str) -> str:
    width = int("".join(ch for ch in fmt.split(".")[0] if ch.isdigit()) or 0)
    return "—".rjust(width) if v is None else format(v, fmt)


def _print_table(joints: list[dict], calibrated: bool) -> None:
    print(f"{'joint':7s} {'servo':11s} {'raw rad':>9s} {'model rad':>9s} {'rad/s':>8s} "
          f"{'N·m':>7s} {'°C':>6s}  faults")
    for j in joints:
        if not j["replied"]:
            print(f"{j['joint']:7s} {'id ' + str(j['id']) + ' ' + j['channel']:11s} missing")
            continue
        print(f"{j['joint']:7s} {'id ' + str(j['id']) + ' ' + j['channel']:11s} "
              f"{_cell(j['raw'], '+9.4f')} {_cell(j['model'], '+9.4f')} "
              f"{_cell(j['velocity'], '+8.3f')} {_cell(j['torque'], '+7.3f')} "
              f"{_cell(j['temperature'], '6.1f')}  {', '.join(j['faults']) or 'none'}")
    if not calibrated:
        print("(model angles need a calibration: `firmware-tools calibrate`, or --calibration)")
