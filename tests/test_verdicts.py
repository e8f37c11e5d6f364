"""Issue 26: every command that measures ends with one verdict line, from the thresholds
that gate it, and its exit code follows it; warnings repeated per servo are one line.

The runs are on simulated time (``hil/ideal.py``'s ideal servos, with its seeded missing
replies and clock jumps), so every figure is the same on every machine.
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_tools.runtime.loop import EXIT_FAULT, EXIT_OK, EXIT_PREFLIGHT, RuntimeSettings
from firmware_tools.runtime.plausibility import emulated_bounds
from firmware_tools.runtime.summary import ServoWarning, fold_warnings
from tests.test_runtime import ideal_run, move_ticks


def verdict(summary) -> str:
    """The summary's last line, which is its verdict."""
    last = summary.format().splitlines()[-1]
    assert last == summary.verdict() and last.startswith("verdict: ")
    return last


def missing(fraction: float, joints=range(12)):
    def setup(servos, rt):
        for j in joints:
            servos.inject(j, "missing", fraction=fraction, seed=j)
    return setup


# ------------------------------------------------------------------------- run

def test_a_clean_run_passes_and_says_against_what(robot, trot_sprint):
    summary, _, _ = ideal_run(robot, trot_sprint, RuntimeSettings(cycles=2))
    assert summary.exit_code == EXIT_OK
    assert verdict(summary) == (
        "verdict: PASS (exit 0): missed replies 0.0% (warning >1%, fault >10%), overruns "
        "0.0% (warning >1%, fault >10%), largest tracking error 0 mrad (fault >250 mrad for "
        "0.1 s)")


def test_missed_replies_between_the_warning_and_the_fault_pass_with_a_warning(robot,
                                                                               trot_sprint):
    summary, _, _ = ideal_run(robot, trot_sprint, RuntimeSettings(cycles=2), missing(0.5, [7]))
    frac = summary.missed_replies / (12 * summary.ticks)
    assert 0.01 < frac < 0.10
    assert summary.exit_code == EXIT_OK
    line = verdict(summary)
    assert line.startswith("verdict: PASS WITH WARNINGS (exit 0): ")
    assert f"missed replies {frac:.1%} (warning >1%, fault >10%)" in line
    assert f"missed replies: {frac:.1%} of the run, above the warning level 1%" in \
        summary.format()


def test_missed_replies_above_the_fault_threshold_are_a_fault_exit_3(robot, trot_sprint):
    summary, servos, _ = ideal_run(robot, trot_sprint, RuntimeSettings(cycles=2),
                                   missing(0.15))
    frac = summary.missed_replies / (12 * summary.ticks)
    assert frac > 0.10 and summary.stop.startswith("controlled stop")  # the run completed
    assert summary.exit_code == EXIT_FAULT
    assert verdict(summary) == (f"verdict: FAULT (exit 3): missed replies: {frac:.1%} of the "
                                "run, above the fault threshold 10% (runtime section of the "
                                "robot description)")
    assert servos.last_frames() == ["exit"] * 12


def test_the_emulated_bus_says_its_fault_threshold_is_its_own(robot, trot_sprint):
    def setup(servos, rt):
        missing(0.15)(servos, rt)
        rt.bounds = emulated_bounds(rt.bounds)  # as `run --bus virtual` does

    summary, _, _ = ideal_run(robot, trot_sprint, RuntimeSettings(cycles=2), setup)
    frac = summary.missed_replies / (12 * summary.ticks)
    assert summary.exit_code == EXIT_OK
    line = verdict(summary)
    assert line.startswith("verdict: PASS WITH WARNINGS (exit 0): ")
    assert (f"missed replies {frac:.1%} (warning >1%, fault >50%: the emulated bus's; 10% on "
            "a real one)") in line


@pytest.mark.parametrize(("left", "word", "code"), [(16, "PASS WITH WARNINGS", EXIT_OK),
                                                     (100, "FAULT", EXIT_FAULT)])
