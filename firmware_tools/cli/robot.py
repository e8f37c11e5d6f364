"""``firmware-tools robot``: show a robot description and its fingerprints."""

from __future__ import annotations

import argparse

from firmware_tools import LEGS
from firmware_tools.cli import add_robot_option, command_parser
from firmware_tools.model.robot import load_robot


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "robot",
                       description="Load and check a robot description; print its summary.")
    add_robot_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    r = load_robot(args.robot)
    print(f"robot {r.name!r} from {r.source}")
    print(f"  sha256 {r.sha256} (the model: a robustness report is made on it)")
    print(f"  geometry_sha256 {r.geometry_sha256} (the leg geometry: what a gait needs)")
    print(f"  calibration_sha256 {r.calibration_sha256} (the servo map and geometry: what a "
          "calibration needs)")
    print(f"  legs l1={r.l1} l2={r.l2} l3={r.l3} m; mounts r1={r.r1} r2={r.r2} m, "
          f"alpha={r.alpha:.4f} rad")
    print(f"  mass body={r.m_body} kg, motor={r.m_motor} kg x 12; v_m={r.v_m} rad/s")
    print(f"  limits q_min={list(r.q_min)} q_max={list(r.q_max)} rad")
    print(f"  r_e={r.r_e} d_zs={r.d_zs} z_tol={r.z_tol} level_tol={r.level_tol} "
          f"slip_tol={r.slip_tol} m; dt={r.dt} s, t_max={r.t_max} s")
    print(f"  leg order {', '.join(LEGS)}; groups A = FL, RR; B = FR, RL")
    return 0
