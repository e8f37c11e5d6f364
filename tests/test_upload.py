"""upload: one test per refusal reason; a refused gait leaves the store as it was.

The shipped gaits carry a robustness report that the static-walking rule fails, so
installing one needs --force."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from firmware_tools.calibration.file import Calibration
from tests.conftest import GAITS, REPO_ROOT  # noqa: F401
from tests.test_cli import cli


@pytest.fixture
def setup(tmp_path, robot):
    cal = tmp_path / "cal.yaml"
    Calibration.identity(robot).save(cal)
    store = tmp_path / "store"
    res = cli("upload", str(GAITS / "trot-sprint.yaml"), "--calibration", str(cal), "--store",
              str(store), "--force")
    assert res.returncode == 0, res.stderr
    return tmp_path, cal, store


def snapshot(store):
    return {p.name: p.read_bytes() for p in sorted(store.iterdir())}


def refused(setup, data_or_path, words, calibration=None, options=()):
    tmp, cal, store = setup
    before = snapshot(store)
    if isinstance(data_or_path, dict):
        path = tmp / "g.yaml"
        path.write_text(yaml.safe_dump(data_or_path))
    else:
        path = data_or_path
    res = cli("upload", str(path), "--calibration", str(calibration or cal), "--store",
              str(store), *options)
    assert res.returncode == 2, res.stdout
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert snapshot(store) == before


def gait_data(name="trot-sprint"):
    return yaml.safe_load((GAITS / f"{name}.yaml").read_text())


def test_installs_and_lists(setup):
    tmp, cal, store = setup
    res = cli("upload", str(GAITS / "sprint-dynamic.yaml"), "--calibration", str(cal), "--store",
              str(store), "--force")
    assert res.returncode == 0
    res = cli("upload", "--list", "--store", str(store))
    score = gait_data("sprint-dynamic")["evaluation"]["score"]
    assert "trot-sprint" in res.stdout and "sprint-dynamic " in res.stdout
    assert f"{score:+.4f}" in res.stdout.splitlines()[0]  # sprint's own line, with its score
    assert (store / "sprint-dynamic.yaml").read_bytes() == \
        (GAITS / "sprint-dynamic.yaml").read_bytes()


def test_refuses_an_invalid_file(setup):
    d = gait_data()
    d["rp"] = [True] * 7
    refused(setup, d, "rp: needs at least one false")


def test_refuses_a_gait_for_another_geometry(setup):
    d = gait_data()
    d["robot"]["sha256"] = "a" * 64
    d["robot"]["geometry_sha256"] = "a" * 64
    refused(setup, d, "robot.geometry_sha256: made for robot")


def test_refuses_a_gait_without_a_robot_hash(setup):
    d = gait_data()
    del d["robot"]
    refused(setup, d, "robot: missing, so it cannot be shown to be made for this robot")


def test_refuses_a_waypoint_outside_the_joint_limits(setup):
    d = gait_data()
    d["legs"]["RR"][2][2] = 2.9
    refused(setup, d, "legs.RR[2][2]: q3 = 2.9 outside its joint limits")


def test_refuses_a_gait_invalid_in_the_simulator(setup):
    d = gait_data()
    for leg in ("FR", "RL"):
        d["legs"][leg][5][1] = 1.2
        d["legs"][leg][6][1] = 1.2
    refused(setup, d, "not valid in the simulator: swing foot below stance feet")


def test_refuses_setpoints_the_actuator_cannot_encode(setup, robot):
    tmp, _, _ = setup
    cal = Calibration(np.full((4, 3), 12.0), np.ones((4, 3), dtype=int), robot.reference())
    far = tmp / "far.yaml"
    cal.save(far)
    refused(setup, GAITS / "trot-sprint.yaml",
            "through the calibration, outside the actuator's encodable range", calibration=far)


def test_refuses_a_calibration_for_another_robot(setup, robot):
    tmp, _, _ = setup
    d = Calibration.identity(robot).to_dict()
    d["robot"]["calibration_sha256"] = "b" * 64
    other = tmp / "other-cal.yaml"
    other.write_text(yaml.safe_dump(d))
    refused(setup, GAITS / "trot-sprint.yaml", "robot.calibration_sha256: made for robot",
            calibration=other)


def test_installs_a_shipped_gait_by_name(setup):
    tmp, cal, store = setup
    res = cli("upload", "rotation", "--calibration", str(cal), "--store", str(store), "--force")
    assert res.returncode == 0, res.stderr
    assert (store / "rotation.yaml").read_bytes() == (GAITS / "rotation.yaml").read_bytes()


# ------------------------------------------------------------------ the robustness gate


def with_report(tmp, robot, success=0.75, runs=8, name="rob", **changes):
    """trot-rotation with a hand-made robustness report (``changes`` edit it)."""
    from firmware_tools.model.gait import load_gait
    from firmware_tools.runtime.store import motion_sha256

    d = gait_data("trot-rotation")
    d["name"] = name
    gait = load_gait(GAITS / "trot-rotation.yaml", robot)
    rep = {"cycles": 20, "seed": 1, "motion_sha256": motion_sha256(gait), "reach_tol": 0.05,
           "random": {"runs": runs, "success_50": 1.0, "success_70": success, "falls": 0,
                      "faults": 0, "static_failures": 0,
                      "speed_quantiles": {"p10": 0.41, "p20": 0.43, "p50": 0.47, "p90": 0.5}},
           "fixed": {"runs": 17, "success_70": 0.5},
           "long": {"cycles": 60, "ratio": 0.81, "fell": False, "yaw_deg": 2.0,
                    "reason": None}}
    for k, v in changes.items():
        if v is None:
            rep.pop(k)
        else:
            rep[k] = v
    d.setdefault("evaluation", {})["robustness"] = rep
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def test_refuses_a_gait_with_no_robustness_report_naming_the_command(setup):
    tmp, _, _ = setup
    path = tmp / "plain.yaml"
    path.write_bytes((GAITS / "trot-rotation.yaml").read_bytes())
    refused(setup, path, f"no robustness report (evaluation.robustness), so it is not shown "
            f"to walk on robots other than the nominal one; make one: `firmware-tools "
            f"robustness {path} --write`")


def test_a_gait_without_a_report_is_refused_with_how_to_make_one(setup):
    d = yaml.safe_load((GAITS / "sprint-dynamic.yaml").read_text())
    del d["evaluation"]["robustness"]
    path = setup[0] / "bare.yaml"
    path.write_text(yaml.safe_dump(d))
    refused(setup, path, f"`firmware-tools robustness {path} --write` (or upload --force)")


def test_the_shipped_gaits_are_refused_for_breaking_the_static_rule(setup):
    """They carry their robustness report (issue 13), and they hop: no random robot passes
    the static-walking rule (issue 18, docs/RESULTS.md), so the gate refuses them."""
    for name in ("sprint-dynamic", "rotation-dynamic"):
        refused(setup, GAITS / f"{name}.yaml", "success 0% of 32 random robots at 70 % of "
                "the model's speed, below the threshold 70% (--min-success)")


def test_a_static_refusal_names_the_rule_its_figures_and_a_fix(setup):
    """The shipped hopping gaits break the static rule on every robot: the refusal says
    which rule, with the report's figures and bounds, and a fix that can work."""
    from firmware_tools.model.gait import load_gait

    rnd = load_gait(GAITS / "sprint-dynamic.yaml").evaluation["robustness"]["random"]
    refused(setup, GAITS / "sprint-dynamic.yaml",
            f"under the static rule (the report's premise: no IMU): {rnd['static_failures']} "
            f"of {rnd['runs']} break it, median flight {rnd['flight_median']:.1%} (bound "
            "physics.max_flight) and CG outside the loaded support "
            f"{rnd['outside_support_median']:.1%} (bound physics.max_outside_support)")
    refused(setup, GAITS / "sprint-dynamic.yaml", "use a crawl")