def test_overruns_are_judged_over_the_whole_run(robot, trot_sprint, left, word, code):
    """The clock jumps 2.5 periods ``left`` ticks before the end: every tick from there on
    is an overrun (test_runtime.test_overrun_streak_is_a_safe_stop), the streak fault
    set out of reach, so only the whole run's fraction judges them."""
    s = RuntimeSettings(cycles=2, overrun_streak=10**6)
    n = ideal_run(robot, trot_sprint, s)[0].ticks
    summary, _, _ = ideal_run(robot, trot_sprint, s,
                              lambda sv, rt: sv.jump(move_ticks(s) + n - left, 2.5),
                              realtime=True)
    frac = summary.overruns / summary.ticks
    assert summary.ticks == n and summary.overruns in (left, left + 1)
    assert summary.exit_code == code
    line = verdict(summary)
    assert line.startswith(f"verdict: {word} (exit {code})")
    if code == EXIT_OK:
        assert f"overruns {frac:.1%} (warning >1%, fault >10%)" in line
    else:
        assert f"overruns: {frac:.1%} of the run, above the fault threshold 10%" in line


def test_a_tracking_fault_is_the_verdict(robot, trot_sprint):
    s = RuntimeSettings(cycles=2, track_tol=0.04, track_time=0.05)
    summary, _, _ = ideal_run(robot, trot_sprint, s,
                              lambda sv, rt: sv.inject(2, "stuck", at=move_ticks(s) + 5))
    assert summary.exit_code == EXIT_FAULT
    assert verdict(summary) == "verdict: FAULT (exit 3): tracking error of FL q3 above 0.04 " \
        "rad for 0.05 s"


def test_a_refused_preflight_is_the_verdict(robot, trot_sprint):
    summary, _, _ = ideal_run(robot, trot_sprint, RuntimeSettings(cycles=1),
                              lambda sv, rt: sv.inject(4, "dead"))
    assert summary.exit_code == EXIT_PREFLIGHT
    line = verdict(summary)
    assert line.startswith("verdict: REFUSED (exit 4): pre-flight: no reply from FR q2")
    assert line.endswith("; nothing moved")


# ------------------------------------------------------------ per-servo folding

def test_servos_that_answered_again_are_one_line_with_a_count(robot, trot_sprint):
    summary, _, _ = ideal_run(robot, trot_sprint, RuntimeSettings(cycles=2), missing(0.3))
    resumed = [w for w in summary.warnings if isinstance(w, ServoWarning)]
    assert len(resumed) == 12  # each servo fell silent for 3 ticks or more, then answered
    shown = [ln.strip() for ln in summary.format().splitlines()]
    (line,) = [ln for ln in shown if "answered again" in ln]
    worst = max(w.rank for w in resumed)
    assert line.startswith("answered again after missing replies: 12 servos (FL q1 after ")
    assert ", …): their replies may be up to " in line and line.endswith(
        f"{worst:g} periods late")
    assert len(line) < 200


def test_fold_keeps_a_single_servos_warning_and_other_warnings_as_they_are():
    one = ServoWarning("servo FR q2 (id 5 on can0) at 75 °C, above 70 °C",
                       what="servos above 70 °C", detail="FR q2 75 °C", rank=75, joint=4)
    assert fold_warnings(["note", one]) == ["note", str(one)]
    two = ServoWarning("servo FL q1 (id 1 on can0) at 80 °C, above 70 °C",
                       what="servos above 70 °C", detail="FL q1 80 °C",
                       tail="the hottest at {rank:.0f} °C", rank=80, joint=0)
    assert fold_warnings([one, "note", two]) == [
        "servos above 70 °C: 2 servos (FL q1 80 °C, FR q2 75 °C): the hottest at 80 °C", "note"]


# --------------------------------------------------------------------- physics

