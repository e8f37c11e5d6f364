"""No input/output clash: every command refuses an output that is an input or another
output, or that cannot be written, before it starts work (and leaves the inputs as they
were)."""

from __future__ import annotations

import os

import pytest

from firmware_tools.calibration.file import Calibration
from firmware_tools.cli import main
from firmware_tools.io.errors import UserError
from firmware_tools.io.outputs import check_outputs
from tests.conftest import GAITS


def test_same_path_in_any_spelling_is_one_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    g = tmp_path / "g.yaml"
    g.write_text("x: 1\n")
    os.symlink(g, tmp_path / "link.yaml")
    os.link(g, tmp_path / "hard.yaml")
    for spelling in ("g.yaml", "./g.yaml", "sub/../g.yaml", str(g), "link.yaml", "hard.yaml"):
        with pytest.raises(UserError, match="is also the input GAIT"):
            check_outputs({"--log": spelling}, {"GAIT": "g.yaml"})
    with pytest.raises(UserError, match="--plot out.csv: is the same file as --history"):
        check_outputs({"--out": "o.yaml", "--history": "out.csv", "--plot": "./out.csv"})
    check_outputs({"--out": "o.yaml", "--history": "o.csv", "--log": None}, {"GAIT": None})


@pytest.mark.parametrize("make, words", [
    (lambda t: t / "folder", "is a directory; give a file name"),
    (lambda t: t / "file.txt" / "x.rrd", "Not a directory"),
    (lambda t: "/proc/x.rrd", "cannot write in the folder /proc"),
    (lambda t: "/dev/null", "is not a regular file"),
])
def test_unwritable_outputs(tmp_path, make, words):
    (tmp_path / "folder").mkdir()
    (tmp_path / "file.txt").write_text("a file, not a folder")
    with pytest.raises(UserError, match=words):
        check_outputs({"--log": make(tmp_path)})


def test_missing_folders_are_probed_at_the_nearest_existing_one(tmp_path):
    check_outputs({"--out": tmp_path / "new" / "deeper" / "g.yaml"})
    assert not (tmp_path / "new").exists()  # the check creates nothing
    assert list(tmp_path.iterdir()) == []  # and leaves no probe behind


@pytest.fixture
def rig(tmp_path, robot):
    g = tmp_path / "g.yaml"
    g.write_bytes((GAITS / "trot-sprint.yaml").read_bytes())
    cal = tmp_path / "cal.yaml"
    Calibration.identity(robot).save(cal)
    return tmp_path, g, cal


def refused(capsys, argv, words, *unchanged):
    before = [p.read_bytes() for p in unchanged]
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert [p.read_bytes() for p in unchanged] == before


def test_optimise_outputs(rig, capsys):
    tmp, g, _ = rig
    base = ["optimise", "--event", "sprint", "--generations", "1", "--population", "4",
            "--quiet", "--from", g]
    refused(capsys, [*base, "--out", g], "--out", g)
    refused(capsys, [*base, "--out", tmp / "o.yaml", "--history", g],
            "--history", g)
    refused(capsys, [*base, "--out", tmp / "o.yaml", "--plot", tmp / "o.yaml"],
            "--plot", g)
    refused(capsys, [*base, "--out", tmp / "o.yaml", "--log", tmp / "o.history.csv"],
            "--log")
    assert not (tmp / "o.yaml").exists()


def test_simulate_and_physics_log_over_the_gait(rig, capsys):
    tmp, g, _ = rig
    refused(capsys, ["simulate", g, "--log", g], "--log", g)
    refused(capsys, ["physics", g, "--log", g, "--cycles", "1"], "--log", g)
    refused(capsys, ["simulate", g, "--log", tmp], "is a directory", g)


def test_run_outputs(rig, capsys, robot):
    from tests.test_upload import with_report

    tmp, _, cal = rig
    g = with_report(tmp, robot, name="g")  # passes upload's gate: `run FILE` applies it
    base = ["run", g, "--bus", "virtual", "--calibration", cal, "--cycles", "1"]
    refused(capsys, [*base, "--log", g], "is also the input GAIT", g)
    refused(capsys, [*base, "--log", tmp / "f", "--can-log", tmp / "f"],
            "--can-log", g)
    refused(capsys, [*base, "--can-log", cal], "is also the input --calibration", cal)
    assert not (tmp / "f").exists()


def test_calibrate_outputs_fail_before_calibrating(rig, capsys):
    tmp, _, cal = rig
    base = ["calibrate", "--bus", "virtual"]
    refused(capsys, [*base, "--out", tmp], "--out", cal)  # a folder: before any prompt
    refused(capsys, [*base, "--verify", cal, "--out", cal], "is also the input --verify", cal)
    refused(capsys, [*base, "--emulator-truth", cal, "--out", cal],
            "is also the input --emulator-truth", cal)
    refused(capsys, [*base, "--out", tmp / "c.yaml", "--can-log", tmp / "c.yaml"],
            "--can-log")


def test_trot_and_servos_outputs(rig, capsys):
    tmp, _, cal = rig
    robot = tmp / "robot.yaml"
    robot.write_bytes((GAITS / "robot.yaml").read_bytes())
    refused(capsys, ["trot", "--out", robot, "--robot", robot], "is also the input --robot",
            robot)
    refused(capsys, ["servos", "--bus", "virtual", "--can-log", cal, "--emulator-truth", cal],
            "is also the input --emulator-truth", cal)


def test_jig_and_export_outputs(rig, capsys):
    tmp, g, cal = rig
    refused(capsys, ["export", g, "--out", g, "--format", "c"], "is also the input GAIT", g)
    refused(capsys, ["export", g, "--out", cal, "--format", "c", "--calibration", cal],
            "is also the input --calibration", cal)
    refused(capsys, ["jig", "--out", tmp], "is a directory")