def test_a_robot_that_walks_dynamically_is_gated_by_the_dynamic_rule(setup, robot):
    """``physics.walking: dynamic`` (outside the robot's hash): the gate counts the
    report's dynamic success (no fall or fault, 70 % of the model's speed)."""
    from firmware_tools.model.gait import load_gait

    tmp, cal, store = setup
    text = (GAITS / "robot.yaml").read_text()
    (tmp / "dyn.yaml").write_text(text + "physics:\n  walking: dynamic\n")
    rnd = load_gait(GAITS / "sprint-dynamic.yaml").evaluation["robustness"]["random"]
    assert rnd["success_70"] < 0.7 <= rnd["dynamic_success_70"]
    res = cli("upload", str(GAITS / "sprint-dynamic.yaml"), "--robot", str(tmp / "dyn.yaml"),
              "--calibration", str(cal), "--store", str(store))
    assert res.returncode == 0, res.stderr
    assert f"success {rnd['dynamic_success_70']:.0%} at 70 % of the model's speed (the " \
        "dynamic rule: physics.walking: dynamic)" in res.stdout
    (tmp / "bad.yaml").write_text(text + "physics:\n  walking: sometimes\n")
    res = cli("upload", str(GAITS / "sprint-dynamic.yaml"), "--robot", str(tmp / "bad.yaml"),
              "--calibration", str(cal), "--store", str(store))
    assert res.returncode == 2 and "physics.walking: must be one of static, dynamic" in \
        res.stderr


