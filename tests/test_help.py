"""Help texts say what the code does: every default a help text states is read back from
the help and compared with what the code uses (issue 26: `servos --speed` said 0.6 rad/s
after v_m became 3.0 and jog moved at 0.3; `jig --jig` said "the shipped one" while the
robot folder's jig was taken); each action of `servos` prints its own options."""

from __future__ import annotations

import re
import shutil

import pytest

from firmware_tools.cli import main
from firmware_tools.io.errors import UserError
from firmware_tools.io.paths import packaged, packaged_gaits


def raw_help(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


def help_text(capsys, *argv: str) -> str:
    """The help with argparse's line breaks undone (also those after a hyphen, which
    textwrap breaks at: ``sprint-`` / ``dynamic``)."""
    return re.sub(r"(\w)- (\w)", r"\1-\2", " ".join(raw_help(capsys, *argv).split()))


def listed_options(capsys, *argv: str) -> set[str]:
    """The options a help lists (each on its own line), not those its prose names."""
    return set(re.findall(r"^ {2}(--[\w-]+)", raw_help(capsys, *argv), re.M))


def figure(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, (pattern, text)
    return float(m.group(1))


def test_jog_help_states_the_defaults_jog_uses(capsys):
    from firmware_tools.cli._servotools import jog_options
    from firmware_tools.model.robot import DEFAULT_ROBOT_PATH, load_robot
    from firmware_tools.runtime.settings import RuntimeSettings

    text = help_text(capsys, "servos", "jog")
    robot = load_robot(DEFAULT_ROBOT_PATH)
    opts = jog_options(robot)  # what a jog on the shipped robot uses with no options
    frac = figure(r"--speed RAD/S reference speed \(default ([\d.]+)·v_m", text)
    speed = figure(r"·v_m: ([\d.]+) rad/s on the shipped robot", text)
    assert speed == pytest.approx(opts.speed) and frac * robot.v_m == pytest.approx(opts.speed)
    assert figure(r"motor\.v_m ([\d.]+);", text) == robot.v_m
    top = figure(r"at most ([\d.]+)·v_m\)", text)
    jog_options(robot, speed=top * robot.v_m)  # the most it allows ...
    with pytest.raises(UserError, match="--speed must be"):
        jog_options(robot, speed=top * robot.v_m * 1.001)  # ... and no more
    kp = figure(r"--kp KP position gain \(default ([\d.]+)·actuator\.run_kp", text)
    assert kp * robot.actuator.run_kp == pytest.approx(opts.kp)
    assert "--kd KD damping gain (default actuator.run_kd)" in text
    assert opts.kd == robot.actuator.run_kd
    assert figure(r"--tol RAD .*?\(default ([\d.]+) rad", text) == opts.tol
    assert figure(r"a gait's reach tolerance, ([\d.]+) rad", text) == RuntimeSettings().reach_tol
    assert figure(r"jog's loop rate \(([\d.]+) Hz\)", text) == opts.rate
    assert "default: release it at once" in text and opts.hold == 0.0


def test_servos_rate_and_watch_help_state_the_parser_defaults(capsys):
    from firmware_tools.cli import build_parser

    text = help_text(capsys, "servos")
    args = build_parser("servos").parse_args(["servos"])
    assert figure(r"jog's loop rate \(([\d.]+) Hz\)", text) == args.rate
    assert figure(r"seconds between refreshes \(([\d.]+);", text) == args.interval
    jog = build_parser("servos").parse_args(["servos", "--rate", "100", "jog", "FL.q2"])
    assert jog.rate == 100.0  # an option given before the action is kept


def test_servos_jog_and_zero_print_their_own_options(capsys):
    assert help_text(capsys, "servos", "jog").startswith("usage: firmware-tools servos jog ")
    assert "exit codes: 0 done" in help_text(capsys, "servos", "jog")
    assert help_text(capsys, "servos", "zero").startswith("usage: firmware-tools servos zero ")
    jog = listed_options(capsys, "servos", "jog")
    zero = listed_options(capsys, "servos", "zero")
    top = listed_options(capsys, "servos")
    shared = {"--robot", "--bus", "--interface", "--channel", "--can-log", "--emulator-truth",
              "--emulator-seed", "--calibration"}
    assert jog == shared | {"--by", "--to", "--speed", "--kp", "--kd", "--tol",
                            "--hold", "--rate", "--yes"}
    assert zero == shared | {"--yes"}
    assert top == shared | {"--rate", "--json", "--watch", "--interval", "--count"}


@pytest.mark.parametrize(("argv", "words"), [
    (["servos", "--by", "0.1"], "--by is for `servos jog`"),
    (["servos", "--yes"], "--yes is for `servos zero`"),
    (["servos", "jog"], "the following arguments are required: JOINT"),
])
def test_servos_options_out_of_place_are_one_line(capsys, argv, words):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and words in err[0], err


def test_jig_help_says_which_jig_is_taken_and_it_is(capsys, tmp_path):
    from firmware_tools.calibration.jig import DEFAULT_JIG_PATH, load_jig
    from firmware_tools.model.robot import load_robot

    for command in ("jig", "calibrate"):
        text = help_text(capsys, command)
        assert ("--jig FILE calibration jig (default: the robot folder's jig.yaml if it has "
                "one, else the shipped one)") in text, command
    folder = tmp_path / "bot"
    folder.mkdir()
    shutil.copy(packaged("robot.yaml"), folder / "robot.yaml")
    robot = load_robot(folder)
    assert load_jig(None, robot).source == DEFAULT_JIG_PATH  # no jig.yaml: the shipped one
    own = packaged("jig.yaml").read_text().replace("name: default", "name: mine", 1)
    assert own != packaged("jig.yaml").read_text()
    (folder / "jig.yaml").write_text(own)
    jig = load_jig(None, robot)
    assert jig.source == folder / "jig.yaml" and jig.name == "mine"  # the robot folder's


def test_evaluate_help_and_an_unknown_name_list_the_shipped_gaits(capsys, tmp_path,
                                                                  monkeypatch):
    shipped = packaged_gaits()
    assert "sprint" in shipped and "trot-rotation" in shipped
    text = help_text(capsys, "evaluate")
    assert f"a shipped gait by name ({', '.join(shipped)})" in text
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "nosuch"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("firmware-tools evaluate: error: nosuch: ")
    assert f"(shipped: {', '.join(shipped)})" in err[0]
    (tmp_path / "nosuch").write_text("x: 1\n")  # a file of that name is read as a file
    assert main(["evaluate", "nosuch"]) == 2
    assert "shipped:" not in capsys.readouterr().err


def test_replay_help_states_the_ports_it_uses(capsys):
    from firmware_tools.cli import build_parser

    text = help_text(capsys, "replay")
    args = build_parser("replay").parse_args(["replay", "x.rrd"])
    assert figure(r"HTTP port of the web viewer, on 127\.0\.0\.1 \((\d+)\)", text) == args.port
    assert figure(r"on 127\.0\.0\.1 \((\d+)\)\s*$", text) == args.grpc_port
