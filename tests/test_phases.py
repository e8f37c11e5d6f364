"""Gaits as data (issue 24): the phase structure, the sequence rule, the beat motion, the
crawl template.

The two-group engine is checked against a frozen copy of the engine as it was before the
phase structure became data (``_old_advance`` below, the pre-change source with ``GROUP``
inlined): on random two-group gaits the new engine, given the default phases, takes the
same states step for step, and the speed formula gives the same bits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_tools import LEGS
from firmware_tools.cli import main
from firmware_tools.model import kinematics
from firmware_tools.model.engine import ADVANCED, LIFTED_OFF, STAYED, GaitEngine
from firmware_tools.model.events import EVENTS
from firmware_tools.model.fitness import cycle_travel, stance_travel
from firmware_tools.model.gait import GAIT_FORMAT, GAIT_FORMAT_PHASES, gait_from_dict, load_gait
from firmware_tools.model.motor import step_beat, step_motors
from firmware_tools.model.phases import (
    Phases,
    crawl_phases,
    default_phases,
    phases_from_dict,
    stance_run,
)
from firmware_tools.model.templates import CrawlShape, crawl_gait
from firmware_tools.sim.batch import evaluate_population
from firmware_tools.sim.reference import simulate
from tests.conftest import GAITS as GAITS_DIR

OLD_GROUP = (0, 1, 1, 0)  # the report's diagonal groups, as robot.GROUP held them


def _old_advance(rp, k, grounded, advances, reached, went, pair):
    """engine_advance before issue 24 (two diagonal groups written into the code)."""
    n = len(rp)
    a_ok = all(grounded[leg] for leg in range(4) if OLD_GROUP[leg] == 0)
    b_ok = all(grounded[leg] for leg in range(4) if OLD_GROUP[leg] == 1)
    k0, g0 = tuple(k), tuple(grounded)
    for leg in range(4):
        went[leg] = STAYED
        if not reached[leg]:
            continue
        i = k0[leg]
        j = (i + 1) % n
        if rp[i] and not rp[j]:
            if not (b_ok if OLD_GROUP[leg] == 0 else a_ok):
                continue
            if pair:
                mate = [o for o in range(4) if o != leg and OLD_GROUP[o] == OLD_GROUP[leg]][0]
                if not (reached[mate] and k0[mate] == i and g0[mate]):
                    continue
            grounded[leg] = False
            went[leg] = LIFTED_OFF
        else:
            went[leg] = ADVANCED
        k[leg] = j
        advances[leg] += 1


@pytest.mark.parametrize("sync", ["report", "pair"])
def test_two_group_engine_takes_the_former_engines_states(sync, trot_sprint, trot_rotation):
    rng = np.random.default_rng(24)
    for gait in (trot_sprint, trot_rotation):
        s0, s1 = stance_run(gait.rp)
        new = GaitEngine(gait.rp, sync)
        k = np.array([s0 if OLD_GROUP[leg] == 0 else s1 for leg in range(4)])
        assert np.array_equal(new.k, k) and new.grounded.all()
        grounded = np.ones(4, dtype=bool)
        advances = np.zeros(4, dtype=int)
        went = np.zeros(4, dtype=int)
        lifted = 0
        reached = np.ones(4, dtype=bool)
        for _ in range(3000):  # random "reached" masks: every branch of the rule is taken
            new.advance(reached)
            _old_advance(gait.rp, k, grounded, advances, reached, went, sync == "pair")
            lifted += int(np.sum(went == LIFTED_OFF))
            assert np.array_equal(new.k, k) and np.array_equal(new.grounded, grounded)
            assert np.array_equal(new.advances, advances)
            # after the motor step: who has reached (the simulators' one mask for the
            # touch-down and the next advance)
            reached = rng.random(4) < 0.7
            new.touch_down(reached)
            for leg in range(4):  # the touch-down rule was not changed: apply it to both
                i = k[leg]
                if not grounded[leg] and reached[leg] and gait.rp[i] and not \
                        gait.rp[(i - 1) % len(gait.rp)]:
                    grounded[leg] = True
            assert np.array_equal(new.grounded, grounded)
        assert lifted > 200, lifted  # lift-offs (and their refusals) were exercised


def test_two_group_speed_is_the_reports_formula_to_the_bit(robot, trot_sprint, trot_rotation):
    for gait in (trot_sprint, trot_rotation):
        feet = kinematics.waypoint_feet(gait.waypoints, robot)
        travel = [stance_travel(feet[leg, :, 0], feet[leg, :, 1], gait.rp_array,
                                EVENTS[gait.event].travel) for leg in range(4)]
        d_a = 0.0 + travel[0] / 2.0 + travel[3] / 2.0  # SPEC §6: (D_A + D_B)
        d_b = 0.0 + travel[1] / 2.0 + travel[2] / 2.0
        assert cycle_travel(feet, gait.rp_array, EVENTS[gait.event].travel) == d_a + d_b
        assert cycle_travel(feet, gait.rp_array, EVENTS[gait.event].travel,
                            gait.phases) == d_a + d_b


def test_a_two_group_file_reads_and_writes_as_before(tmp_path, trot_sprint):
    assert trot_sprint.phases == default_phases(trot_sprint.rp) and trot_sprint.format_one
    text = trot_sprint.source.read_text()
    trot_sprint.save(tmp_path / "again.yaml")
    again = (tmp_path / "again.yaml").read_text()
    assert "phases" not in again and "motion" not in again and GAIT_FORMAT in again
    assert again == text
    # the report's groups said out loud read as the same gait
    data = trot_sprint.to_dict()
    data["phases"] = {"groups": [["FL", "RR"], ["FR", "RL"]]}
    said = gait_from_dict(data)
    assert said.phases == trot_sprint.phases and said.to_dict() == trot_sprint.to_dict()


# --------------------------------------------------------------- the phase structure
def test_phases_read_from_a_file_and_errors_name_the_field(trot_sprint):
    rp = trot_sprint.rp
    ph = phases_from_dict({"groups": [["RL"], ["FL"], ["RR"], ["FR"]], "start": [4, 3, 2, 0]},
                          rp)
    assert ph.groups == ((2,), (0,), (3,), (1,)) and ph.n_groups == 4
    assert list(ph.start_k) == [3, 0, 4, 2]
    bad = [
        ({"groups": [["FL", "RR"], ["FR"]]}, "exactly once (misses RL)"),
        ({"groups": [["FL", "RR", "FR", "RL"]], "start": [0]}, "at least two groups"),
        ({"groups": [["FL"], ["FR"], ["RL"], ["RR"]]}, "start is needed"),
        ({"groups": [["FL"], ["FR"], ["RL"], ["XX"]], "start": [0, 0, 0, 0]}, "not a leg"),
        ({"groups": [["FL", "RR"], ["FR", "RL"]], "start": [0, 5]}, "swing waypoint"),
        ({"groups": [["FL", "RR"], ["FR", "RL"]], "start": [0, 9]}, "not a waypoint index"),
        ({"groups": [["FL", "RR"], ["FR", "RL"]], "beats": 3}, "unknown key 'beats'"),
    ]
    for value, words in bad:
        with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
            phases_from_dict(value, rp)
    data = trot_sprint.to_dict()
    data["phases"] = bad[0][0]
    with pytest.raises(Exception, match="phases: must name each of FL, FR, RL, RR"):
        gait_from_dict(data, "g.yaml")


def test_a_format_one_file_cannot_carry_other_phases_or_motion(trot_sprint):
    data = trot_sprint.to_dict()
    data["phases"] = {"groups": [["RL"], ["FL"], ["RR"], ["FR"]], "start": [4, 3, 2, 0]}
    with pytest.raises(Exception, match="format: a gait with phases other than"):
        gait_from_dict(data, "g.yaml")
    data["format"] = GAIT_FORMAT_PHASES
    assert gait_from_dict(data, "g.yaml").phases.n_groups == 4
    data = trot_sprint.to_dict()
    data["motion"] = "beat"
    with pytest.raises(Exception, match="format: a gait with motion 'beat'"):
        gait_from_dict(data, "g.yaml")
    data["motion"] = "smooth"
    data["format"] = GAIT_FORMAT_PHASES
    with pytest.raises(Exception, match="motion: must be one of joints, beat"):
        gait_from_dict(data, "g.yaml")


# ------------------------------------------------------------- the sequence rule
def test_the_sequence_rule_moves_in_beats_and_lifts_off_in_the_stated_order():
    shape = CrawlShape(1, 2)  # K = 12: touch-down 0, lift-off 9, raised 10, hovering 11
    rp = shape.rp()
    ph = crawl_phases(rp, ("RL", "FL", "RR", "FR"), shape.lead)
    eng = GaitEngine(rp, "sequence", ph)
    order = []
    for _ in range(48):
        some = np.array([True, True, False, True])
        before = eng.k.copy()
        eng.advance(some)  # one leg not there: nobody moves on
        assert np.array_equal(eng.k, before)
        for ev in eng.advance(np.ones(4, dtype=bool)):
            if ev.kind == "lift-off":
                order.append(LEGS[ev.leg])
        assert np.array_equal(eng.k, (before + 1) % 12)  # a beat: all four on together
        assert int((~eng.grounded).sum()) <= 1  # one leg in the air at most
        eng.touch_down(np.ones(4, dtype=bool))
    assert order[:8] == ["RL", "FL", "RR", "FR"] * 2
    # Four one-leg groups all at their lift-off waypoint: under the pair rule each sees the
    # others grounded in the snapshot and all four leave at once; under the sequence rule
    # only the group on turn does.
    eng = GaitEngine(rp, "pair", Phases(((0,), (1,), (2,), (3,)), (9, 9, 9, 9)))
    eng.advance(np.ones(4, dtype=bool))
    assert int((~eng.grounded).sum()) == 4
    eng = GaitEngine(rp, "sequence", Phases(((0,), (1,), (2,), (3,)), (9, 9, 9, 9)))
    events = eng.advance(np.ones(4, dtype=bool))
    assert [LEGS[e.leg] for e in events if e.kind == "lift-off"] == ["FL"]


def test_a_controlled_stop_lands_a_swinging_leg_under_the_sequence_rule():
    shape = CrawlShape(1, 2)
    rp = shape.rp()
    eng = GaitEngine(rp, "sequence", crawl_phases(rp, lead=shape.lead))
    for _ in range(2):
        eng.advance(np.ones(4, dtype=bool))
    swinging = np.flatnonzero(~eng.grounded)
    assert len(swinging) == 1
    held = ~eng.grounded  # the runtime's stop: grounded legs do not count as reached
    eng.advance(held, hold=True)
    eng.touch_down(np.ones(4, dtype=bool))
    assert eng.grounded.all()


# --------------------------------------------------------------------- the motion
def test_the_beat_motion_moves_all_motors_on_one_line_and_lands_together():
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, (4, 3))
    target = rng.uniform(-1, 1, (4, 3))
    start = q.copy()
    far = np.abs(target - q).max()
    steps = 0
    while not np.array_equal(q, target):
        step_beat(q, target, 0.015)
        steps += 1
        done = (q - start) / (target - start)  # the same fraction for every motor
        assert np.allclose(done, done.flat[0], atol=1e-12) or np.array_equal(q, target)
    assert steps == math.ceil(far / 0.015 - 1e-12)
    q2 = start.copy()
    step_motors(q2, target, 0.015)  # the report's: each motor by its own step
    assert np.allclose(np.abs(q2 - start), np.minimum(0.015, np.abs(target - start)))


# ---------------------------------------------------------------- the crawl template
@pytest.fixture(scope="module")
def crawls(robot):
    return {e: crawl_gait(robot, e) for e in ("sprint", "rotation")}


def test_the_crawl_is_statically_stable_in_the_model(robot, crawls):
    for event, gait in crawls.items():
        ev = simulate(gait, robot)
        assert ev.valid and ev.speed > 0, event
        assert ev.stability_penalty == 0.0 and ev.ground_penalty == 0.0, event
        # SPEC §6: no penalty while the CG is within d_zs of the support triangle
        assert gait.provenance["min_margin"] > -robot.d_zs, event
        assert ev.max_level < 1e-3 and ev.max_slip < robot.slip_tol, event
        lifted = []

        def on_step(s, lifted=lifted):
            assert int((~s.grounded).sum()) <= 1  # never two legs in the air
            lifted.extend(LEGS[e.leg] for e in s.events if e.kind == "lift-off")

        simulate(gait, robot, on_step=on_step)
        assert lifted == list(gait.provenance["order"]), event


def test_the_crawl_template_walks_statically_on_the_nominal_robots_physics(robot, crawls):
    """Issue 24 item 3: the template, at its defaults, meets the static-walking rule on the
    default robot's physics over 20 cycles (and walks: no fall, no fault)."""
    pytest.importorskip("mujoco")
    from firmware_tools.physics.fast import fast_check

    for event, gait in crawls.items():
        res = fast_check(gait, robot, cycles=20, feasibility=False)
        assert not res.fell and res.reason is None, (event, res.format())
        assert res.static_ok, (event, res.format_support())
        assert res.ratio >= 0.7, (event, res.ratio)


