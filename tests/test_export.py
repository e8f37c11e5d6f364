"""``firmware-tools export``: gaits for firmware as a C header and a versioned binary.

The C header is compiled with the system's C compiler into a program that prints the
tables back (and recomputes the CRC-32 from the documented byte layout); the binary is
parsed from its documented layout here, independently of the writer. Values are checked
against the gait file to the fixed-point step: rounding to the nearest count of 1e-4 rad
leaves at most half a step (plus 1e-12 rad for the float arithmetic). The phase structure
(format version 2) is read back from both, for a two-group gait and for a crawl.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
import zlib

import numpy as np
import pytest

from firmware_tools.calibration.file import Calibration
from firmware_tools.cli import main
from firmware_tools.export.table import fixed_gait, to_binary
from firmware_tools.io.errors import UserError
from firmware_tools.io.paths import packaged_gait
from firmware_tools.model.gait import load_gait, make_gait
from firmware_tools.model.templates import CrawlShape, crawl_gait
from tests.conftest import GAITS

STEP = 1e-4
TOL = STEP / 2 + 1e-12
# The codes as docs/HARDWARE.md documents them.
SYNC = {"report": 0, "pair": 1, "sequence": 2}
MOTION = {"joints": 0, "beat": 1}

PROGRAM = r"""
#include <stdio.h>
#include <stdint.h>
#include "gait.h"

static uint32_t crc_byte(uint32_t crc, uint8_t b) {
    crc ^= b;
    for (int i = 0; i < 8; i++) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    return crc;
}