def test_physics_passes_a_gait_that_meets_the_rule_and_exits_0(capsys):
    from firmware_tools.cli import main

    assert main(["physics", "trot-rotation", "--cycles", "1", "--evaluator", "fast"]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("verdict: PASS (exit 0): speed +0.")
    assert "of the model's (pass >=70%); flight 0.0% (pass <=2.0%)" in last


def test_physics_fails_on_the_robots_own_bounds(tmp_path, capsys):
    """The same run against a robot whose physics: bounds it breaks: FAIL, exit 1."""
    import yaml

    from firmware_tools.cli import main
    from tests.conftest import GAITS

    data = yaml.safe_load((GAITS / "robot.yaml").read_text())
    data["physics"] = {"max_flight": 0.02, "max_outside_support": 0.0001}
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    import json

    assert main(["physics", "trot-sprint", "--robot", str(path), "--cycles", "1",
                 "--evaluator", "fast", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"]["passed"] is False
    assert out["verdict"]["line"].startswith("verdict: FAIL (exit 1): not static walking; ")
    assert "(pass <=0.0%)" in out["verdict"]["line"]


# ------------------------------------------------------------------ robustness

def hopping_report(gait, static_ok=False, n=8):
    """A report on ``gait`` whose random robots walk at 93-97 % of the model's speed;
    ``static_ok=False``: all of them break the static-walking rule."""
    from firmware_tools.physics.robustness import RobustnessReport
    from firmware_tools.runtime.settings import RuntimeSettings
    from firmware_tools.runtime.store import motion_sha256
    from tests.test_static_walking import _result

    rep = RobustnessReport(gait.name, gait.event, 20, 1, motion_sha256(gait),
                           reach_tol=RuntimeSettings().reach_tol)
    bad = {} if static_ok else dict(flight=0.12, loaded_0=0.12, static_ok=False,
                                    static_reason="no foot loaded 12.0% ...")
    rep.runs["random"] = [(f"r{i}", _result(event=gait.event, speed=0.2 * r, ratio=r, **bad))
                          for i, r in enumerate(np.linspace(0.93, 0.97, n))]
    return rep


def test_robustness_shows_the_measured_speeds_beside_the_rules_zeros(trot_sprint):
    rep = hopping_report(trot_sprint)
    b = rep.to_dict()["random"]
    assert b["speed_quantiles"]["p50"] == 0.0  # the stored, scored figure keeps its meaning
    assert b["measured_speed_quantiles"]["p50"] == pytest.approx(0.19)
    assert b["measured_ratio_quantiles"]["p10"] == pytest.approx(0.934)
    text = rep.format()
    assert ("speed as measured p10 0.187 p50 0.190 p90 0.193 m/s (93%-97% of the model's); "
            "scored (a fall, a fault or a static failure counts 0) p10 0.000 p50 0.000 p90 "
            "0.000 m/s") in text


def test_robustness_verdict_is_uploads_gate(trot_sprint, robot):
    from firmware_tools.runtime.store import gate_verdict

    passed, line = gate_verdict(hopping_report(trot_sprint).to_dict(), trot_sprint, robot, 0.7)
    assert passed is False
    assert line == ("verdict: FAIL (exit 1): upload's gate: success 0% of 8 random robots (no "
                    "fall or fault, static walking, >= 70 % of the model's speed), below "
                    "--min-success 70%; 8 of 8 break the static-walking rule; as measured the "
                    "median robot walks at 0.190 m/s (95% of the model's)")
    passed, line = gate_verdict(hopping_report(trot_sprint, static_ok=True).to_dict(),
                                trot_sprint, robot, 0.7)
    assert passed is True and line.startswith("verdict: PASS (exit 0): upload's gate: success "
                                              "100% of 8 random robots")
    passed, line = gate_verdict({"cycles": 20, "seed": 1}, trot_sprint, robot, 0.7)
    assert passed is None and line.startswith("verdict: NOT JUDGED (exit 0): no random robots")


def test_an_old_report_without_measured_speeds_is_still_read(robot):
    """A report stored before the measured speeds were (the shipped gaits carry one):
    read as before, its scored speeds labelled as such."""
    from firmware_tools.model.gait import load_gait
    from firmware_tools.runtime.store import stored_robustness
    from tests.conftest import GAITS

    rob = stored_robustness(load_gait(GAITS / "sprint-dynamic.yaml", robot), robot)
    assert rob.runs == 32 and rob.success == 0.0
    assert "scored (a fall, a fault or a static failure counts 0) p10 0.000" in rob.summary
    assert "no measured speeds in this report (made before they were stored)" in rob.summary


def test_robustness_cli_exits_by_its_verdict(capsys):
    from firmware_tools.cli import main

    code = main(["robustness", "trot-sprint", "--cycles", "1", "--random", "1", "--tiny", "0",
                 "--long", "0", "--workers", "1"])
    out = capsys.readouterr().out.splitlines()
    assert code == 1 and out[-1].startswith("verdict: FAIL (exit 1): upload's gate: success 0%")
    assert any("speed as measured p10 0.0" in ln for ln in out)
    assert main(["robustness", "trot-sprint", "--cycles", "1", "--random", "1", "--tiny", "0",
                 "--long", "0", "--workers", "1", "--min-success", "0"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("verdict: PASS (exit 0)")


# ------------------------------------------------------------------- calibrate

def test_calibrate_verdict_follows_the_residual_tolerance(tmp_path, robot, capsys):
    """On the emulated robot (its operator places each foot within --placement-noise):
    within --residual-tol a PASS, exit 0, the file written; the same placement against a
    tolerance it breaks a FAIL, exit 1, nothing written; --verify judges the same way."""
    from firmware_tools.calibration.file import random_mounting
    from firmware_tools.cli import main

    truth = tmp_path / "T.yaml"
    random_mounting(np.random.default_rng(11), robot).save(truth)
    out = tmp_path / "C.yaml"
    base = ["calibrate", "--bus", "virtual", "--emulator-truth", str(truth), "--samples", "2"]
    assert main([*base, "--out", str(out)]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("verdict: PASS (exit 0): largest foot residual ")
    assert "within --residual-tol 3.0 mm; smallest sign margin " in last and out.exists()
    strict = tmp_path / "S.yaml"
    assert main([*base, "--out", str(strict), "--placement-noise", "5",
                 "--residual-tol", "0.5"]) == 1
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("verdict: FAIL (exit 1): ") and "exceeds 0.5 mm" in last
    assert last.endswith("; nothing written") and not strict.exists()
    assert main([*base, "--verify", str(out), "--placement-noise", "5",
                 "--residual-tol", "0.5"]) == 1
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("verdict: FAIL (exit 1): largest foot residual ")
    assert "above --residual-tol 0.5 mm" in last


# ---------------------------------------------------------------------- arming

class Stdin:
    """stdin as a test wants it: a terminal or not (the answers come from ``input``)."""

    def __init__(self, tty: bool) -> None:
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


@pytest.fixture
def opened(monkeypatch):
    """The bus is never opened: each command's ``open_bus`` records that it would have been
    (the command got past its arming) and stops there, in one line."""
    import contextlib

    from firmware_tools.io.errors import UserError

    calls = []

    @contextlib.contextmanager
    def fake(args, robot, *a, **k):
        calls.append(args.bus)
        raise UserError("the test stops here: the bus would open now")
        yield  # pragma: no cover

    for mod in ("run", "servos", "calibrate"):
        monkeypatch.setattr(f"firmware_tools.cli.{mod}.open_bus", fake)
    return calls


def answer(monkeypatch, tty: bool, text: str | None = None) -> list[str]:
    import builtins
    import sys

    prompts = []

    def fake_input(prompt=""):
        prompts.append(prompt)
        if text is None:
            raise EOFError
        return text

    monkeypatch.setattr(sys, "stdin", Stdin(tty))
    monkeypatch.setattr(builtins, "input", fake_input)
    return prompts


REAL = ["--bus", "can", "--interface", "virtual", "--channel", "can0=ft-nobody"]


@pytest.fixture
def arming(tmp_path, robot):
    """A gait that passes upload's gate, a calibration, and the three commands on a real
    bus (python-can's virtual interface stands for the adapter; nothing is opened)."""
    from firmware_tools.calibration.file import random_mounting
    from tests.test_upload import with_report

    cal = tmp_path / "C.yaml"
    random_mounting(np.random.default_rng(3), robot).save(cal)
    gait = with_report(tmp_path, robot)
    return {
        "run": ["run", str(gait), "--calibration", str(cal), "--cycles", "2", *REAL],
        "jog": ["servos", "jog", "FL.q2", "--by", "0.05", "--calibration", str(cal), *REAL],
        "calibrate": ["calibrate", "--out", str(tmp_path / "new.yaml"), *REAL],
    }


SHOWN = {"run": ["about to move the robot on a real bus: gait 'rob' (rotation, a gait file: ",
                 "at 200 Hz for 2 cycles", "calibration ", "C.yaml", "robustness (20 cycles "
                 "per run): random 8 robots: success 75%"],
         "jog": ["about to move FL q2 (id 2 on can0) on a real bus: by +0.05 rad (model "
                 "angle) at 0.3 rad/s", "then released", "C.yaml", "200 Hz"],
         "calibrate": ["about to calibrate legs FL,FR,RL,RR, writing ", "new.yaml",
                       "every servo is set limp"]}
WHO = {"run": "run", "jog": "servos jog", "calibrate": "calibrate"}


@pytest.mark.parametrize("command", ["run", "jog", "calibrate"])
def test_a_real_bus_asks_before_anything_moves(monkeypatch, capsys, arming, opened, command):
    from firmware_tools.cli import main

    prompts = answer(monkeypatch, tty=True, text="no")
    assert main(arming[command]) == 2
    out, err = capsys.readouterr()
    assert not opened and len(prompts) == 1 and prompts[0].startswith("Type yes to ")
    for words in SHOWN[command]:
        assert words in out, (words, out)
    assert err.strip().splitlines()[-1].startswith(f"{WHO[command]}: not armed: nothing moved")
    answer(monkeypatch, tty=True, text="yes")
    assert main(arming[command]) == 2 and opened == ["can"]  # on to the bus
    capsys.readouterr()


@pytest.mark.parametrize("command", ["run", "jog"])
def test_a_real_bus_with_no_terminal_refuses_in_one_line(monkeypatch, capsys, arming, opened,
                                                         command):
    from firmware_tools.cli import main

    prompts = answer(monkeypatch, tty=False)
    assert main(arming[command]) == 2
    out, err = capsys.readouterr()
    assert not opened and not prompts and out == ""
    (line,) = err.strip().splitlines()
    assert line == (f"firmware-tools {arming[command][0]}: error: {WHO[command]}: no terminal "
                    "to confirm on: nothing moved; add --yes to go on without asking")


def test_calibrate_with_no_terminal_refuses_as_before(monkeypatch, capsys, arming, opened):
    """calibrate needs a person at the terminal to place the legs, --yes or not."""
    from firmware_tools.cli import main

    answer(monkeypatch, tty=False)
    assert main([*arming["calibrate"], "--yes"]) == 2
    assert "calibration needs an operator at a terminal" in capsys.readouterr().err
    assert not opened


@pytest.mark.parametrize("command", ["run", "jog", "calibrate"])
def test_yes_goes_on_without_asking_and_still_shows_what_moves(monkeypatch, capsys, arming,
                                                              opened, command):
    from firmware_tools.cli import main

    prompts = answer(monkeypatch, tty=command == "calibrate")
    assert main([*arming[command], "--yes"]) == 2 and opened == ["can"] and not prompts
    out = capsys.readouterr().out
    assert SHOWN[command][0] in out


@pytest.mark.parametrize("command", ["run", "jog", "calibrate"])
def test_the_virtual_bus_never_asks(monkeypatch, capsys, arming, opened, command):
    from firmware_tools.cli import main

    prompts = answer(monkeypatch, tty=False)
    argv = [a for a in arming[command] if a not in REAL] + ["--bus", "virtual"]
    assert main(argv) == 2 and opened == ["virtual"] and not prompts
    assert "about to" not in capsys.readouterr().out


# ------------------------------------------------------------- run FILE's gate

def test_run_file_applies_uploads_gate(monkeypatch, capsys, tmp_path, robot, arming, opened):
    """A gait file is held to upload's gate: one that passes goes on, one whose report is
    below the threshold or that has none is refused in one line naming run --force, and
    --force plays it with a warning."""
    from firmware_tools.cli import main
    from tests.conftest import GAITS
    from tests.test_upload import with_report

    answer(monkeypatch, tty=False)
    cal = arming["run"][arming["run"].index("--calibration") + 1]
    base = ["--calibration", cal, "--cycles", "1", "--bus", "virtual"]
    assert main(["run", arming["run"][1], *base]) == 2 and opened == ["virtual"]  # passes
    capsys.readouterr()
    low = with_report(tmp_path, robot, success=0.5, name="low")
    bare = GAITS / "trot-sprint.yaml"
    for path, words in ((low, "success 50% of 8 random robots at 70 % of the model's speed, "
                               "below the threshold 70% (--min-success) (no fall or fault, "
                               "static walking, >= 70 % of the model's speed): make it walk on "
                               "more robots: optimise --fitness robust --static graded --from "
                               "low; or run --force"),
                        (bare, "no robustness report (evaluation.robustness)")):
        assert main(["run", str(path), *base]) == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert words in line and "run --force" in line and len(opened) == 1
    assert main(["run", str(low), *base, "--force"]) == 2 and len(opened) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("warning: running with --force: robustness (20 cycles per run): ")
    assert "below the threshold 70%" in err[0]


def test_force_is_for_a_file(tmp_path, robot, capsys, arming):
    from firmware_tools.cli import main

    cal = arming["run"][arming["run"].index("--calibration") + 1]
    store = tmp_path / "store"
    assert main(["upload", arming["run"][1], "--calibration", cal, "--store", str(store)]) == 0
    capsys.readouterr()
    assert main(["run", "rob", "--store", str(store), "--calibration", cal, "--bus",
                 "virtual", "--force"]) == 2
    assert "--force is for a gait file: 'rob' is installed" in capsys.readouterr().err


def test_a_gated_file_runs_on_the_emulated_robot_and_exits_by_its_verdict(tmp_path, robot):
    """The whole path on the threaded emulator: its exit code is the one its verdict line
    says (the emulator's figures depend on the host's load, the agreement does not)."""
    import re
    import subprocess
    import sys

    from firmware_tools.calibration.file import random_mounting
    from tests.conftest import REPO_ROOT
    from tests.test_upload import with_report

    cal = tmp_path / "cal.yaml"
    random_mounting(np.random.default_rng(7), robot).save(cal)  # = --emulator-seed 7's truth
    res = subprocess.run([sys.executable, "-m", "firmware_tools", "run",
                          str(with_report(tmp_path, robot)), "--bus", "virtual",
                          "--emulator-seed", "7", "--calibration", str(cal), "--cycles", "1"],
                         capture_output=True, text=True, cwd=REPO_ROOT, timeout=120)
    last = res.stdout.strip().splitlines()[-1]
    m = re.match(r"verdict: [A-Z ]+ \(exit (\d)\)", last)
    assert m and int(m.group(1)) == res.returncode, res.stdout + res.stderr
    assert "controlled stop (completed 1 cycles)" in res.stdout or res.returncode
