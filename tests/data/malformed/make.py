"""Writes the malformed-file corpus beside this script: one folder per file kind, each file
one hand-picked way to be wrong (its name says which). Run from the repository root:
``.venv/bin/python tests/data/malformed/make.py``. The files are committed; this script
only records how they were made. Files too big to commit (10^4 waypoints, 10^6-element
lists, 5 MiB, FIFOs, devices) are made by tests/test_parsing.py at test time."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[2] / "firmware_tools" / "data"

ROBOT = (DATA / "robot.yaml").read_text()
GAIT = (DATA / "trot-sprint.yaml").read_text()
JIG = (DATA / "jig.yaml").read_text()
DEEP = "x: " + "[" * 20000 + "\n"
BOMB = ("a: &a [x, x, x, x, x, x, x, x, x, x]\n"
        + "".join(f"{n}: &{n} [{', '.join([f'*{p}'] * 10)}]\n"
                  for p, n in zip("abcd", "bcde", strict=True)))
DEEP_BLOCK = "x:\n" + "".join("  " * i + "-\n" for i in range(1, 200)) + "  " * 200 + "- 1\n"


def sub(text: str, pattern: str, repl: str, count: int = 1) -> str:
    out, n = re.subn(pattern, repl, text, count=count, flags=re.M)
    assert n, pattern
    return out


def common(kind_text: str) -> dict[str, str | bytes]:
    """The ways any YAML file can be broken."""
    return {
        "empty.yaml": "",
        "comment-only.yaml": "# nothing here\n",
        "not-a-mapping.yaml": "- 1\n- 2\n",
        "scalar.yaml": "42\n",
        "syntax-unclosed.yaml": "format: [unclosed\n",
        "syntax-tab.yaml": "format:\n\t- x\n",
        "deep-nesting.yaml": DEEP,
        "deep-block-nesting.yaml": DEEP_BLOCK,
        "binary.yaml": bytes(range(256)) * 4,
        "nul-byte.yaml": kind_text[:40] + "\x00" + kind_text[40:],
        "alias-bomb.yaml": BOMB + kind_text,
        "unhashable-key.yaml": "? [a, b]\n: 1\n" + kind_text,
        "huge-int-digits.yaml": kind_text + "extra: " + "9" * 10000 + "\n",
        "wrong-format.yaml": sub(kind_text, r"^format: .*$", "format: firmware-tools/other@9"),
        "format-list.yaml": sub(kind_text, r"^format: .*$", "format: [1, 2]"),
        "truncated.yaml": kind_text[: len(kind_text) // 2].rsplit("\n", 1)[0] + "\n  FL: [[",
    }


def robot_files() -> dict[str, str | bytes]:
    r = ROBOT
    out = common(r)
    out |= {
        "dup-key-l1.yaml": sub(r, r"^  l1: .*$", "  l1: 0.040\n  l1: 0.5"),
        "dup-section.yaml": r + "geometry: {l1: 1}\n",
        "l1-huge-int.yaml": sub(r, r"^  l1: .*$", "  l1: 1" + "0" * 400),
        "l1-1e308.yaml": sub(r, r"^  l1: .*$", "  l1: 1.0e308"),
        "l1-in-mm.yaml": sub(r, r"^  l1: .*$", "  l1: 40"),
        "l1-negative.yaml": sub(r, r"^  l1: .*$", "  l1: -0.04"),
        "l1-nan.yaml": sub(r, r"^  l1: .*$", "  l1: .nan"),
        "l1-text.yaml": sub(r, r"^  l1: .*$", "  l1: forty"),
        "m-body-inf.yaml": sub(r, r"^  m_body: .*$", "  m_body: .inf"),
        "m-body-tonnes.yaml": sub(r, r"^  m_body: .*$", "  m_body: 8000"),
        "dt-1e-9.yaml": sub(r, r"^  dt: .*$", "  dt: 1.0e-9"),
        "dt-10.yaml": sub(r, r"^  dt: .*$", "  dt: 10.0"),
        "t-max-1e9.yaml": sub(r, r"^  t_max: .*$", "  t_max: 1.0e9"),
        "v-m-1e6.yaml": sub(r, r"^  v_m: .*$", "  v_m: 1.0e6"),
        "q-min-above-q-max.yaml": sub(r, r"^  q_min: .*$", "  q_min: [1.5, -1.2, 0.2]"),
        "q-max-100-rad.yaml": sub(r, r"^  q_max: .*$", "  q_max: [100.0, 1.5, 2.6]"),
        "q-min-short.yaml": sub(r, r"^  q_min: .*$", "  q_min: [-1.0, -1.2]"),
        "d-zs-above-r-e.yaml": sub(r, r"^  d_zs: .*$", "  d_zs: 0.05"),
        "name-dotdot.yaml": sub(r, r"^name: .*$", "name: ../../x"),
        "name-slash.yaml": sub(r, r"^name: .*$", "name: a/b"),
        "name-newline.yaml": sub(r, r"^name: .*$", 'name: "evil\\n"'),
        "name-list.yaml": sub(r, r"^name: .*$", "name: [a, b]"),
        "name-long.yaml": sub(r, r"^name: .*$", "name: " + "n" * 5000),
        "unknown-section.yaml": r + "wheels: {count: 4}\n",
        "missing-geometry.yaml": sub(r, r"^geometry:\n(  .*\n)+", ""),
        "reply-timeout-1e308.yaml": sub(r, r"^  reply_timeout: .*$", "  reply_timeout: 1.0e308"),
        "reply-timeout-zero.yaml": sub(r, r"^  reply_timeout: .*$", "  reply_timeout: 0"),
        "reply-timeout-10s.yaml": sub(r, r"^  reply_timeout: .*$", "  reply_timeout: 10"),
        "run-kp-huge-int.yaml": sub(r, r"^  run_kp: .*$", "  run_kp: 1" + "0" * 400),
        "position-range-1e308.yaml": sub(r, r"^  position: .*$",
                                         "  position: [-1.0e308, 1.0e308]"),
        "kp-range-reversed.yaml": sub(r, r"^  kp: .*$", "  kp: [500.0, 0.0]"),
        "servo-id-huge.yaml": sub(r, r"\[can0, 1\]", "[can0, 1" + "0" * 400 + "]"),
        "servo-id-duplicate.yaml": sub(r, r"\[can0, 2\]", "[can0, 1]"),
        "servo-channel-unknown.yaml": sub(r, r"\[can0, 3\]", "[can9, 3]"),
        "servo-joints-scalar.yaml": sub(r, r"^    FL: \[\[can0.*$", "    FL: 7"),
        "servo-channel-list.yaml": sub(r, r"\[can0, 4\]", "[[can0], 4]"),
        "bitrate-text.yaml": sub(r, r"\{bitrate: 1000000\}", "{bitrate: fast}"),
        "bitrate-huge.yaml": sub(r, r"\{bitrate: 1000000\}", "{bitrate: 1" + "0" * 40 + "}"),
        "channels-1000.yaml": sub(r, r"^    can0: \{bitrate: 1000000\}.*$",
                                  "    can0: {bitrate: 1000000}\n"
                                  + "".join(f"    c{i}: {{}}\n" for i in range(1000))),
        "actuator-list.yaml": sub(r, r"^actuator: .*$", "actuator: [1, 2]\nx_actuator:"),
        # cut short inside actuator: (the ranges given, the gains and the rest lost)
        "actuator-cut-short.yaml": r[: r.index("\n", r.index("  kd: [")) + 1],
        # cut short inside the physical servo's figures
        "physical-cut-short.yaml": r[: r.index("\n", r.index("  torque_limit: ")) + 1],
        "alpha-negative.yaml": sub(r, r"^  alpha: .*$", "  alpha: -0.05"),
        "alpha-degrees.yaml": sub(r, r"^  alpha: .*$", "  alpha: 45"),
        "z-tol-negative.yaml": sub(r, r"^  z_tol: .*$", "  z_tol: -2e-3"),
        "level-tol-zero.yaml": sub(r, r"^  level_tol: .*$", "  level_tol: 0"),
        "run-kp-zero.yaml": sub(r, r"^  run_kp: .*$", "  run_kp: 0"),
    }
    return out


def gait_files() -> dict[str, str | bytes]:
    g = GAIT
    out = common(g)
    out |= {
        "dup-key-rp.yaml": g + "rp: [true, true, true, true, false, false, false]\n",
        "dup-leg.yaml": sub(g, r"^  FR:", "  FL: [[0, 0, 1]]\n  FR:"),
        "waypoint-huge-int.yaml": sub(g, r"^  - \[[-0-9.e]+", "  - [1" + "0" * 400),
        "waypoint-1e308.yaml": sub(g, r"^  - \[[-0-9.e]+", "  - [1.0e308"),
        "waypoint-nan.yaml": sub(g, r"^  - \[[-0-9.e]+", "  - [.nan"),
        "waypoint-inf.yaml": sub(g, r"^  - \[[-0-9.e]+", "  - [-.inf"),
        "waypoint-text.yaml": sub(g, r"^  - \[[-0-9.e]+", "  - [abc"),
        "waypoint-outside-limits.yaml": sub(g, r"^  - \[[-0-9.e]+", "  - [3.0"),
        "waypoint-bool.yaml": sub(g, r"^  - \[[-0-9.e]+", "  - [true"),
        "waypoint-two-numbers.yaml": sub(g, r"^  - \[[-0-9.e]+, ", "  - ["),
        "rp-number.yaml": sub(g, r"^rp: \[true", "rp: [1"),
        "rp-all-true.yaml": sub(g, r"^rp: .*$", "rp: [true, true, true, true, true, true, true]"),
        "rp-short.yaml": sub(g, r"^rp: .*$", "rp: [true, true, false]"),
        "rp-mapping.yaml": sub(g, r"^rp: .*$", "rp: {a: 1}"),
        "rp-empty.yaml": sub(g, r"^rp: .*$", "rp: []"),
        "event-unknown.yaml": sub(g, r"^event: .*$", "event: walk"),
        "event-list.yaml": sub(g, r"^event: .*$", "event: [sprint]"),
        "name-mapping.yaml": sub(g, r"^name: .*$", "name: {a: 1}"),
        "name-long.yaml": sub(g, r"^name: .*$", "name: " + "n" * 5000),
        "name-date.yaml": sub(g, r"^name: .*$", "name: 2020-01-01"),
        "legs-missing.yaml": sub(g, r"^legs:", "limbs:"),
        "leg-unknown.yaml": sub(g, r"^  FL:", "  XX:"),
        "leg-scalar.yaml": sub(g, r"^  RR:\n(  - .*\n)+", "  RR: 5\n"),
        # another robot's geometry (both fingerprints another robot's: refused everywhere)
        "robot-sha-other.yaml": sub(g, r"^  (sha256|geometry_sha256): [0-9a-f]+",
                                    r"  \1: " + "a" * 64, count=0),
        "robot-list.yaml": sub(g, r"^robot:\n(  .*\n)+", "robot: [1, 2]\n"),
    }
    return out


def calibration_files() -> dict[str, str | bytes]:
    import sys

    sys.path.insert(0, str(HERE.parents[2]))
    from firmware_tools.calibration.file import Calibration
    from firmware_tools.io.fileio import dump_yaml
    from firmware_tools.model.robot import load_robot

    c = dump_yaml(Calibration.identity(load_robot(DATA / "robot.yaml")).to_dict())
    out = common(c)
    out |= {
        "dup-key-legs.yaml": c + "legs: {}\n",
        "dup-key-offset.yaml": sub(c, r"^    offset: .*$", "    offset: [0.0, 0.0, 0.0]\n"
                                   "    offset: [1.0, 1.0, 1.0]"),
        "offset-huge-int.yaml": sub(c, r"^    offset: \[0.0", "    offset: [1" + "0" * 400),
        "offset-1e308.yaml": sub(c, r"^    offset: \[0.0", "    offset: [1.0e308"),
        "offset-nan.yaml": sub(c, r"^    offset: \[0.0", "    offset: [.nan"),
        "offset-100-rad.yaml": sub(c, r"^    offset: \[0.0", "    offset: [100.0"),
        "offset-short.yaml": sub(c, r"^    offset: \[0.0, 0.0, 0.0\]", "    offset: [0.0]"),
        "sign-2.yaml": sub(c, r"^    sign: \[1", "    sign: [2"),
        "sign-text.yaml": sub(c, r"^    sign: \[1", "    sign: ['1'"),
        "sign-bool.yaml": sub(c, r"^    sign: \[1", "    sign: [true"),
        "sign-float-half.yaml": sub(c, r"^    sign: \[1", "    sign: [0.5"),
        "leg-missing.yaml": sub(c, r"^  RR:\n(    .*\n)+", ""),
        "leg-unknown.yaml": sub(c, r"^  RR:", "  XX:"),
        # another robot's servo map and geometry
        "robot-sha-other.yaml": sub(c, r"^  (sha256|calibration_sha256): [0-9a-f]+",
                                    r"  \1: " + "b" * 64, count=0),
        "robot-list.yaml": sub(c, r"^robot:\n(  .*\n)+", "robot: [1]\n"),
        "report-list.yaml": c + "report: [1, 2]\n",
        "unknown-key.yaml": c + "extra: 1\n",
    }
    return out


def jig_files() -> dict[str, str | bytes]:
    j = JIG
    out = common(j)
    out |= {
        "dup-key-fl.yaml": sub(j, r"^  FR:", "  FL: [[0.5, 0.6, 1.2]]\n  FR:"),
        "marks-1000.yaml": sub(j, r"^  FL: .*$",
                               "  FL: [" + ", ".join(["[0.5, 0.6, 1.2]"] * 1000) + "]"),
        "mark-outside-limits.yaml": sub(j, r"^  FL: \[\[0.5", "  FL: [[5.0"),
        "mark-nan.yaml": sub(j, r"^  FL: \[\[0.5", "  FL: [[.nan"),
        "mark-huge-int.yaml": sub(j, r"^  FL: \[\[0.5", "  FL: [[1" + "0" * 400),
        "mark-ragged.yaml": sub(j, r"^  FL: \[\[0.5, 0.6, 1.2\]", "  FL: [[0.5, 0.6]"),
        "marks-unequal.yaml": sub(j, r"^  FL: \[\[0.5, 0.6, 1.2\], ", "  FL: ["),
        "marks-empty.yaml": sub(j, r"^  FL: .*$", "  FL: []"),
        "marks-scalar.yaml": sub(j, r"^marks:", "marks: 3\nx_marks:"),
        "tolerance-1e308.yaml": sub(j, r"^zero_pose_tolerance: \S+",
                                    "zero_pose_tolerance: 1.0e308"),
        "tolerance-negative.yaml": sub(j, r"^zero_pose_tolerance: \S+", "zero_pose_tolerance: -1"),
        "tolerance-text.yaml": sub(j, r"^zero_pose_tolerance: \S+", "zero_pose_tolerance: tight"),
        "name-list.yaml": sub(j, r"^name: .*$", "name: [a]"),
        "leg-unknown.yaml": sub(j, r"^  RR:", "  XX:"),
    }
    return out


def index_files() -> dict[str, str | bytes]:
    sha = hashlib.sha256((DATA / "sprint.yaml").read_bytes()).hexdigest()

    def index(name: str = "sprint", file: str = "sprint.yaml", sha256: str = sha,
              event: str = "sprint", score: str = "0.0318", installed: str = "'2026-01-01'",
              extra: str = "") -> str:
        return (f"format: firmware-tools/store@1\ngaits:\n  {name}:\n    file: {file}\n"
                f"    sha256: {sha256}\n    event: {event}\n    score: {score}\n"
                f"    installed: {installed}\n{extra}")

    good = index()
    out = common(good)
    out |= {
        "file-outside-store.yaml": index(file="../outside.yaml"),
        "file-absolute.yaml": index(file="/etc/passwd"),
        "file-other-entry.yaml": index(file="rotation.yaml"),
        "file-index.yaml": index(file="index.yaml"),
        "file-missing.yaml": good.replace("    file: sprint.yaml\n", ""),
        "file-list.yaml": index(file="[a, b]"),
        "duplicate-name.yaml": index(extra="  sprint:\n    file: sprint.yaml\n    sha256: "
                                     f"{sha}\n    event: sprint\n    score: 1.0\n"),
        "name-index.yaml": index(name="index", file="index.yaml"),
        "name-dotdot.yaml": index(name="'..'", file="...yaml"),
        "name-slash.yaml": index(name="a/b", file="a/b.yaml"),
        "name-newline.yaml": index(name='"evil\\n"', file='"evil\\n.yaml"'),
        "name-number.yaml": index(name="42", file="42.yaml"),
        "sha-short.yaml": index(sha256="abc"),
        "sha-number.yaml": index(sha256="12345"),
        "event-unknown.yaml": index(event="walk"),
        "score-text.yaml": index(score="great"),
        "score-huge-int.yaml": index(score="1" + "0" * 400),
        "score-nan.yaml": index(score=".nan"),
        "installed-list.yaml": index(installed="[1, 2]"),
        "entry-list.yaml": "format: firmware-tools/store@1\ngaits:\n  sprint: [1, 2]\n",
        "gaits-list.yaml": "format: firmware-tools/store@1\ngaits: [sprint]\n",
        "gaits-missing.yaml": "format: firmware-tools/store@1\n",
        "unknown-key.yaml": good + "owner: me\n",
        "entry-unknown-key.yaml": index(extra="    shell: rm -rf /\n"),
    }
    return out


def rrd_files() -> dict[str, bytes]:
    return {
        "empty.rrd": b"",
        "garbage.rrd": bytes((i * 7919) % 256 for i in range(3000)),
        "yaml-text.rrd": GAIT.encode(),
        "header-only.rrd": b"RRF2" + b"\x00" * 8,
    }


def main() -> None:
    for kind, files in (("robot", robot_files()), ("gait", gait_files()),
                        ("calibration", calibration_files()), ("jig", jig_files()),
                        ("index", index_files()), ("rrd", rrd_files())):
        folder = HERE / kind
        folder.mkdir(exist_ok=True)
        for old in folder.iterdir():
            old.unlink()
        for name, content in files.items():
            data = content.encode() if isinstance(content, str) else content
            (folder / name).write_bytes(data)
        print(f"{kind}: {len(files)} files")


if __name__ == "__main__":
    main()