int main(void) {
    uint32_t crc = 0xFFFFFFFFu;
    for (int l = 0; l < G_LEGS; l++)
        for (int k = 0; k < G_K; k++)
            for (int j = 0; j < G_JOINTS; j++) {
                uint16_t u = (uint16_t)g_waypoints[l][k][j];  /* little-endian, by hand */
                crc = crc_byte(crc, (uint8_t)(u & 0xFF));
                crc = crc_byte(crc, (uint8_t)(u >> 8));
            }
    for (int k = 0; k < G_K; k++) crc = crc_byte(crc, g_rp[k]);
    /* the phase bytes, in the binary's order */
    crc = crc_byte(crc, G_GROUPS);
    crc = crc_byte(crc, G_SYNC);
    crc = crc_byte(crc, G_MOTION);
    crc = crc_byte(crc, G_FIRST_TURN);
    for (int l = 0; l < G_LEGS; l++) crc = crc_byte(crc, g_group[l]);
    for (int l = 0; l < G_LEGS; l++) crc = crc_byte(crc, g_start[l]);
    printf("K %d\nmask %llu\ncrc %lu\nccrc %lu\nsha %s\nservo_angles %d\nstep %.10g\n", G_K,
           (unsigned long long)G_RP_MASK, (unsigned long)G_CRC32,
           (unsigned long)(crc ^ 0xFFFFFFFFu), G_ROBOT_SHA256, G_SERVO_ANGLES, G_STEP_RAD);
    for (int l = 0; l < G_LEGS; l++)
        for (int k = 0; k < G_K; k++)
            for (int j = 0; j < G_JOINTS; j++)
                printf("wp %d %d %d %d\n", l, k, j, g_waypoints[l][k][j]);
    for (int k = 0; k < G_K; k++) printf("rp %d %d\n", k, g_rp[k]);
    printf("version %d\ngroups %d\nsync %d\nmotion %d\nturn %d\n", G_FORMAT_VERSION,
           G_GROUPS, G_SYNC, G_MOTION, G_FIRST_TURN);
    printf("codes %d %d %d %d %d\n", G_SYNC_REPORT, G_SYNC_PAIR, G_SYNC_SEQUENCE,
           G_MOTION_JOINTS, G_MOTION_BEAT);
#if G_SYNC == G_SYNC_SEQUENCE  /* the codes work in the preprocessor */
    printf("rule sequence\n");
#elif G_SYNC == G_SYNC_PAIR
    printf("rule pair\n");
#else
    printf("rule report\n");
#endif
    for (int l = 0; l < G_LEGS; l++) printf("leg %d %d %d\n", l, g_group[l], g_start[l]);
    for (int l = 0; l < G_LEGS; l++)
        for (int j = 0; j < G_JOINTS; j++)
            printf("id %d %d %s %d\n", l, j, g_channel_names[g_servo_channel[l][j]],
                   g_servo_id[l][j]);
#if G_HAS_CALIBRATION
    for (int l = 0; l < G_LEGS; l++)
        for (int j = 0; j < G_JOINTS; j++)
            printf("cal %d %d %d %d\n", l, j, g_offset[l][j], g_sign[l][j]);
#endif
    return 0;
}
"""


def _compile_and_run(tmp_path, header):
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        pytest.skip("no C compiler (cc, gcc or clang) on PATH to compile the exported header")
    (tmp_path / "main.c").write_text(PROGRAM)
    exe = tmp_path / "print_gait"
    build = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-I",
                            str(header.parent), str(tmp_path / "main.c"), "-o", str(exe)],
                           capture_output=True, text=True, timeout=120)
    assert build.returncode == 0, build.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=30, check=True)
    parsed: dict = {"wp": {}, "rp": {}, "id": {}, "cal": {}, "leg": {}}
    for line in out.stdout.splitlines():
        key, *rest = line.split()
        if key == "codes":
            parsed[key] = [int(v) for v in rest]
        elif key == "leg":  # leg, group, start
            parsed[key][int(rest[0])] = (int(rest[1]), int(rest[2]))
        elif key in ("wp", "rp"):  # indices, then the value
            nums = [int(v) for v in rest]
            parsed[key][tuple(nums[:-1])] = nums[-1]
        elif key == "cal":  # leg, joint, offset, sign
            nums = [int(v) for v in rest]
            parsed[key][tuple(nums[:2])] = tuple(nums[2:])
        elif key == "id":
            parsed["id"][(int(rest[0]), int(rest[1]))] = (rest[2], int(rest[3]))
        else:
            parsed[key] = rest[0]
    return parsed


def _table_crc(counts, rp, phase):
    """CRC-32 over the waypoints as int16 LE (leg, waypoint, joint), the rp bytes, then the
    phase bytes (groups, sync, motion, first turn, group[4], start[4])."""
    return zlib.crc32(np.asarray(counts, "<i2").tobytes() + bytes(int(v) for v in rp)
                      + bytes(phase))


def _export(tmp_path, *args):
    assert main(["export", *args]) == 0


def _expected_phases(gait):
    """What the phase block must say for ``gait``, from its phase structure: groups,
    sync, motion, first turn, each leg's group and start waypoint (legs FL, FR, RL, RR)."""
    group, start = [None] * 4, [None] * 4
    for g, legs in enumerate(gait.phases.groups):
        for leg in legs:
            group[leg], start[leg] = g, gait.phases.start[g]
    return {"groups": len(gait.phases.groups), "sync": SYNC[gait.sync],
            "motion": MOTION[gait.motion], "turn": gait.phases.first_turn(gait.rp),
            "group": group, "start": start}


def _c_phases(got):
    legs = [got["leg"][leg] for leg in range(4)]
    return {"groups": int(got["groups"]), "sync": int(got["sync"]),
            "motion": int(got["motion"]), "turn": int(got["turn"]),
            "group": [g for g, _ in legs], "start": [k for _, k in legs]}


def _phase_bytes(ph):
    return [ph["groups"], ph["sync"], ph["motion"], ph["turn"], *ph["group"], *ph["start"]]


@pytest.fixture(scope="module")
def crawl(robot, tmp_path_factory):
    """A sprint crawl (4 one-leg groups in the lateral sequence, 3 + 6 beats a window: K =
    36, sync sequence, motion beat), as a file."""
    gait = crawl_gait(robot, "sprint", order=("RL", "FL", "RR", "FR"), shape=CrawlShape(3, 6),
                      margin=0.025, max_shift=0.03)
    return load_gait(gait.save(tmp_path_factory.mktemp("crawl") / "crawl.yaml"), robot)