def test_the_crawls_speed_is_its_stride_over_its_cycle(robot):
    """An independent figure: the template without a body shift moves the body ``stride``
    per cycle by design, so the speed formula (sum of the groups' stance travel over
    G - 1) must give it. (A shift also moves the stance feet, and turns them about O.)"""
    for event in ("sprint", "rotation"):
        gait = crawl_gait(robot, event, max_shift=0.0)
        ev = simulate(gait, robot)
        assert ev.valid, event
        assert ev.speed * ev.cycle_time == pytest.approx(gait.provenance["stride"], abs=1e-9)


def test_crawls_round_trip_through_a_file(tmp_path, robot, crawls):
    gait = crawls["sprint"]
    gait.save(tmp_path / "c.yaml")
    text = (tmp_path / "c.yaml").read_text()
    assert GAIT_FORMAT_PHASES in text and "sync: sequence" in text and "motion: beat" in text
    back = load_gait(tmp_path / "c.yaml", robot)
    assert back.phases == gait.phases and back.motion == "beat" and back.sync == "sequence"
    assert np.array_equal(back.waypoints, gait.waypoints)


def test_the_batched_evaluator_agrees_with_the_reference_on_random_crawls(robot, crawls):
    rng = np.random.default_rng(11)
    for gait in crawls.values():
        pop = np.clip(gait.waypoints + rng.normal(0, 0.01, (60, *gait.waypoints.shape)),
                      robot.q_min_array, robot.q_max_array)
        res = evaluate_population(pop, gait.rp, robot, gait.event, workers=2, sync=gait.sync,
                                  phases=gait.phases, motion=gait.motion)
        for i in range(len(pop)):
            ref = simulate(gait.with_waypoints(pop[i]), robot)
            got = res.evaluation(i)
            assert got.valid == ref.valid and got.steps == ref.steps, i
            if ref.valid:
                assert got.score == pytest.approx(ref.score, abs=1e-9, rel=0)
                assert got.speed == pytest.approx(ref.speed, abs=1e-9, rel=0)