def test_refuses_a_gait_below_the_success_threshold_naming_figure_and_threshold(setup, robot):
    path = with_report(setup[0], robot, success=0.625)
    refused(setup, path, "success 62% of 8 random robots at 70 % of the model's speed, below "
            "the threshold 70% (--min-success)")
    refused(setup, path, "below the threshold 80%", options=("--min-success", "80%"))


def test_installs_a_gait_at_the_threshold_and_prints_its_robustness(setup, robot):
    tmp, cal, store = setup
    path = with_report(tmp, robot, success=0.625)
    res = cli("upload", str(path), "--calibration", str(cal), "--store", str(store),
              "--min-success", "0.6")
    assert res.returncode == 0, res.stderr
    assert "installed 'rob'" in res.stdout and res.stderr == ""
    line = res.stdout.strip().splitlines()[-1]
    for words in ("random 8 robots: success 62% at 70 % of the model's speed (100% at 50 %), "
                  "0 static-walking failures",
                  "scored (a fall, a fault or a static failure counts 0) p10 0.410 p50 0.470 "
                  "p90 0.500 rad/s", "fixed set 50%",
                  "60-cycle run 81%"):
        assert words in line, line
    assert "rob" in {p.stem for p in store.iterdir()}


def test_force_installs_a_refused_gait_with_a_warning(setup, robot):
    tmp, cal, store = setup
    for path, words in ((with_report(tmp, robot, success=0.25), "below the threshold 70%"),
                        (GAITS / "rotation-dynamic.yaml", "32 static-walking failures")):
        res = cli("upload", str(path), "--calibration", str(cal), "--store", str(store),
                  "--force")
        assert res.returncode == 0, res.stderr
        warning = res.stderr.strip().splitlines()
        assert len(warning) == 1 and warning[0].startswith("warning: installed with --force")
        assert words in warning[0]
    assert {"rob.yaml", "rotation-dynamic.yaml"} <= {p.name for p in store.iterdir()}


def test_refuses_a_report_made_for_other_waypoints(setup, robot):
    path = with_report(setup[0], robot)
    d = yaml.safe_load(path.read_text())
    d["legs"]["FL"][0][0] += 1e-9  # any change of the motion makes the report another gait's
    path.write_text(yaml.safe_dump(d))
    refused(setup, path, "evaluation.robustness was made for other waypoints")


@pytest.mark.parametrize("changes, words", [
    ({"random": None}, "evaluation.robustness.random: missing"),
    ({"random": {"runs": 8, "success_50": 1.0, "success_70": 1.5}},
     "evaluation.robustness.random.success_70: must be a fraction in [0, 1], got the number 1.5"),
    ({"random": {"runs": 8, "success_50": 1.0, "success_70": "most"}},
     "evaluation.robustness.random.success_70: must be a fraction in [0, 1]"),
    ({"random": {"runs": 2.5, "success_50": 1.0, "success_70": 1.0}},
     "evaluation.robustness.random.runs: must be a whole number >= 1"),
])
def test_refuses_a_damaged_report_naming_the_field(setup, robot, changes, words):
    refused(setup, with_report(setup[0], robot, **changes), words)


def test_refuses_a_report_from_before_the_static_walking_rule(setup, robot):
    """A stored report without the static-walking figures counted success without that
    rule (SPEC §6c): refused in one line saying how to make it again, or --force."""
    rnd = {"runs": 8, "success_50": 1.0, "success_70": 1.0, "falls": 0, "faults": 0}
    path = with_report(setup[0], robot, random=rnd)
    refused(setup, path, "evaluation.robustness.random.static_failures: missing: the report "
            "predates the static-walking rule (SPEC §6c)")
    refused(setup, path, f"make it again: `firmware-tools robustness {path} --write` (or "
            "upload --force)")
    refused(setup, with_report(setup[0], robot, name="rob9",
                               random={**rnd, "static_failures": 9}),
            "evaluation.robustness.random.static_failures: must be a whole number in [0, 8]")
    tmp, cal, store = setup
    res = cli("upload", str(path), "--calibration", str(cal), "--store", str(store), "--force")
    assert res.returncode == 0, res.stderr
    assert "static_failures: missing" in res.stderr