def test_c_header_compiles_and_prints_the_gait_back(tmp_path, robot):
    gait = load_gait(packaged_gait("rotation-dynamic"), robot)
    header = tmp_path / "gait.h"
    _export(tmp_path, "rotation-dynamic", "--format", "c", "--out", str(header), "--name",
            "g")
    got = _compile_and_run(tmp_path, header)
    k = gait.K
    assert int(got["K"]) == k == 7
    assert int(got["version"]) == 2
    assert float(got["step"]) == STEP
    assert int(got["mask"]) == sum(1 << i for i, v in enumerate(gait.rp) if v) == 0b11111
    assert got["sha"] == robot.sha256 and got["servo_angles"] == "0"
    wp = np.array([[[got["wp"][(leg, i, j)] for j in range(3)] for i in range(k)]
                   for leg in range(4)])
    assert np.max(np.abs(wp * STEP - gait.waypoints)) <= TOL
    assert [bool(got["rp"][(i,)]) for i in range(k)] == list(gait.rp)
    # a two-group gait carries its default phases: A = {FL, RR} at s0, B = {FR, RL} at s1
    ph = _c_phases(got)
    assert ph == _expected_phases(gait)
    assert ph["groups"] == 2 and ph["group"] == [0, 1, 1, 0] and ph["turn"] == 1
    assert ph["start"] == [gait.s0, gait.s1, gait.s1, gait.s0] and gait.s0 != gait.s1
    assert ph["sync"] == SYNC[gait.sync] == 1 and ph["motion"] == 0  # pair, joints
    assert got["codes"] == [0, 1, 2, 0, 1] and got["rule"] == "pair"
    # the CRC: the header's constant, the C recomputation and Python's zlib agree
    assert int(got["crc"]) == int(got["ccrc"]) == _table_crc(wp, gait.rp, _phase_bytes(ph))
    ids = [got["id"][(leg, j)] for leg in range(4) for j in range(3)]
    assert ids == [("can0", i + 1) for i in range(12)]  # the default robot's servo map
    assert not got["cal"]


def test_c_header_with_calibration_holds_servo_angles(tmp_path, robot, rng):
    gait = load_gait(packaged_gait("trot-sprint"), robot)
    cal = Calibration(rng.uniform(-0.5, 0.5, (4, 3)), rng.choice([-1, 1], (4, 3)),
                      robot.reference())
    cal_path = cal.save(tmp_path / "cal.yaml")
    header = tmp_path / "gait.h"
    _export(tmp_path, str(gait.source), "--out", str(header), "--name", "g",
            "--calibration", str(cal_path))
    got = _compile_and_run(tmp_path, header)
    assert got["servo_angles"] == "1"
    raw = cal.sign[:, None, :] * gait.waypoints + cal.offset[:, None, :]
    wp = np.array([[[got["wp"][(leg, i, j)] for j in range(3)] for i in range(gait.K)]
                   for leg in range(4)])
    assert np.max(np.abs(wp * STEP - raw)) <= TOL
    off = np.array([[got["cal"][(leg, j)][0] for j in range(3)] for leg in range(4)])
    sign = np.array([[got["cal"][(leg, j)][1] for j in range(3)] for leg in range(4)])
    assert np.max(np.abs(off * STEP - cal.offset)) <= TOL
    assert np.array_equal(sign, cal.sign)
    ph = _c_phases(got)
    assert ph == _expected_phases(gait)
    assert int(got["crc"]) == int(got["ccrc"]) == _table_crc(wp, gait.rp, _phase_bytes(ph))


def test_c_header_of_a_crawl_carries_its_phases(tmp_path, robot, crawl):
    header = tmp_path / "gait.h"
    _export(tmp_path, str(crawl.source), "--out", str(header), "--name", "g")
    got = _compile_and_run(tmp_path, header)
    assert int(got["K"]) == crawl.K == 36
    ph = _c_phases(got)
    assert ph == _expected_phases(crawl)
    # four one-leg groups in the lateral sequence RL, FL, RR, FR; by leg FL, FR, RL, RR
    assert ph["groups"] == 4 and ph["group"] == [1, 3, 0, 2]
    assert ph["sync"] == 2 and ph["motion"] == 1 and got["rule"] == "sequence"
    assert ph["start"] == [crawl.phases.start[g] for g in ph["group"]]
    assert len(set(ph["start"])) == 4 and ph["turn"] == 0
    assert all(crawl.rp[k] for k in ph["start"])  # every leg starts on the ground
    wp = np.array([[[got["wp"][(leg, i, j)] for j in range(3)] for i in range(crawl.K)]
                   for leg in range(4)])
    assert np.max(np.abs(wp * STEP - crawl.waypoints)) <= TOL
    assert int(got["crc"]) == int(got["ccrc"]) == _table_crc(wp, crawl.rp, _phase_bytes(ph))


