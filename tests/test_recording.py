"""rerun recordings of simulations and optimiser runs, and the replay command."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from firmware_tools.recording.rerun import RunRecorder, read_rrd, scalar_series, text_log
from firmware_tools.sim.reference import simulate
from tests.conftest import GAITS, REPO_ROOT  # noqa: F401
from tests.test_cli import cli


def test_simulate_log_has_a_row_per_step_with_the_simulated_joints(tmp_path, robot, sprint=None):
    from firmware_tools.model.gait import load_gait

    gait = load_gait(GAITS / "sprint-dynamic.yaml", robot)
    log = tmp_path / "sim.rrd"
    res = cli("simulate", "sprint-dynamic", "--log", str(log))
    assert res.returncode == 0, res.stderr
    steps, grounded = [], []
    ev = simulate(gait, robot, on_step=lambda s: (steps.append((s.n, s.q.copy(), s.events)),
                                                  grounded.append(s.grounded.copy())))
    data = read_rrd(log)
    ticks, vals = scalar_series(data["/joints/RL/q2/setpoint"])
    assert list(ticks) == [n for n, _, _ in steps] and len(ticks) == ev.steps
    np.testing.assert_array_equal(vals, [q[2, 1] for _, q, _ in steps])
    assert "/joints/RL/q2/feedback" not in data  # feedback only on the robot
    for entity in ("/robot/legs", "/robot/feet/FL", "/robot/cg", "/robot/support",
                   "/stability/distance", "/robot"):  # /robot: the body's pose
        assert sum(rb.num_rows for rb in data[entity]) == ev.steps
    texts = [t for _, t in text_log(data["/events"])]
    expected = [e.describe() for _, _, evs in steps for e in evs if e.kind != "advance"]
    assert texts[:-1] == expected and texts[-1] == "valid cycle"
    # the report's two diagonal groups: which one is in the air, step by step
    from firmware_tools.recording.rerun import text_document

    assert text_document(data["/gait/phases"]).splitlines()[0] == "phases: [FL, RR] -> [FR, RL]"
    ticks, air = scalar_series(data["/gait/in_air"])
    assert list(ticks) == [n for n, _, _ in steps]
    diagonal = {0: 0, 3: 0, 1: 1, 2: 1}  # FL, RR: A; FR, RL: B
    expected_air = [sorted({diagonal[i] for i in range(4) if not g[i]}) or [-1]
                    for g in grounded]
    assert all(len(a) == 1 for a in expected_air)  # one group at a time
    np.testing.assert_array_equal(air, [a[0] for a in expected_air])
    assert set(air) == {-1.0, 0.0, 1.0}
    for i, leg in enumerate(("FL", "FR", "RL", "RR")):
        np.testing.assert_array_equal(scalar_series(data[f"/gait/grounded/{leg}"])[1],
                                      [float(g[i]) for g in grounded])


def test_optimise_log_has_the_best_five_per_generation(tmp_path):
    log = tmp_path / "opt.rrd"
    res = cli("optimise", "--event", "rotation", "--out", str(tmp_path / "g.yaml"),
              "--generations", "7", "--optimiser", "ga", "--population", "12", "--log",
              str(log), "--quiet")
    assert res.returncode == 0, res.stderr
    data = read_rrd(log)
    csv = (tmp_path / "g.history.csv").read_text().splitlines()[1:]
    for k in range(1, 6):
        gens, vals = scalar_series(data[f"/optimiser/best/{k}"], index="generation")
        assert list(gens) == list(range(1, 8))
        np.testing.assert_allclose(vals, [float(r.split(",")[2 + k]) for r in csv])


def test_replay_summary_lists_entities_and_events(tmp_path):
    log = tmp_path / "sim.rrd"
    cli("simulate", "trot-rotation", "--log", str(log))
    res = cli("replay", str(log), "--summary")
    assert res.returncode == 0, res.stderr
    assert "/joints/FL/q1/setpoint" in res.stdout and "rows" in res.stdout
    assert "time span 0.005 s" in res.stdout and "touch-down" in res.stdout
    m = re.search(r"^phases: \[FL, RR\] -> \[FR, RL\]; in the air \(gait ticks\): "
                  r"A (\d+), B (\d+), none (\d+)$", res.stdout, re.M)
    assert m, res.stdout
    rows = int(re.search(r"/gait/in_air +(\d+) rows", res.stdout).group(1))
    # every gait tick counted once (the entity's rows: those, and the static series name)
    assert sum(map(int, m.groups())) == rows - 1 and min(map(int, m.groups())) > 0
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"not an rrd")
    res = cli("replay", str(bad), "--summary")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_replay_web_binds_to_localhost_only(tmp_path):
    log = tmp_path / "sim.rrd"
    cli("simulate", "trot-sprint", "--log", str(log))
    port, grpc = free_port(), free_port()
    p = subprocess.Popen([sys.executable, "-m", "firmware_tools", "replay", str(log), "--web",
                          "--port", str(port), "--grpc-port", str(grpc)], cwd=REPO_ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        line = p.stdout.readline()
        assert f"http://127.0.0.1:{port}/" in line
        deadline = time.time() + 20
        listening = ""
        while time.time() < deadline:
            listening = subprocess.run(["ss", "-ltn"], capture_output=True, text=True).stdout
            if f":{port} " in listening:
                break
            time.sleep(0.2)
        ours = [ln for ln in listening.splitlines() if f":{port} " in ln or f":{grpc} " in ln]
        assert ours and all("127.0.0.1:" in ln for ln in ours), listening
    finally:
        os.killpg(p.pid, signal.SIGTERM)  # the viewer and anything it started
        p.wait(timeout=10)
    assert subprocess.run(["pgrep", "-f", f"web-viewer-port {port}"]).returncode == 1


def test_every_recording_carries_its_layout(tmp_path):
    from firmware_tools.recording.layout import GAIT_VIEW, ROBOT_VIEW, SUPPORT_VIEW, TORQUE_VIEW
    from firmware_tools.recording.rerun import blueprint_views

    sim = tmp_path / "sim.rrd"
    assert cli("simulate", "trot-sprint", "--log", str(sim)).returncode == 0
    views = blueprint_views(sim)
    assert ROBOT_VIEW in views and "events" in views and "stability distance (m)" in views
    assert TORQUE_VIEW not in views  # torques only on the physics
    assert SUPPORT_VIEW in views and GAIT_VIEW in views  # the support from above, the phases
    for leg in ("FL", "FR", "RL", "RR"):  # one plot per leg, its three joints together
        assert f"{leg} joints: q1 q2 q3 setpoint (rad)" in views
    opt = tmp_path / "opt.rrd"
    res = cli("optimise", "--event", "sprint", "--optimiser", "ga", "--population", "10",
              "--generations", "3", "--out", str(tmp_path / "g.yaml"), "--log", str(opt),
              "--quiet")
    assert res.returncode == 0, res.stderr
    assert blueprint_views(opt) == ["score per generation: best so far, best 5, mean"]
    out = cli("replay", str(sim), "--summary").stdout
    assert "layout: 9 views (FL joints" in out


# ------------------------------------------------- the whole run, in the world frame


def _yaw(quat_xyzw: np.ndarray) -> np.ndarray:
    """Unwrapped yaw (rad) of rerun quaternions (x, y, z, w), computed here from the
    rotation matrix's first column (not from the recorder's own formula)."""
    x, y, z, w = quat_xyzw.T
    return np.unwrap(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


class _DeadAt:
    """A recorder wrapper that makes servo ``joint`` go silent at gait tick ``at``."""

    def __init__(self, inner, servos, at, joint=0):
        self.inner, self.servos, self.at, self.joint = inner, servos, at, joint

    def tick(self, tick, *args):
        if tick == self.at:
            self.servos.inject(self.joint, "dead")
        self.inner.tick(tick, *args)

    def motion(self, *args):
        self.inner.motion(*args)

    def event(self, *args, **kwargs):
        self.inner.event(*args, **kwargs)

    def close(self):
        self.inner.close()


def test_the_start_move_and_the_safe_stop_are_in_the_recording(tmp_path, robot, trot_sprint):
    from firmware_tools.calibration.file import random_mounting
    from firmware_tools.runtime.loop import Runtime, RuntimeSettings
    from hil.ideal import IdealServos
    from tests.test_runtime import damping_ticks, start_pose

    s = RuntimeSettings(cycles=20)
    cal = random_mounting(np.random.default_rng(5), robot)
    start = start_pose(trot_sprint)
    q0 = start.copy()
    q0[:, 1] += 0.12  # every q2 0.12 rad off the start pose: a real move to make
    q0 = np.clip(q0, robot.q_min_array, robot.q_max_array)
    servos = IdealServos(robot, s.rate, initial=cal.to_raw(q0).reshape(12))
    log = tmp_path / "run.rrd"
    rec = _DeadAt(RunRecorder(log, robot, trot_sprint, s.rate), servos, at=10)
    rt = Runtime(trot_sprint, robot, cal, servos, s, rec, clock=servos.clock, realtime=False)
    summary = rt.run()
    rec.close()
    assert summary.stop.startswith("safe stop: servo FL q1")
    data = read_rrd(log)
    events = text_log(data["/events"])
    texts = [t for _, t in events]
    t_at_start = next(t for t, x in events if x == "at start pose, four feet down")
    t_fault = next(t for t, x in events if x.startswith("FAULT"))
    move = next(x for x in texts if x.startswith("start-pose move"))
    assert "largest 0.120 rad" in move and "q2" in move
    damping = next(i for i, x in enumerate(texts) if x.startswith("damping: kp 0"))
    assert texts.index(next(x for x in texts if x.startswith("FAULT"))) < damping
    assert damping < texts.index("exit motor mode on all 12 servos (retried for up to 1 s)")
    # the move: from the reading to the start pose at the start speed, then the hold
    step = s.start_speed / s.rate
    for leg_i, leg in enumerate(("FL", "FR", "RL", "RR")):
        for j, jn in enumerate(("q1", "q2", "q3")):
            t, sp = scalar_series(data[f"/joints/{leg}/{jn}/setpoint"], index="time")
            before = t < t_at_start - 1e-9
            moving = sp[before]
            assert abs(moving[0] - q0[leg_i, j]) <= step + 1e-12
            assert np.all(np.abs(np.diff(moving)) <= step + 1e-12)
            assert moving[-1] == start[leg_i, j]
            ft, fb = scalar_series(data[f"/joints/{leg}/{jn}/feedback"], index="time")
            assert np.sum(ft < t_at_start - 1e-9) == len(moving)  # feedback on every tick
            # the last gait command (its replies were the fault) at the fault's time, then
            # the damping: the held pose, kp 0, as many rows as damping ticks
            assert np.sum(np.abs(t - t_fault) < 1e-9) == 1
            after = t > t_fault + 1e-9
            assert np.sum(after) == damping_ticks(s)
            np.testing.assert_allclose(sp[after], sp[after][0], atol=0)
            n_fb = np.sum(ft > t_fault + 1e-9)
            if (leg_i, j) == (0, 0):
                assert n_fb == 0  # the dead servo: no feedback, none made up
            else:
                assert n_fb >= damping_ticks(s) + 1  # + the exit's replies
    # every command of the move is in the recording (the last one's replies are the gait's
    # first tick's), and every damping command: the setpoints the servos were sent
    n_damp = damping_ticks(s)
    n_move = len(servos.commands) - summary.ticks - n_damp
    sent = np.array([cal.to_model(c.position.reshape(4, 3)) for c in servos.commands])
    for leg_i, leg in enumerate(("FL", "FR", "RL", "RR")):
        t, sp = scalar_series(data[f"/joints/{leg}/q2/setpoint"], index="time")
        np.testing.assert_allclose(sp[t < t_at_start - 1e-9], sent[:n_move - 1, leg_i, 1],
                                   atol=1e-12)
        np.testing.assert_allclose(sp[t > t_fault - 1e-9], sent[-n_damp - 1:, leg_i, 1],
                                   atol=1e-12)
    assert all(np.all(c.kp == 0.0) for c in servos.commands[-n_damp:])
    # the tick timeline stays the gait's (the last gait tick's replies were the fault)
    ticks, _ = scalar_series(data["/joints/FL/q2/setpoint"])
    assert list(ticks) == list(range(1, summary.ticks))


@pytest.mark.parametrize("name", ["sprint", "rotation"])
def test_the_run_moves_the_body_in_the_world_as_the_model_says(tmp_path, robot, name):
    from firmware_tools.model.gait import load_gait
    from firmware_tools.recording.rerun import body_poses
    from firmware_tools.runtime.loop import RuntimeSettings
    from tests.test_runtime import ideal_run

    gait = load_gait(GAITS / f"{name}-dynamic.yaml", robot)
    s = RuntimeSettings(cycles=3)
    log = tmp_path / "run.rrd"
    summary, _, _ = ideal_run(robot, gait, s, recorder=RunRecorder(log, robot, gait, s.rate))
    assert summary.exit_code == 0 and summary.cycles == 3
    data = read_rrd(log)
    t, pos, quat = body_poses(data["/robot"], index="time")
    ends = [tt for tt, x in text_log(data["/events"]) if x == "cycle complete"]
    i = int(np.argmin(np.abs(t - ends[-1])))  # the pose logged with the last cycle's end
    assert abs(t[i] - ends[-1]) < 1e-6  # the same tick (times are sums of periods: 1e-9 off)
    expected = 3 * summary.travel_per_cycle  # the model's distance (m) or angle (rad)
    yaw = _yaw(quat)
    if name == "sprint":
        moved, other = pos[i, 0] - pos[0, 0], abs(yaw[i] - yaw[0])
        assert other < 0.05
        assert abs(pos[i, 1] - pos[0, 1]) < 0.02
    else:
        moved, other = yaw[i] - yaw[0], float(np.hypot(*(pos[i, :2] - pos[0, :2])))
        assert other < 0.02
    # integrated from the grounded feet: within 10 % of the model's travel per cycle
    assert expected > 0 and abs(moved - expected) < 0.10 * expected, (moved, expected)
    # the body stands on the floor (z = 0): the grounded feet touch it
    assert np.all(pos[:, 2] > 0.05)
    # the path follows the body (a turn on the spot may never move it PATH_STEP)
    from firmware_tools.recording.rerun import PATH_STEP, component_series

    paths = [e for e in data if e.startswith("/world/path/")]
    travelled = float(np.max(np.hypot(*(pos[:, :2] - pos[0, :2]).T)))
    assert bool(paths) == (travelled >= PATH_STEP), travelled
    if not paths:
        return

    _, strips = component_series(data[sorted(paths)[-1]], "LineStrips3D:strips")
    last = np.array(strips[-1][0])
    np.testing.assert_allclose(last[-1], pos[-1], atol=0.0021)  # PATH_STEP + float32


def _physics_log(log, robot, gait, cycles: int = 3):
    """A physics run of ``gait`` recorded to ``log`` (``physics --log``'s recorder)."""
    from firmware_tools.physics.check import physics_run

    rec = RunRecorder(log, robot, gait, 200.0, physics=True)
    try:
        return physics_run(gait, robot, cycles=cycles, recorder=rec)
    finally:
        rec.close()


@pytest.mark.parametrize("name", ["sprint", "rotation"])
def test_physics_log_has_mujocos_body_contacts_and_torques(tmp_path, robot, name):
    from firmware_tools.model.gait import load_gait
    from firmware_tools.physics.model import PhysicsModel
    from firmware_tools.recording.layout import PHYSICS_ROBOT_VIEW, TORQUE_VIEW
    from firmware_tools.recording.rerun import blueprint_views, body_poses, component_series

    gait = load_gait(GAITS / f"{name}-dynamic.yaml", robot)
    log = tmp_path / "p.rrd"
    res, summary = _physics_log(log, robot, gait)
    assert not res.fell
    data = read_rrd(log)
    assert PHYSICS_ROBOT_VIEW in blueprint_views(log) and TORQUE_VIEW in blueprint_views(log)
    ticks, pos, quat = body_poses(data["/robot"])
    assert list(ticks) == list(range(1, summary.ticks + 1))
    # the physics result measures from the first gait tick to the tick that completes the
    # last cycle asked for; the same, computed here from the recorded poses
    ends = [tick for tick, e in summary.events if e.describe() == "cycle complete"]
    i = list(ticks).index(ends[res.cycles - 1])
    yaw = _yaw(quat)
    assert abs((pos[i, 0] - pos[0, 0]) - res.distance) < 1e-4  # float32 in the file
    assert abs((pos[i, 1] - pos[0, 1]) - res.drift) < 1e-4
    assert abs((yaw[i] - yaw[0]) - res.yaw) < 1e-3
    if name == "sprint":
        assert res.distance > 0.1  # it travelled
    else:
        assert res.yaw > 0.5  # it turned
    # contacts: on the floor (z ~ 0), normal forces up; standing still at the end of the
    # start-pose hold they carry the robot's weight, and over the gait on average too
    # (sampled once per tick, so short impacts are missed: a loose bound)
    _, pts = component_series(data["/world/contacts"], "Points3D:positions", index="time")
    t, arrows = component_series(data["/world/contact_forces"], "Arrows3D:vectors",
                                 index="time")
    assert len(pts) == len(arrows) > summary.ticks  # the start move's rows too
    z = np.concatenate([np.array(p, dtype=float).reshape(-1, 3)[:, 2] for p in pts if p])
    assert np.all(np.abs(z) < 0.005)
    fz = np.array([np.array(a, dtype=float).reshape(-1, 3)[:, 2].sum() / 0.01 if a else 0.0
                   for a in arrows])  # arrows are 1 cm per N
    assert np.all(fz >= -1e-6)
    weight = float(PhysicsModel(robot).model.body_mass.sum()) * 9.81
    t_at_start = next(tt for tt, x in text_log(data["/events"]) if x.startswith("at start"))
    standing = fz[t < t_at_start - 1e-9][-10:]
    np.testing.assert_allclose(standing, weight, rtol=0.02)
    assert abs(fz[t > t_at_start].mean() - weight) < 0.3 * weight, (fz.mean(), weight)
    # joint torques: one series per joint, a tick each, loaded in stance
    for leg in ("FL", "FR", "RL", "RR"):
        for jn in ("q1", "q2", "q3"):
            tt, tau = scalar_series(data[f"/torques/{leg}/{jn}"])
            assert list(tt) == list(ticks) and np.all(np.isfinite(tau))
        assert np.abs(scalar_series(data[f"/torques/{leg}/q2"])[1]).max() > 0.05


def test_physics_log_shows_where_it_flies(tmp_path, robot):
    """Per gait tick: the loaded feet (count and per foot), each foot's normal force and
    the CG's distance to the loaded support; read back, they give the result's figures."""
    from firmware_tools import LEGS
    from firmware_tools.model.gait import load_gait
    from firmware_tools.physics.model import PhysicsModel
    from firmware_tools.physics.support import load_threshold
    from firmware_tools.recording.layout import CONTACT_VIEW
    from firmware_tools.recording.rerun import blueprint_views, component_series

    gait = load_gait(GAITS / "sprint-dynamic.yaml", robot)
    log = tmp_path / "p.rrd"
    res, summary = _physics_log(log, robot, gait)
    data = read_rrd(log)
    assert CONTACT_VIEW in blueprint_views(log)
    ticks, count = scalar_series(data["/contact/loaded"])
    assert list(ticks) == list(range(1, summary.ticks + 1))
    # the result counts the ticks up to the one that completes the last cycle asked for
    end = [tick for tick, e in summary.events if e.describe() == "cycle complete"][2]
    n = end  # ticks 1 .. end
    measured = count[:n]
    for k in range(5):
        assert np.mean(measured == k) == pytest.approx(getattr(res, f"loaded_{k}"), abs=1e-12)
    assert res.flight > 0.02 and not res.static_ok  # the sprint hops: there is a flight
    # the longest flight, from the recorded counts
    runs, run = [], 0
    for c in measured:
        run = run + 1 if c == 0 else 0
        runs.append(run)
    assert max(runs) / 200.0 == pytest.approx(res.longest_flight, abs=1e-12)
    # per foot: loaded exactly when its normal force is above the threshold (float32 in
    # the file: ticks within 1e-5 N of it are not judged), and the count is their sum
    threshold = load_threshold(PhysicsModel(robot))
    flags = np.array([scalar_series(data[f"/contact/loaded/{leg}"])[1] for leg in LEGS]).T
    forces = np.array([scalar_series(data[f"/contact/force/{leg}"])[1] for leg in LEGS]).T
    assert np.array_equal(flags.sum(axis=1), count)
    clear = np.abs(forces - threshold) > 1e-5
    assert np.array_equal((flags > 0.5)[clear], (forces > threshold)[clear])
    assert forces.max() > 4.0 and np.all(forces >= 0.0)
    # the CG's distance to the loaded support: none with no foot loaded; outside by more
    # than d_zs on the result's fraction of the ticks (within the float32 rounding)
    _, dist = scalar_series(data["/stability/loaded_support"])
    dist = dist[:n]
    assert np.all(np.isnan(dist) == (measured == 0))
    outside = np.isnan(dist) | (dist > robot.d_zs)
    near = np.abs(dist - robot.d_zs) < 1e-6
    assert abs(np.mean(outside) - res.outside_support) <= np.mean(near) + 1e-12
    # within d_zs of the support at times, outside it at others: both are in the file
    assert np.nanmin(dist) < robot.d_zs and np.any(outside)
    # the 3D view: the loaded feet's outline and the CG on the floor
    _, strips = component_series(data["/world/support/polygon"], "LineStrips3D:strips")
    assert len(strips) == summary.ticks
    _, cg = component_series(data["/world/support/cg"], "Points3D:positions")
    assert np.allclose(np.array([c[0] for c in cg])[:, 2], 0.0)


def test_physics_log_of_a_crawl_shows_the_group_in_the_air_and_the_support(tmp_path, robot,
                                                                           monkeypatch):
    """A crawl (four one-leg groups) on the physics: per gait tick the group in the air as
    the engine's events say, and the loaded feet's outline and the CG on the floor as the
    support sampler measured them, coloured by its distance."""
    from firmware_tools import LEGS
    from firmware_tools.model.templates import CrawlShape, crawl_gait
    from firmware_tools.physics import support as support_mod
    from firmware_tools.recording.layout import PHYSICS_SUPPORT_VIEW
    from firmware_tools.recording.rerun import (
        INSIDE,
        OUTSIDE,
        blueprint_views,
        component_series,
        text_document,
    )

    # a crawl that rocks (the template before its parameters were searched: 20 % of its
    # ticks outside), so both verdicts' colours are in one cycle's file
    gait = crawl_gait(robot, "sprint", stride=0.06, reach=0.08, height=0.12, lift=0.015,
                      max_shift=0.03, margin=0.025, order=("RL", "FL", "RR", "FR"),
                      shape=CrawlShape(3, 6), hover=0.003)
    assert gait.phases.n_groups == 4
    sampled = []  # the sampler's own values each gait tick: (last, feet (4, 3), CG (3,))
    sample = support_mod.SupportSampler.sample

    def watched(self, count=True):
        sample(self, count)
        sampled.append((self.last.copy(), np.array(self.d.site_xpos[self.pm.foot_sites]),
                        np.array(self.d.subtree_com[0])))

    monkeypatch.setattr(support_mod.SupportSampler, "sample", watched)
    log = tmp_path / "crawl.rrd"
    res, summary = _physics_log(log, robot, gait, cycles=1)
    assert summary.cycles >= 1 and not res.fell
    assert len(sampled) == summary.ticks
    data = read_rrd(log)
    assert PHYSICS_SUPPORT_VIEW in blueprint_views(log)
    doc = text_document(data["/gait/phases"]).splitlines()
    assert doc[0] == "phases: [RL] -> [FL] -> [RR] -> [FR]" and "lift-off rule: sequence" in doc
    # the group in the air, from the run's lift-offs and touch-downs (by tick)
    down = np.ones(4, dtype=bool)
    group = gait.phases.group_of
    expected = []
    by_tick: dict[int, list] = {}
    for tick, e in summary.events:
        by_tick.setdefault(tick, []).append(e)
    for tick in range(1, summary.ticks + 1):
        for e in by_tick.get(tick, []):
            if e.kind in ("lift-off", "touch-down"):
                down[e.leg] = e.kind == "touch-down"
        assert (~down).sum() <= 1  # a crawl: one leg in the air at a time
        expected.append(float(group[~down][0]) if not down.all() else -1.0)
    ticks, air = scalar_series(data["/gait/in_air"])
    assert list(ticks) == list(range(1, summary.ticks + 1))
    np.testing.assert_array_equal(air, expected)
    lifted = [g for i, g in enumerate(air) if g >= 0 and (i == 0 or air[i - 1] != g)]
    assert lifted[:4] == [0.0, 1.0, 2.0, 3.0]  # A, B, C, D: the lift-off order
    for i, leg in enumerate(LEGS):
        _, flags = scalar_series(data[f"/gait/grounded/{leg}"])
        np.testing.assert_array_equal(flags == 0.0, air == group[i])
    # the CG's signed distance: the sampler's, tick for tick
    _, dist = scalar_series(data["/stability/loaded_support"])
    want = np.array([s[0][1] for s in sampled])
    assert np.all(np.isfinite(want))  # a crawl never flies
    np.testing.assert_allclose(dist, want, rtol=0, atol=1e-9)
    # the loaded feet's outline on the floor, closed, through the loaded feet (float32)
    _, strips = component_series(data["/world/support/polygon"], "LineStrips3D:strips")
    _, colors = component_series(data["/world/support/polygon"], "LineStrips3D:colors")
    _, cg = component_series(data["/world/support/cg"], "Points3D:positions")
    _, cg_colors = component_series(data["/world/support/cg"], "Points3D:colors")
    assert len(strips) == len(cg) == len(colors) == len(cg_colors) == summary.ticks
    counts = []
    for (last, feet, com), strip, (c,), color, color_cg in zip(sampled, strips, cg, colors,
                                                               cg_colors, strict=True):
        loaded = last[2:6] > 0.5
        n = int(loaded.sum())
        counts.append(n)
        pts = np.array(strip[0], dtype=float).reshape(-1, 3)
        assert np.all(pts[:, 2] == 0.0)
        if n >= 3:
            assert len(pts) == n + 1 and np.array_equal(pts[0], pts[-1])
            pts = pts[:-1]
        assert len(pts) == n
        np.testing.assert_allclose(np.sort(pts[:, :2], axis=0),
                                   np.sort(feet[loaded, :2], axis=0), atol=1e-6)
        np.testing.assert_allclose(c, [com[0], com[1], 0.0], atol=1e-6)
        outside = last[1] > robot.d_zs
        rgba = (OUTSIDE if outside else INSIDE).tolist()
        packed = int.from_bytes(bytes(rgba), "big")  # rerun stores 0xRRGGBBAA
        assert color[0] == packed and color_cg[0] == packed
    assert {3, 4} <= set(counts)  # three feet down while a leg swings, four between
    outside = want > robot.d_zs
    assert outside.any() and (~outside).any()  # both colours are in the file


@pytest.mark.parametrize("display", [None, ":999"])
def test_replay_without_a_display_says_to_use_web(tmp_path, display):
    """No $DISPLAY / $WAYLAND_DISPLAY: refused before the viewer starts; a display that
    cannot be opened (the viewer dies with winit's error): the same one line."""
    log = tmp_path / "sim.rrd"
    assert cli("simulate", "trot-sprint", "--log", str(log)).returncode == 0
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")}
    if display:
        env["DISPLAY"] = display
    res = subprocess.run([sys.executable, "-m", "firmware_tools", "replay", str(log),
                          "--grpc-port", str(free_port())], cwd=REPO_ROOT, env=env,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert f"replay {log} --web" in lines[0] and "cannot open a window" in lines[0]
    if display:
        assert "X server" in lines[0]  # what the viewer said, in a word


def test_the_native_viewer_binds_its_port_to_localhost(tmp_path, monkeypatch):
    """The command the native viewer gets: the data port on 127.0.0.1 (rerun's default
    is 0.0.0.0), on the --grpc-port given."""
    from firmware_tools.cli import replay

    log = tmp_path / "sim.rrd"
    assert cli("simulate", "trot-sprint", "--log", str(log)).returncode == 0
    seen = {}

    def fake(cmd, env, path):
        seen["cmd"] = cmd
        return 0

    monkeypatch.setattr(replay, "native_viewer", fake)
    monkeypatch.setenv("DISPLAY", ":0")
    from firmware_tools.cli import main

    assert main(["replay", str(log), "--grpc-port", "12345"]) == 0
    cmd = seen["cmd"]
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1" and cmd[cmd.index("--port") + 1] == "12345"


# ------------------------------------------- replay: what is not a recording, busy ports


@pytest.fixture
def no_viewer(monkeypatch):
    """``replay`` in-process with the viewer never started: a test that got as far as
    starting it fails instead of replacing the test process (``os.execve``)."""
    from firmware_tools.cli import replay

    def refuse(*args, **kwargs):
        raise AssertionError("the viewer was started")

    monkeypatch.setattr(replay.os, "execve", refuse)
    monkeypatch.setattr(replay, "native_viewer", refuse)
    monkeypatch.setenv("DISPLAY", ":0")
    return replay


def _replay_line(capsys, *argv) -> str:
    from firmware_tools.cli import main

    assert main(["replay", *argv]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


RRD_HEAD = b"RRF2" + b"\x00" * 8  # enough to pass the header check


def _not_recordings(tmp_path):
    """name -> (path, words its error must hold)."""
    folder = tmp_path / "runs"
    folder.mkdir()
    (folder / "sprint.rrd").write_bytes(RRD_HEAD)
    empty_folder = tmp_path / "empty-folder.rrd"
    empty_folder.mkdir()
    fifo = tmp_path / "fifo.rrd"
    os.mkfifo(fifo)
    text = tmp_path / "gait.rrd"
    text.write_text((GAITS / "sprint-dynamic.yaml").read_text())
    binary = tmp_path / "garbage.rrd"
    binary.write_bytes(bytes(range(256)))
    empty = tmp_path / "empty.rrd"
    empty.write_bytes(b"")
    return {
        "missing": (tmp_path / "nothing.rrd", "no such file; give a recording"),
        "directory": (folder, "is a directory, not a recording; it holds sprint.rrd: give "
                      "one of them"),
        "empty directory": (empty_folder, "is a directory, not a recording; give the FILE.rrd"),
        "fifo": (fifo, "is a FIFO (named pipe), not a recording file"),
        "device": (Path("/dev/null"), "is a device, not a recording file"),
        "text": (text, "is not a rerun recording (a text file without rerun's RRF header)"),
        "binary": (binary, "is not a rerun recording (a binary file"),
        "empty": (empty, "is empty, not a rerun recording"),
    }


@pytest.mark.parametrize("mode", [[], ["--summary"], ["--web"]])
def test_replay_names_what_a_path_is_when_it_is_not_a_recording(tmp_path, capsys, no_viewer,
                                                                 mode):
    for name, (path, words) in _not_recordings(tmp_path).items():
        line = _replay_line(capsys, str(path), *mode)
        assert f"error: {path}: " in line and words in line, (name, line)
        assert "no such recording" not in line


def test_replay_web_on_a_port_in_use_names_it_and_a_port_to_try(tmp_path, capsys, no_viewer):
    log = tmp_path / "sim.rrd"
    log.write_bytes(RRD_HEAD)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        line = _replay_line(capsys, str(log), "--web", "--port", str(port), "--grpc-port",
                            str(free_port()))
        m = re.fullmatch(rf"firmware-tools replay: error: port {port} on 127\.0\.0\.1 is "
                         rf"already in use \(another viewer, or another program\); try "
                         rf"--port (\d+)", line)
        assert m, line
        other = int(m.group(1))
        assert other != port and no_viewer._bind_problem(other) is None  # free to try
        # the data server's port, by --web and by the native viewer
        for mode in (["--web", "--port", str(free_port())], []):
            line = _replay_line(capsys, str(log), *mode, "--grpc-port", str(port))
            assert f"port {port} on 127.0.0.1 is already in use" in line
            assert "try --grpc-port " in line and "Traceback" not in line
    line = _replay_line(capsys, str(log), "--web", "--port", "7", "--grpc-port", "7")
    assert "--port and --grpc-port are both 7" in line


@pytest.mark.parametrize("value", ["0", "70000", "http"])
def test_replay_ports_out_of_range_are_one_line(capsys, value):
    from firmware_tools.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["replay", "x.rrd", "--web", "--port", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"invalid port (1-65535) value: '{value}'" in err[0]