@pytest.mark.parametrize(("tol", "words"), [
    (None, "evaluation.robustness.reach_tol: missing: the report was made at the former "
           "reach tolerance (0.03 rad), but the runtime moves a leg on within 0.05 rad"),
    (0.03, "evaluation.robustness.reach_tol: made at 0.03 rad, but the runtime moves a leg "
           "on within 0.05 rad of its waypoint, so the report's figures are not this "
           "runtime's"),
    ("wide", "evaluation.robustness.reach_tol: must be a number of radians, got text 'wide'"),
])
def test_refuses_a_report_made_at_another_reach_tolerance(setup, robot, tol, words):
    """The figures of a report hold for the runtime's reach tolerance they were made at
    (0.03 rad before 2026-12-13, docs/DECISIONS.md): a report made at another, or before
    the report said, is refused in one line saying how to make it again, or --force."""
    path = with_report(setup[0], robot, reach_tol=tol)  # None: the key left out
    refused(setup, path, words)
    refused(setup, path, f"make it again: `firmware-tools robustness {path} --write` (or "
            "upload --force)")
    tmp, cal, store = setup
    res = cli("upload", str(path), "--calibration", str(cal), "--store", str(store), "--force")
    assert res.returncode == 0, res.stderr
    assert "reach_tol" in res.stderr and "warning: installed with --force" in res.stderr


@pytest.mark.parametrize("value", ["2", "-0.1", "seventy", "nan", "120%"])
def test_min_success_must_be_a_fraction(setup, value):
    tmp, cal, store = setup
    res = cli("upload", str(GAITS / "rotation-dynamic.yaml"), "--calibration", str(cal), "--store",
              str(store), "--min-success", value)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--min-success: must be a fraction in [0, 1]" in lines[0]


def test_a_report_written_by_robustness_write_is_the_one_upload_reads(setup, robot):
    """The real path: `robustness --write` stores the report (with the motion's hash, which
    survives the YAML round trip), and upload judges the gait by its random set."""
    tmp, cal, store = setup
    path = tmp / "mine.yaml"
    d = gait_data("trot-rotation")
    d["name"] = "mine"
    path.write_text(yaml.safe_dump(d))
    res = cli("robustness", str(path), "--cycles", "1", "--random", "2", "--tiny", "0",
              "--long", "0", "--workers", "1", "--write")
    rep = yaml.safe_load(path.read_text())["evaluation"]["robustness"]
    assert rep["random"]["runs"] == 2 and len(rep["motion_sha256"]) == 64
    assert rep["robot"] == {"name": "default", "sha256": robot.sha256}  # made on this robot
    s70 = rep["random"]["success_70"]
    assert res.returncode == (0 if s70 >= 0.7 else 1), res.stderr  # its verdict: the gate's
    res = cli("upload", str(path), "--calibration", str(cal), "--store", str(store),
              "--min-success", str(s70))
    assert res.returncode == 0, res.stderr
    assert f"random 2 robots: success {s70:.0%}" in res.stdout
    if s70 < 1.0:
        refused(setup, path, f"success {s70:.0%} of 2 random robots",
                options=("--min-success", "1"))


def test_the_motion_hash_survives_a_save_and_load(tmp_path, robot, trot_sprint):
    """An optimiser's waypoints are arbitrary float64s: the hash stored with the winner's
    report must be the one upload computes from the saved file."""
    from firmware_tools.model.gait import load_gait
    from firmware_tools.runtime.store import motion_sha256

    rng = np.random.default_rng(11)
    w = trot_sprint.waypoints + rng.normal(0.0, 1e-3, trot_sprint.waypoints.shape)
    gait = trot_sprint.with_waypoints(np.clip(w, robot.q_min_array, robot.q_max_array),
                                      sync="pair")
    back = load_gait(gait.save(tmp_path / "g.yaml"), robot)
    assert motion_sha256(back) == motion_sha256(gait)
    assert motion_sha256(back.with_waypoints(back.waypoints, sync="report")) != \
        motion_sha256(gait)  # the lift-off rule is part of the motion