# The binary layout as docs/HARDWARE.md documents it (little-endian, no padding).
HEADER = struct.Struct("<4sHHIBBHIIQI32s32s")


def _parse_binary(data):
    (magic, version, header_size, total, legs, joints, k, flags, step_nrad, mask, table_crc,
     sha, name) = HEADER.unpack_from(data, 0)
    assert magic == b"FTGT" and version == 2 and header_size == HEADER.size == 100
    assert total == len(data) and legs == 4 and joints == 3
    (file_crc,) = struct.unpack_from("<I", data, total - 4)
    assert file_crc == zlib.crc32(data[:-4])
    pos = header_size

    def take(dtype, shape):
        nonlocal pos
        a = np.frombuffer(data, dtype=dtype, count=int(np.prod(shape)), offset=pos)
        pos += a.nbytes
        return a.reshape(shape)

    out = {"k": k, "flags": flags, "step": step_nrad * 1e-9, "mask": mask,
           "table_crc": table_crc, "sha": sha.hex(), "name": name.rstrip(b"\0").decode()}
    out["wp"] = take("<i2", (4, k, 3))
    out["rp"] = take("u1", (k,))
    out["channel"] = take("u1", (4, 3))
    out["id"] = take("<u2", (4, 3))
    if flags & 2:
        out["offset"] = take("<i2", (4, 3))
        out["sign"] = take("i1", (4, 3))
    groups, sync, motion, turn = take("u1", (4,)).tolist()  # the phase block (version 2)
    out["phases"] = {"groups": groups, "sync": sync, "motion": motion, "turn": turn,
                     "group": take("u1", (4,)).tolist(), "start": take("u1", (4,)).tolist()}
    assert pos == total - 4  # nothing left over before the file CRC
    return out


def test_binary_parses_back_with_its_crcs(tmp_path, robot):
    gait = load_gait(packaged_gait("sprint-dynamic"), robot)
    out = tmp_path / "gait.bin"
    _export(tmp_path, "sprint-dynamic", "--out", str(out))
    b = _parse_binary(out.read_bytes())
    assert b["name"] == gait.name and b["k"] == gait.K and b["flags"] == 0
    assert b["step"] == pytest.approx(STEP, rel=1e-12)
    assert b["sha"] == robot.sha256
    assert np.max(np.abs(b["wp"] * STEP - gait.waypoints)) <= TOL
    assert list(b["rp"].astype(bool)) == list(gait.rp)
    assert b["mask"] == sum(1 << i for i, v in enumerate(gait.rp) if v)
    assert b["phases"] == _expected_phases(gait)
    assert b["phases"]["group"] == [0, 1, 1, 0] and b["phases"]["sync"] == SYNC[gait.sync]
    assert b["table_crc"] == _table_crc(b["wp"], b["rp"], _phase_bytes(b["phases"]))
    assert b["id"].ravel().tolist() == list(range(1, 13)) and not b["channel"].any()


def test_binary_with_calibration_carries_it(tmp_path, robot):
    cal = Calibration(np.full((4, 3), 0.25), -np.ones((4, 3), dtype=int), robot.reference())
    cal_path = cal.save(tmp_path / "cal.yaml")
    out = tmp_path / "gait.bin"
    _export(tmp_path, "rotation-dynamic", "--format", "bin", "--out", str(out), "--calibration",
            str(cal_path))
    b = _parse_binary(out.read_bytes())
    gait = load_gait(packaged_gait("rotation-dynamic"), robot)
    assert b["flags"] == 3  # servo angles, calibration block present
    assert np.max(np.abs(b["wp"] * STEP - (0.25 - gait.waypoints))) <= TOL
    assert np.all(b["offset"] == 2500) and np.all(b["sign"] == -1)
    assert b["phases"] == _expected_phases(gait)  # after the calibration block