def test_the_crawl_command_writes_a_gait_for_any_robot(tmp_path, capsys):
    out = tmp_path / "my-crawl.yaml"
    assert main(["crawl", "--event", "rotation", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "inside the support triangle" in printed
    gait = load_gait(out)
    assert gait.name == "my-crawl" and gait.phases.n_groups == 4
    assert main(["crawl", "--out", str(tmp_path / "x.yaml"), "--swing-beats", "1"]) == 2
    assert "--swing-beats at least 2" in capsys.readouterr().err
    assert main(["crawl", "--out", str(tmp_path / "x.yaml"), "--stride", "0.5"]) == 2
    assert "out of this robot's reach" in capsys.readouterr().err


def test_a_robustness_report_is_of_one_motion_and_one_phase_structure(robot, crawls):
    """upload's gate refuses a report made for other waypoints (its motion hash): the same
    waypoints under another motion or phase structure play otherwise, so hash otherwise;
    a two-group gait keeps the hash its stored reports carry."""
    from firmware_tools.runtime.store import motion_sha256

    gait = crawls["sprint"]
    joints = gait.with_waypoints(gait.waypoints, motion="joints")
    other = gait.with_waypoints(gait.waypoints, phases=crawl_phases(
        gait.rp, ("RL", "FL", "RR", "FR"), 1))
    assert len({motion_sha256(gait), motion_sha256(joints), motion_sha256(other)}) == 3
    shipped = load_gait(GAITS_DIR / "sprint-dynamic.yaml", robot)
    assert motion_sha256(shipped) == shipped.evaluation["robustness"]["motion_sha256"]
