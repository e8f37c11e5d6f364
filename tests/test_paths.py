"""Where things live: packaged data, the robot description's lookup order, the robot folder
(calibrations, gait store, jig) and ``firmware-tools init``.

conftest.py points ``XDG_DATA_HOME`` at a fresh temporary folder, so the per-user folder of
these tests is never the user's own."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from firmware_tools.calibration.file import default_calibration_path
from firmware_tools.calibration.jig import load_jig
from firmware_tools.cli import main
from firmware_tools.io import paths
from firmware_tools.io.errors import FileFormatError
from firmware_tools.model.robot import load_robot
from firmware_tools.runtime.store import default_store

PACKAGE_DATA = paths.packaged("robot.yaml").parent


@pytest.fixture
def empty_cwd(tmp_path, monkeypatch):
    """An empty current folder, no $FIRMWARE_TOOLS_ROBOT, a per-user folder of its own."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.delenv(paths.ENV_ROBOT, raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    return cwd


def write_robot(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "robot.yaml"
    p.write_text(paths.packaged("robot.yaml").read_text())
    return p


def test_the_tests_per_user_folder_is_a_temporary_one():
    # conftest.py set XDG_DATA_HOME: nothing a test writes lands in the user's own data folder
    assert paths.user_folder().is_relative_to(os.environ["XDG_DATA_HOME"])
    assert "ft-test-data-" in os.environ["XDG_DATA_HOME"]


def test_shipped_files_are_package_data():
    for name in ("robot", "jig", "trot-sprint", "trot-rotation", "sprint", "rotation",
                 "sprint-dynamic", "rotation-dynamic"):
        assert paths.packaged(f"{name}.yaml").is_file(), name
    assert PACKAGE_DATA.parent.name == "firmware_tools" and PACKAGE_DATA.name == "data"
    assert paths.packaged_gaits() == ["rotation", "rotation-dynamic", "sprint", "sprint-dynamic",
                                      "trot-rotation", "trot-sprint"]
    assert paths.is_packaged(paths.packaged("sprint.yaml"))
    assert not paths.is_packaged(None) and not paths.is_packaged(Path("robot.yaml"))


def test_gait_names_resolve_to_shipped_gaits_and_paths_stay_paths(empty_cwd):
    assert paths.gait_file("sprint") == paths.packaged_gait("sprint")
    assert paths.gait_file("trot-rotation") == paths.packaged("trot-rotation.yaml")
    assert paths.gait_file("sprint.yaml") == Path("sprint.yaml")  # a file name, even missing
    with pytest.raises(FileFormatError, match=r"^nothing: no such file, and no shipped gait "
                       r"of that name \(shipped: rotation, rotation-dynamic, sprint, "
                       r"sprint-dynamic, trot-rotation, trot-sprint\)"):
        paths.gait_file("nothing")
    (empty_cwd / "nothing").write_text("mine")  # unless there is such a file
    assert paths.gait_file("nothing") == Path("nothing")
    (empty_cwd / "sprint").write_text("mine")  # a file of that name never takes its place
    assert paths.gait_file("sprint") == paths.packaged_gait("sprint")
    assert paths.gait_file("./sprint") == Path("./sprint")  # unless asked for as a file


def test_without_any_robot_the_packaged_default_keeps_its_state_in_the_user_folder(empty_cwd):
    assert paths.robot_file() == paths.packaged("robot.yaml")
    robot = load_robot()
    assert paths.is_packaged(robot.source)
    mine = paths.user_folder()
    assert mine == empty_cwd.parent / "xdg" / "firmware-tools"
    assert robot.folder == mine  # never inside the installed package
    assert default_store(robot) == mine / "store"
    assert default_calibration_path(robot) == mine / "calibration" / "default.yaml"
    assert not default_store(robot).is_relative_to(PACKAGE_DATA.parent)


def test_the_user_folders_robot_beats_the_packaged_one(empty_cwd):
    mine = write_robot(paths.user_folder())
    assert paths.robot_file() == mine
    assert load_robot().folder == mine.parent


def test_the_environment_beats_the_user_folder_and_may_name_a_folder(empty_cwd, tmp_path,
                                                                     monkeypatch):
    write_robot(paths.user_folder())
    env_robot = write_robot(tmp_path / "env-bot")
    monkeypatch.setenv(paths.ENV_ROBOT, str(env_robot))
    assert paths.robot_file() == env_robot
    monkeypatch.setenv(paths.ENV_ROBOT, str(env_robot.parent))  # a robot folder
    assert paths.robot_file() == env_robot
    assert load_robot().folder == env_robot.parent.resolve()
    monkeypatch.setenv(paths.ENV_ROBOT, "")  # empty: as if unset
    assert paths.robot_file() == paths.user_folder() / "robot.yaml"


def test_the_current_folders_robot_beats_the_environment(empty_cwd, tmp_path, monkeypatch):
    monkeypatch.setenv(paths.ENV_ROBOT, str(write_robot(tmp_path / "env-bot")))
    here = write_robot(empty_cwd)
    assert paths.robot_file() == here
    robot = load_robot()
    assert robot.folder == empty_cwd.resolve()
    assert default_store(robot) == empty_cwd.resolve() / "store"


def test_an_explicit_robot_beats_everything(empty_cwd, tmp_path, monkeypatch):
    write_robot(empty_cwd)
    monkeypatch.setenv(paths.ENV_ROBOT, str(write_robot(tmp_path / "env-bot")))
    other = write_robot(tmp_path / "other")
    assert paths.robot_file(other) == other
    assert paths.robot_file(str(other.parent)) == other  # a robot folder
    missing = tmp_path / "none" / "robot.yaml"
    assert paths.robot_file(missing) == missing  # for the reader's "no such file"


def test_a_robot_folders_jig_replaces_the_packaged_jig(empty_cwd, robot):
    assert paths.jig_file(None) == paths.packaged("jig.yaml")
    assert paths.jig_file(paths.packaged("robot.yaml")) == paths.packaged("jig.yaml")
    here = write_robot(empty_cwd)
    assert paths.jig_file(here) == paths.packaged("jig.yaml")  # none in the folder yet
    (empty_cwd / "jig.yaml").write_text(paths.packaged("jig.yaml").read_text())
    assert paths.jig_file(here) == empty_cwd.resolve() / "jig.yaml"
    assert load_jig(None, load_robot()).source == empty_cwd.resolve() / "jig.yaml"


# ------------------------------------------------------------------ firmware-tools init


def test_init_writes_a_robot_folder_that_works(empty_cwd, tmp_path, capsys, robot):
    folder = tmp_path / "bot"
    assert main(["init", str(folder)]) == 0
    out = capsys.readouterr().out
    assert f"wrote robot folder {folder}" in out and "next:" in out
    assert sorted(p.name for p in folder.iterdir()) == ["README.md", "jig.yaml", "robot.yaml"]
    text = (folder / "robot.yaml").read_text()
    assert text.startswith("# This robot's description")
    assert text.endswith(paths.packaged("robot.yaml").read_text())
    readme = (folder / "README.md").read_text()
    for words in ("robot.yaml", "jig.yaml", "calibration/", "store/", "firmware-tools calibrate",
                  "firmware-tools upload", "firmware-tools evaluate sprint", str(folder)):
        assert words in readme, words
    # the copy is the same model as the default: the shipped gaits (made for it) still load
    mine = load_robot(folder)
    assert mine.canonical() == robot.canonical()
    assert load_jig(None, mine).source == folder.resolve() / "jig.yaml"
    assert main(["evaluate", "sprint", "--robot", str(folder / "robot.yaml")]) == 0
    assert "sprint: score +" in capsys.readouterr().out


def test_init_refuses_to_overwrite_without_force(tmp_path, capsys):
    folder = tmp_path / "bot"
    folder.mkdir()
    (folder / "jig.yaml").write_text("my own jig\n")
    assert main(["init", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "jig.yaml" in err[0] and "--force" in err[0], err
    assert "nothing written" in err[0]
    assert (folder / "jig.yaml").read_text() == "my own jig\n"
    assert not (folder / "robot.yaml").exists()  # all or nothing
    assert main(["init", str(folder), "--force"]) == 0
    assert (folder / "jig.yaml").read_text().startswith("# The calibration jig")
    assert (folder / "robot.yaml").is_file()


def test_init_on_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["init", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a folder" in err[0] and str(f) in err[0]