def test_binary_of_a_crawl_carries_its_phases(tmp_path, crawl):
    out = tmp_path / "gait.bin"
    _export(tmp_path, str(crawl.source), "--out", str(out))
    b = _parse_binary(out.read_bytes())
    assert b["k"] == 36 and b["flags"] == 0 and b["name"] == crawl.name
    assert b["phases"] == _expected_phases(crawl)
    assert b["phases"]["groups"] == 4 and b["phases"]["group"] == [1, 3, 0, 2]
    assert b["phases"]["sync"] == 2 and b["phases"]["motion"] == 1
    assert b["table_crc"] == _table_crc(b["wp"], b["rp"], _phase_bytes(b["phases"]))


def test_the_table_crc_covers_the_phases(robot, crawl):
    """Same waypoints and rp, another lift-off rule or motion: another table CRC."""
    base = fixed_gait(crawl, robot).crc32
    assert fixed_gait(crawl.with_waypoints(crawl.waypoints, sync="pair"), robot).crc32 != base
    assert fixed_gait(crawl.with_waypoints(crawl.waypoints, motion="joints"),
                      robot).crc32 != base


def test_a_flipped_byte_breaks_the_file_crc(tmp_path):
    out = tmp_path / "gait.bin"
    _export(tmp_path, "rotation-dynamic", "--out", str(out))
    data = bytearray(out.read_bytes())
    data[HEADER.size + 5] ^= 0x01
    (file_crc,) = struct.unpack_from("<I", data, len(data) - 4)
    assert file_crc != zlib.crc32(bytes(data[:-4]))


def test_out_of_range_servo_angle_names_leg_waypoint_joint(tmp_path, robot, capsys):
    offset = np.zeros((4, 3))
    offset[2, 2] = 2.0  # RL q3 = 1.6 + 2.0 rad: beyond int16 counts of 1e-4 rad (3.2767)
    cal_path = Calibration(offset, np.ones((4, 3), dtype=int), robot.reference()).save(
        tmp_path / "cal.yaml")
    out = tmp_path / "gait.h"
    code = main(["export", "rotation-dynamic", "--out", str(out), "--calibration",
                 str(cal_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and not out.exists()
    assert "leg RL, waypoint 0, joint q3" in err[0] and "int16" in err[0]


def test_out_of_range_model_angle_is_refused(robot):
    wp = np.zeros((4, 4, 3))
    wp[..., 2] = 1.0
    wp[1, 3, 0] = 3.5  # no joint-limit check here (no robot given to make_gait)
    gait = make_gait("wide", "sprint", [True, True, False, False], wp)
    with pytest.raises(UserError, match=r"leg FR, waypoint 3, joint q1: model angle = 3\.5"):
        fixed_gait(gait, robot)


def test_format_from_suffix_or_one_line_error(tmp_path, capsys):
    code = main(["export", "rotation-dynamic", "--out", str(tmp_path / "gait.txt")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--format" in err[0]
    _export(tmp_path, "rotation-dynamic", "--out", str(tmp_path / "gait.h"))
    assert "#define ROTATION_DYNAMIC_K 7" in (tmp_path / "gait.h").read_text()


def test_servo_map_with_two_channels_is_exported(tmp_path, robot):
    text = (GAITS / "robot.yaml").read_text()
    text = text.replace("can0: {bitrate: 1000000}", "can0: {bitrate: 1000000}\n    can1: {}")
    text = text.replace("RL: [[can0, 7], [can0, 8], [can0, 9]]",
                        "RL: [[can1, 21], [can1, 22], [can1, 23]]")
    two = tmp_path / "robot.yaml"
    two.write_text(text)
    out = tmp_path / "gait.bin"
    _export(tmp_path, "rotation-dynamic", "--out", str(out), "--robot", str(two))
    b = _parse_binary(out.read_bytes())
    assert b["channel"].tolist() == [[0, 0, 0], [0, 0, 0], [1, 1, 1], [0, 0, 0]]
    assert b["id"][2].tolist() == [21, 22, 23]
    assert b["sha"] == robot.sha256  # wiring is not part of the model's hash


def test_long_gait_name_is_refused_by_the_binary(robot):
    gait = load_gait(packaged_gait("rotation-dynamic"), robot)
    long = fixed_gait(gait.with_waypoints(gait.waypoints, name="x" * 32), robot)
    with pytest.raises(UserError, match="at most 31"):
        to_binary(long)
