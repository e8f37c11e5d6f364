"""rerun logging: runs, simulations and optimiser progress, batched so the loop stays fast.

Timelines: ``time`` (seconds, a duration: the whole run, from the pre-flight on) and
``tick`` (a sequence: the gait's ticks only, as the run summary counts them). Entities:

- ``joints/{LEG}/{q1,q2,q3}/setpoint`` and ``.../feedback`` (rad, model angles;
  feedback only on the robot), scalars; the start-pose move and the final stop
  (damping, the exit's replies) are logged on the ``time`` timeline only;
- ``robot`` (the body's pose in the world, a transform each tick), ``robot/body``
  (static) and ``robot/legs`` (hip, coxa end, knee, foot of each leg as line strips,
  from the FK), in the robot frame under that pose, ``RIGHT_HAND_Z_UP``, ground z = 0;
- ``robot/feet/{LEG}`` points, green when grounded, orange in swing; ``robot/cg``;
  ``robot/support`` (the support line or polygon of the grounded feet);
  ``stability/distance`` (the CG's distance to the support, m) scalar;
- ``world/path/{n}`` the body's path so far (line strips, in pieces), and on the
  physics: ``world/contacts`` (MuJoCo's contact points), ``world/contact_forces``
  (their normal forces, arrows of 1 cm per N) and ``torques/{LEG}/{q1,q2,q3}`` (N·m);
  the static-walking sample of each gait tick (physics/support.py): ``contact/loaded``
  (feet loaded, 0-4), ``contact/force/{LEG}`` (the floor's normal force on each foot,
  N), ``contact/loaded/{LEG}`` (1 loaded, 0 not), ``stability/loaded_support`` (the CG's
  signed distance to the loaded feet's support, m, negative inside; none with no foot
  loaded), ``world/support/polygon`` (the loaded feet's outline on the floor, a closed
  line strip in world coordinates) and ``world/support/cg`` (the CG's ground
  projection), both green with the CG inside or within d_zs of it, red outside by more
  than d_zs or in flight;
- ``gait/phases`` (static text: the gait's leg groups in lift-off order, their labels
  and its lift-off rule), ``gait/in_air`` (per gait tick, the group with a leg in the
  air: 0 = A, 1 = B, ..., -1 with four feet down; the engine lifts one group at a time)
  and ``gait/grounded/{LEG}`` (1 grounded, 0 in swing: the engine's support);
- ``events`` text log: the start-pose move, lift-off, touch-down, cycle ends, the
  stop, faults;
- ``optimiser/best/{1..5}``, ``optimiser/mean`` on the ``generation`` timeline.

The body's pose: on the physics, MuJoCo's torso pose each tick; elsewhere it is
integrated from the model (:func:`integrate_body`): the grounded feet stay where they
are in the world, so each tick the body moves by the rigid motion that best maps the
grounded feet back onto where they were.

The loop only appends to a buffer; a worker thread turns a batch into
``send_columns`` calls every ``flush_interval`` seconds. :meth:`close` (called on
every path, fault and signal included) sends what is left and flushes the file.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from firmware_tools import JOINTS, LEGS
from firmware_tools.model import kinematics
from firmware_tools.model.fitness import support_distance
from firmware_tools.model.phases import REPORT_GROUPS, Phases
from firmware_tools.model.robot import RobotDescription
from firmware_tools.recording.layout import optimiser_blueprint, run_blueprint

# Analytics. rerun (0.41) reads no RERUN_ANALYTICS variable: its viewer decides from
# ``analytics.json`` in its config folder, ``$XDG_CONFIG_HOME/rerun`` (else
# ``~/.config/rerun``), unless $FORCE_RERUN_ANALYTICS or $CI is set. Writing to files
# (what this module does) sends nothing. So every rerun process firmware-tools starts
# gets a config home of its own whose analytics.json says disabled: the user's own
# ~/.config/rerun is never read, created or changed.
ANALYTICS_CONFIG_HOME_ENV = "XDG_CONFIG_HOME"


def rerun_executable() -> str | None:
    """The rerun viewer binary itself (not the Python launcher), or None."""
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).parent / "rerun"
        if exe.exists():
            return str(exe)
    except ImportError:
        pass
    return shutil.which("rerun")


def analytics_config_home() -> Path:
    """The config home given to the rerun processes firmware-tools starts (a cache: it
    holds only rerun's analytics.json, rebuilt when missing)."""
    import platformdirs

    return Path(platformdirs.user_cache_dir("firmware-tools", appauthor=False)) / "rerun-config"


def analytics_disabled(home: str | os.PathLike[str]) -> bool:
    """Whether rerun's analytics.json under config home ``home`` says disabled."""
    try:
        cfg = json.loads((Path(home) / "rerun" / "analytics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(cfg, dict) and cfg.get("analytics_enabled") is False


def disable_analytics(home: str | os.PathLike[str], exe: str | None = None) -> Path:
    """Make ``home`` a rerun config home with analytics disabled; returns ``home``.

    rerun writes its own file (``rerun analytics disable`` with ``home`` as its config
    home, its data folder inside too, and $CI set so that even this first run starts no
    analytics pipeline); without a rerun binary, the file is written in rerun 0.41's format.
    """
    home = Path(home).absolute()  # rerun ignores a relative XDG_CONFIG_HOME
    if analytics_disabled(home):
        return home
    home.mkdir(parents=True, exist_ok=True)
    exe = exe or rerun_executable()
    if exe:
        env = dict(os.environ, XDG_CONFIG_HOME=str(home), XDG_DATA_HOME=str(home / "data"),
                   CI="1")
        env.pop("FORCE_RERUN_ANALYTICS", None)
        try:
            subprocess.run([exe, "analytics", "disable"], env=env, capture_output=True,
                           timeout=60, check=False)
        except (OSError, subprocess.SubprocessError):
            pass
    if not analytics_disabled(home):
        import uuid

        from firmware_tools.io.fileio import atomic_write_text

        config = home / "rerun" / "analytics.json"
        atomic_write_text(config, json.dumps({
            "analytics_enabled": False, "analytics_id": uuid.uuid4().hex, "metadata": {},
            "config_file_path": str(config),
            "data_dir_path": str(home / "data" / "rerun" / "analytics")}))
    return home


def analytics_off_env(env: Mapping[str, str] | None = None,
                      home: str | os.PathLike[str] | None = None,
                      exe: str | None = None) -> dict[str, str]:
    """``env`` (default: this process's) for a rerun process with analytics off: its
    config home is ``home`` (default :func:`analytics_config_home`), made disabled.

    Without ``home``, a config home whose rerun config already says disabled (the user
    opted out, or the tests' and CI's own) is kept as it is: rerun only reads it. Else
    the user's own config home stays first in ``XDG_CONFIG_DIRS``, so what else the
    viewer reads through the XDG search path (the default browser for ``--web``, GTK
    settings) is still the user's; rerun's own config is only ever the config home's.
    """
    out = dict(os.environ if env is None else env)
    own = out.get(ANALYTICS_CONFIG_HOME_ENV) or str(Path(out.get("HOME", "~")).expanduser()
                                                    / ".config")
    if home is None and analytics_disabled(own):
        return out
    dirs = [own, *(out.get("XDG_CONFIG_DIRS") or "/etc/xdg").split(os.pathsep)]
    out["XDG_CONFIG_DIRS"] = os.pathsep.join(dict.fromkeys(d for d in dirs if d))
    out[ANALYTICS_CONFIG_HOME_ENV] = str(disable_analytics(home or analytics_config_home(), exe))
    return out


GROUNDED = np.array([40, 180, 70, 255], dtype=np.uint8)
# the CG on the floor and the loaded feet's outline: inside (or within d_zs), outside
INSIDE = np.array([40, 200, 80, 255], dtype=np.uint8)
OUTSIDE = np.array([230, 30, 30, 255], dtype=np.uint8)
SWING = np.array([240, 140, 30, 255], dtype=np.uint8)
# q1, q2, q3 in every leg's plot: feedback in these, setpoints darker and thinner
JOINT_COLORS = [np.array(c, dtype=np.uint8) for c in
                ((240, 90, 80, 255), (90, 210, 90, 255), (90, 150, 250, 255))]
FORCE_SCALE = 0.01  # m of arrow per N of contact normal force
PATH_STEP = 0.002  # m: the body's path keeps a point when the body moved this far
PATH_PIECE = 256  # points per path entity (a piece is re-sent as it grows)


def open_stream(path: str | Path, name: str, blueprint: object = None):  # noqa: ANN201
    """A recording stream (rerun.RecordingStream) writing to ``path`` (an .rrd file), with
    ``blueprint`` as the layout the viewer opens it with."""
    import rerun as rr

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("firmware_tools")
    rec.save(str(path), default_blueprint=blueprint)
    rec.send_recording_name(name)
    return rec


def rigid_step(before: np.ndarray, after: np.ndarray) -> tuple[float, np.ndarray]:
    """(yaw, translation (2,)) of the planar rigid motion that best maps the points
    ``after`` (n, 2) onto ``before`` (least squares, Kabsch): what the body did when
    feet that stood still in the world moved from ``before`` to ``after`` in its frame.
    One point: a translation; none: no motion."""
    if len(after) == 0:
        return 0.0, np.zeros(2)
    c0, c1 = before.mean(axis=0), after.mean(axis=0)
    if len(after) == 1:
        return 0.0, c0 - c1
    a, b = after - c1, before - c0
    h = a.T @ b
    yaw = float(np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1]))
    c, s = np.cos(yaw), np.sin(yaw)
    return yaw, c0 - np.array([[c, -s], [s, c]]) @ c1


def integrate_body(feet: np.ndarray, grounded: np.ndarray, r_e: float,
                   pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                   prev: tuple[np.ndarray, np.ndarray] | None = None
                   ) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The body's world pose over ticks from the model alone (no physics).

    ``feet`` (N, 4, 3) robot-frame feet, ``grounded`` (N, 4). A foot grounded on two
    successive ticks is taken to stand still in the world, so the body makes the rigid
    motion of :func:`rigid_step` over those feet; its height is the mean grounded foot's
    height above the floor (z = 0, the feet are spheres of radius ``r_e``). ``pose`` is
    (x, y, yaw) before the first row, ``prev`` the (feet, grounded) of the row before it.
    Returns ((N, 4): x, y, z, yaw per row) and the pose after the last row, so a
    recording integrates batch after batch."""
    x, y, yaw = pose
    out = np.empty((len(feet), 4))
    for r in range(len(feet)):
        f, g = feet[r], grounded[r]
        if prev is not None:
            both = g & prev[1]
            dyaw, dt = rigid_step(prev[0][both, :2], f[both, :2])
            c, s = np.cos(yaw), np.sin(yaw)
            x += c * dt[0] - s * dt[1]
            y += s * dt[0] + c * dt[1]
            yaw += dyaw
        z = -float(f[g, 2].mean()) + r_e if g.any() else (out[r - 1, 2] if r else
                                                          -float(f[:, 2].mean()) + r_e)
        out[r] = (x, y, z, yaw)
        prev = (f, g)
    return out, (x, y, yaw)


def gait_phases(gait: object) -> Phases:
    """The phase structure a recording labels its groups by: the gait's, or the report's
    two diagonal groups for an object without one."""
    phases = getattr(gait, "phases", None)
    return phases if isinstance(phases, Phases) else Phases(REPORT_GROUPS, (0, 0))


def phases_text(phases: Phases, sync: str | None = None) -> str:
    """The ``gait/phases`` document: the structure on its first line (``phases: [FL, RR]
    -> [FR, RL]``), then each group's label and legs and what ``gait/in_air`` holds."""
    labels = ", ".join(f"{phases.label(g)} [{phases.names(g)}]" for g in range(phases.n_groups))
    values = ", ".join(f"{g} = {phases.label(g)}" for g in range(phases.n_groups))
    lines = [f"phases: {phases.describe()}", f"groups (lift-off order): {labels}",
             f"gait/in_air: {values}, -1 = four feet down"]
    if sync:
        lines.append(f"lift-off rule: {sync}")
    return "\n".join(lines)


def in_air_groups(grounded: np.ndarray, group_of: np.ndarray) -> np.ndarray:
    """Per row of ``grounded`` (N, 4): the group with a leg in the air, -1 for none (with
    more than one, which the engine's lift-off rules never allow, the first)."""
    air = ~np.asarray(grounded, dtype=bool)
    groups = np.where(air, np.asarray(group_of)[None, :], np.iinfo(np.int64).max).min(axis=1)
    return np.where(air.any(axis=1), groups, -1)


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of rotations by ``yaw`` about z."""
    q = np.zeros((len(yaw), 4))
    q[:, 2], q[:, 3] = np.sin(yaw / 2), np.cos(yaw / 2)
    return q


class RunRecorder:
    """Logs a run or a simulation (see the module docstring); cheap per tick.

    ``physics``: the recording of a physics check; the layout adds the joint torques
    and the world pose comes from :meth:`physics` (MuJoCo) instead of the model."""

    def __init__(self, path: str | Path, robot: RobotDescription, gait: object, rate: float,
                 flush_interval: float = 0.25, with_feedback: bool = True,
                 physics: bool = False) -> None:
        import rerun as rr

        self.rr = rr
        self.path = Path(path)
        self.robot = robot
        self.with_feedback = with_feedback
        self.phases = gait_phases(gait)
        self._group_of = self.phases.group_of
        self.rec = open_stream(path, f"{getattr(gait, 'name', 'gait')}",
                               run_blueprint(with_feedback, physics=physics))
        self._buf: list[tuple] = []
        self._interval_ticks = max(1, int(flush_interval * rate))
        self._queue: queue.Queue = queue.Queue()
        self._worker = threading.Thread(target=self._work, name="rerun-recorder", daemon=True)
        self._worker.start()
        self.ticks = 0
        self.events: list[tuple[float, str, str]] = []
        self._closed = False
        self._world: tuple | None = None  # the physics state for the next tick / motion
        self._support: tuple | None = None  # the static-walking sample for the next tick
        self._mbuf: list[tuple] = []  # ticks outside the gait, buffered
        # the worker's state: the integrated pose, the last row's feet, the path
        self._pose = (0.0, 0.0, 0.0)
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._z = float("nan")
        self._path: list[np.ndarray] = []
        self._piece = 0
        rec = self.rec
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        m = robot.mounts
        body = [m[0], m[1], m[3], m[2], m[0]]  # FL, FR, RR, RL: the hip mounts
        rec.log("robot/body", rr.LineStrips3D([body], colors=[[120, 120, 200, 255]]),
                static=True)
        ph = self.phases
        rec.log("gait/phases", rr.TextDocument(phases_text(ph, getattr(gait, "sync", None))),
                static=True)
        rec.log("gait/in_air", rr.SeriesLines(names="group in the air: " + ", ".join(
            f"{g} {ph.label(g)} [{ph.names(g)}]" for g in range(ph.n_groups)) + "; -1 none",
            widths=[2.0]), static=True)
        for leg in LEGS:
            rec.log(f"gait/grounded/{leg}", rr.SeriesLines(names=f"{leg} grounded (engine)"),
                    static=True)
        for leg in LEGS:
            for j, color in zip(JOINTS, JOINT_COLORS, strict=True):
                rec.log(f"joints/{leg}/{j}/setpoint", rr.SeriesLines(
                    names=f"{leg} {j} setpoint", colors=[color // 2 + 64], widths=[1.0]),
                    static=True)
                if with_feedback:
                    rec.log(f"joints/{leg}/{j}/feedback", rr.SeriesLines(
                        names=f"{leg} {j} feedback", colors=[color], widths=[2.0]), static=True)
                if physics:
                    rec.log(f"torques/{leg}/{j}", rr.SeriesLines(names=f"{leg} {j} torque"),
                            static=True)
        if physics:  # the static-walking series' names (physics/support.py)
            rec.log("contact/loaded", rr.SeriesLines(names="feet loaded", widths=[2.0]),
                    static=True)
            for leg in LEGS:
                rec.log(f"contact/force/{leg}", rr.SeriesLines(names=f"{leg} normal force (N)"),
                        static=True)
                rec.log(f"contact/loaded/{leg}", rr.SeriesLines(names=f"{leg} loaded"),
                        static=True)
            rec.log("stability/loaded_support", rr.SeriesLines(
                names="CG to the loaded feet's support, MuJoCo (m, < 0 inside)"), static=True)

    # ------------------------------------------------------------ from the loop
    def physics(self, t: float, position: np.ndarray, quaternion: np.ndarray,
                contacts: np.ndarray, forces: np.ndarray, torques: np.ndarray) -> None:
        """The simulated world for the next :meth:`tick` (or :meth:`motion`): the body's
        ``position`` (3,) and ``quaternion`` (w, x, y, z, MuJoCo's order), the contact
        points (n, 3) and their normal forces (n, 3, N), the joint torques (4, 3, N·m)."""
        self._world = (np.array(position, dtype=float), np.array(quaternion, dtype=float),
                       np.array(contacts, dtype=float).reshape(-1, 3),
                       np.array(forces, dtype=float).reshape(-1, 3),
                       np.array(torques, dtype=float).reshape(4, 3))

    def support(self, t: float, forces: np.ndarray, loaded: np.ndarray, distance: float,
                feet: np.ndarray, cg: np.ndarray) -> None:
        """The static-walking sample for the next :meth:`tick` (physics/support.py): the
        floor's normal force on each foot (4,) N, which feet are loaded (4,), the CG's
        signed distance to their support (m; ``inf`` with none), the feet (4, 3) and the
        CG (3,) in the world."""
        self._support = (np.array(forces, dtype=float).reshape(4),
                         np.array(loaded, dtype=bool).reshape(4), float(distance),
                         np.array(feet, dtype=float).reshape(4, 3),
                         np.array(cg, dtype=float).reshape(3))

    def tick(self, tick: int, t: float, setpoint: np.ndarray, feedback: np.ndarray | None,
             grounded: np.ndarray, targets: np.ndarray) -> None:
        world, self._world = self._world, None
        support, self._support = self._support, None
        if self._mbuf:
            self._flush_motion()
        self._buf.append((tick, t, setpoint.copy(),
                          None if feedback is None else feedback.copy(), grounded.copy(), world,
                          support))
        self.ticks += 1
        if len(self._buf) >= self._interval_ticks:
            self._queue.put(self._buf)
            self._buf = []

    def motion(self, t: float, setpoint: np.ndarray | None, feedback: np.ndarray | None,
               phase: str) -> None:
        """One tick outside the gait (``phase``: the start-pose move, the damping of a
        safe stop, the exit's replies): joints and legs on the ``time`` timeline only,
        so the ``tick`` timeline stays the gait's. Buffered like the ticks."""
        world, self._world = self._world, None
        if self._buf:  # the gait's rows first: the worker sends in order
            self._queue.put(self._buf)
            self._buf = []
        self._mbuf.append((t, None if setpoint is None else np.array(setpoint, float),
                           None if feedback is None else np.array(feedback, float), phase,
                           world))
        if len(self._mbuf) >= self._interval_ticks:
            self._flush_motion()

    def _flush_motion(self) -> None:
        if self._mbuf:
            self._queue.put(("motion", self._mbuf))
            self._mbuf = []

    def event(self, t: float, text: str, level: str = "info") -> None:
        rr = self.rr
        self.events.append((t, text, level))
        lvl = {"info": rr.TextLogLevel.INFO, "warn": rr.TextLogLevel.WARN,
               "error": rr.TextLogLevel.ERROR}.get(level, rr.TextLogLevel.INFO)
        self._queue.put(("event", t, self.ticks, text, lvl))

    def close(self) -> None:
        """Send what is buffered and flush the file (every path, faults included)."""
        if self._closed:
            return
        self._closed = True
        if self._buf:
            self._queue.put(self._buf)
            self._buf = []
        self._flush_motion()
        self._queue.put(None)
        self._worker.join(timeout=30)
        self.rec.flush()
        self.rec.disconnect()

    # ------------------------------------------------------------- the worker
    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                if isinstance(item, tuple) and item[0] == "event":
                    _, t, tick, text, lvl = item
                    self.rec.set_time("time", duration=t)
                    self.rec.set_time("tick", sequence=tick)
                    self.rec.log("events", self.rr.TextLog(text, level=lvl))
                elif isinstance(item, tuple):
                    self._send_motion(item[1])
                else:
                    self._send_batch(item)
            except Exception as exc:  # noqa: BLE001 - logging must never stop the robot
                self.rec.log("events", self.rr.TextLog(f"logging error: {exc}",
                                                       level=self.rr.TextLogLevel.WARN))

    def _send_motion(self, rows: list[tuple]) -> None:
        """Ticks outside the gait, on the ``time`` timeline only (see :meth:`motion`)."""
        rr, rec = self.rr, self.rec
        times = np.array([r[0] for r in rows], dtype=np.float64)
        nan = np.full((4, 3), np.nan)
        sp = np.array([nan if r[1] is None else r[1] for r in rows])
        fb = np.array([nan if r[2] is None else r[2] for r in rows])
        for i, leg in enumerate(LEGS):
            for j, jn in enumerate(JOINTS):
                for what, v in (("setpoint", sp), ("feedback", fb)):
                    if what == "feedback" and not self.with_feedback:
                        continue
                    ok = np.isfinite(v[:, i, j])
                    if ok.any():
                        rec.send_columns(f"joints/{leg}/{jn}/{what}",
                                         indexes=[rr.TimeColumn("time", duration=times[ok])],
                                         columns=rr.Scalars.columns(scalars=v[ok, i, j]))
        pose = np.where(np.isfinite(fb), fb, sp)
        ok = np.isfinite(pose).all(axis=(1, 2))
        if not ok.any():
            return
        n = int(ok.sum())
        idx = [rr.TimeColumn("time", duration=times[ok])]
        pts = kinematics.leg_points(pose[ok], self.robot)  # (n, 4, 4, 3)
        rec.send_columns("robot/legs", indexes=idx, columns=rr.LineStrips3D.columns(
            strips=list(pts.reshape(n * 4, 4, 3))).partition([4] * n))
        for i, leg in enumerate(LEGS):
            rec.send_columns(f"robot/feet/{leg}", indexes=idx, columns=rr.Points3D.columns(
                positions=pts[:, i, 3], colors=np.tile(GROUNDED, (n, 1)),
                radii=np.full(n, self.robot.r_e)))
        worlds = [r[4] for r, good in zip(rows, ok, strict=True) if good]
        if all(w is not None for w in worlds):
            self._send_world(times[ok], worlds)
            return
        x, y, yaw = self._pose  # outside the gait the body stands where it was
        z = self._z if np.isfinite(self._z) else \
            -float(pts[0, :, 3, 2].mean()) + self.robot.r_e
        rec.send_columns("robot", indexes=idx, columns=rr.Transform3D.columns(
            translation=np.tile([x, y, z], (n, 1)), quaternion=_yaw_quat(np.full(n, yaw))))

    def _send_world(self, times: np.ndarray, worlds: list[tuple],
                    ticks: np.ndarray | None = None) -> np.ndarray:
        """MuJoCo's body pose, contacts and torques; returns the positions (N, 3)."""
        rr, rec = self.rr, self.rec
        idx = [rr.TimeColumn("time", duration=times)]
        if ticks is not None:
            idx.append(rr.TimeColumn("tick", sequence=ticks))
        pos = np.array([w[0] for w in worlds])
        wxyz = np.array([w[1] for w in worlds])
        quat = np.column_stack([wxyz[:, 1:], wxyz[:, :1]])  # rerun: x, y, z, w
        rec.send_columns("robot", indexes=idx, columns=rr.Transform3D.columns(
            translation=pos, quaternion=quat))
        counts = [len(w[2]) for w in worlds]
        points = np.concatenate([w[2] for w in worlds]) if sum(counts) else np.zeros((0, 3))
        forces = np.concatenate([w[3] for w in worlds]) if sum(counts) else np.zeros((0, 3))
        rec.send_columns("world/contacts", indexes=idx, columns=rr.Points3D.columns(
            positions=points, radii=np.full(len(points), 0.004),
            colors=np.tile([230, 60, 200, 255], (len(points), 1))).partition(counts))
        rec.send_columns("world/contact_forces", indexes=idx, columns=rr.Arrows3D.columns(
            origins=points, vectors=forces * FORCE_SCALE,
            colors=np.tile([230, 60, 200, 255], (len(points), 1))).partition(counts))
        tau = np.array([w[4] for w in worlds])
        for i, leg in enumerate(LEGS):
            for j, jn in enumerate(JOINTS):
                rec.send_columns(f"torques/{leg}/{jn}", indexes=idx,
                                 columns=rr.Scalars.columns(scalars=tau[:, i, j]))
        return pos

    def _send_path(self, times: np.ndarray, ticks: np.ndarray, pos: np.ndarray) -> None:
        """The body's path so far as a line strip, grown by this batch (in pieces of at
        most PATH_PIECE points, so a long run re-sends little)."""
        grew = False
        for p in pos:
            if not self._path or np.linalg.norm(p - self._path[-1]) >= PATH_STEP:
                if len(self._path) >= PATH_PIECE:
                    self._piece += 1
                    self._path = self._path[-1:]  # the next piece starts where this ended
                self._path.append(np.array(p))
                grew = True
        if grew and len(self._path) > 1:
            rr = self.rr
            self.rec.set_time("time", duration=float(times[-1]))
            self.rec.set_time("tick", sequence=int(ticks[-1]))
            self.rec.log(f"world/path/{self._piece:04d}", rr.LineStrips3D(
                [np.array(self._path)], colors=[[250, 200, 40, 255]], radii=[0.002]))

    def _send_batch(self, batch: list[tuple]) -> None:
        rr, rec = self.rr, self.rec
        ticks = np.array([b[0] for b in batch], dtype=np.int64)
        times = np.array([b[1] for b in batch], dtype=np.float64)
        sp = np.array([b[2] for b in batch])  # (N, 4, 3)
        has_fb = self.with_feedback and batch[0][3] is not None
        fb = np.array([b[3] for b in batch]) if has_fb else None
        grounded = np.array([b[4] for b in batch], dtype=bool)  # (N, 4)
        n = len(batch)
        idx = [rr.TimeColumn("time", duration=times), rr.TimeColumn("tick", sequence=ticks)]
        for i, leg in enumerate(LEGS):
            for j, jn in enumerate(JOINTS):
                rec.send_columns(f"joints/{leg}/{jn}/setpoint", indexes=idx,
                                 columns=rr.Scalars.columns(scalars=sp[:, i, j]))
                if fb is not None:
                    rec.send_columns(f"joints/{leg}/{jn}/feedback", indexes=idx,
                                     columns=rr.Scalars.columns(scalars=fb[:, i, j]))
        pose = fb if fb is not None else sp
        pts = kinematics.leg_points(pose, self.robot)  # (N, 4, 4, 3)
        rec.send_columns("robot/legs", indexes=idx,
                         columns=rr.LineStrips3D.columns(strips=list(pts.reshape(n * 4, 4, 3)))
                         .partition([4] * n))
        feet = pts[:, :, 3, :]
        for i, leg in enumerate(LEGS):
            colors = np.where(grounded[:, i, None], GROUNDED, SWING)
            rec.send_columns(f"robot/feet/{leg}", indexes=idx,
                             columns=rr.Points3D.columns(positions=feet[:, i], colors=colors,
                                                         radii=np.full(n, self.robot.r_e)))
        cg = kinematics.cg(pose, self.robot)
        rec.send_columns("robot/cg", indexes=idx, columns=rr.Points3D.columns(
            positions=cg, radii=np.full(n, 0.008), colors=np.tile([220, 30, 30, 255], (n, 1))))
        strips, dist = [], np.empty(n)
        for r in range(n):
            g = grounded[r]
            dist[r] = support_distance(cg[r, 0], cg[r, 1], feet[r, :, 0], feet[r, :, 1], g)
            strips.append(_support_strip(feet[r], g))
        rec.send_columns("robot/support", indexes=idx,
                         columns=rr.LineStrips3D.columns(strips=strips).partition([1] * n))
        rec.send_columns("stability/distance", indexes=idx, columns=rr.Scalars.columns(
            scalars=np.where(np.isfinite(dist), dist, np.nan)))
        rec.send_columns("gait/in_air", indexes=idx, columns=rr.Scalars.columns(
            scalars=in_air_groups(grounded, self._group_of).astype(float)))
        for i, leg in enumerate(LEGS):
            rec.send_columns(f"gait/grounded/{leg}", indexes=idx, columns=rr.Scalars.columns(
                scalars=grounded[:, i].astype(float)))
        # the body in the world: MuJoCo's pose on the physics, else the model's
        worlds = [b[5] for b in batch]
        if all(w is not None for w in worlds):
            pos = self._send_world(times, worlds, ticks)
        else:
            body, self._pose = integrate_body(feet, grounded, self.robot.r_e, self._pose,
                                              self._last)
            self._last = (feet[-1], grounded[-1])
            self._z = float(body[-1, 2])
            pos = body[:, :3]
            rec.send_columns("robot", indexes=idx, columns=rr.Transform3D.columns(
                translation=pos, quaternion=_yaw_quat(body[:, 3])))
        self._send_path(times, ticks, pos)
        supports = [b[6] for b in batch]
        if all(sp_ is not None for sp_ in supports):
            self._send_support(idx, supports)

    def _send_support(self, idx: list, rows: list[tuple]) -> None:
        """The static-walking samples of a batch of gait ticks (see the module docstring)."""
        rr, rec = self.rr, self.rec
        n = len(rows)
        forces = np.array([r[0] for r in rows])  # (N, 4)
        loaded = np.array([r[1] for r in rows], dtype=bool)
        dist = np.array([r[2] for r in rows])
        rec.send_columns("contact/loaded", indexes=idx, columns=rr.Scalars.columns(
            scalars=loaded.sum(axis=1).astype(float)))
        for i, leg in enumerate(LEGS):
            rec.send_columns(f"contact/force/{leg}", indexes=idx,
                             columns=rr.Scalars.columns(scalars=forces[:, i]))
            rec.send_columns(f"contact/loaded/{leg}", indexes=idx,
                             columns=rr.Scalars.columns(scalars=loaded[:, i].astype(float)))
        rec.send_columns("stability/loaded_support", indexes=idx, columns=rr.Scalars.columns(
            scalars=np.where(np.isfinite(dist), dist, np.nan)))
        strips = []
        for r in rows:
            strip = _support_strip(r[3], r[1])
            strips.append(strip * [1.0, 1.0, 0.0] if len(strip) else strip)
        out = ~(dist <= self.robot.d_zs)  # outside, or no foot loaded (inf)
        colors = np.where(out[:, None], OUTSIDE, INSIDE)
        rec.send_columns("world/support/polygon", indexes=idx, columns=rr.LineStrips3D.columns(
            strips=strips, colors=colors).partition([1] * n))
        cg = np.array([r[4] for r in rows]) * [1.0, 1.0, 0.0]
        rec.send_columns("world/support/cg", indexes=idx, columns=rr.Points3D.columns(
            positions=cg, radii=np.full(n, 0.006), colors=colors))


def _support_strip(feet: np.ndarray, grounded: np.ndarray) -> np.ndarray:
    """The grounded feet as a closed outline (a line for 2, hull order for 3-4)."""
    p = feet[grounded]
    if len(p) < 3:
        return p if len(p) else np.zeros((0, 3))
    c = p[:, :2].mean(axis=0)
    order = np.argsort(np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0]))
    p = p[order]
    return np.vstack([p, p[:1]])


class OptimiserRecorder:
    """The report's Figure 7 in rerun: best 5 scores per generation, and their mean."""

    def __init__(self, path: str | Path, name: str) -> None:
        self.rec = open_stream(path, name, optimiser_blueprint())
        self.rows: list[object] = []

    def generation(self, rec: object) -> None:
        self.rows.append(rec)

    def close(self) -> None:
        import rerun as rr

        if self.rows:
            gens = np.array([r.generation for r in self.rows], dtype=np.int64)
            evals = np.array([r.evaluations for r in self.rows], dtype=np.int64)
            idx = [rr.TimeColumn("generation", sequence=gens),
                   rr.TimeColumn("evaluations", sequence=evals)]
            for k in range(5):
                vals = np.array([r.best5[k] if len(r.best5) > k else np.nan for r in self.rows])
                vals = np.where(np.isfinite(vals), vals, np.nan)
                self.rec.send_columns(f"optimiser/best/{k + 1}", indexes=idx,
                                      columns=rr.Scalars.columns(scalars=vals))
            self.rec.send_columns("optimiser/mean", indexes=idx, columns=rr.Scalars.columns(
                scalars=np.array([r.mean for r in self.rows])))
            self.rec.send_columns("optimiser/best_so_far", indexes=idx, columns=rr.Scalars.columns(
                scalars=np.array([r.best_so_far for r in self.rows])))
        self.rec.flush()
        self.rec.disconnect()


# ------------------------------------------------------------------ reading


def read_rrd(path: str | Path) -> dict[str, list]:
    """Every temporal entity of an .rrd (rerun's own reader): entity -> list of record batches."""
    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream().collect().stream():
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def _index_values(rb: Any, index: str) -> list:
    """The values of timeline ``index`` in a record batch: ticks, or seconds for ``time``."""
    col = rb.column(rb.schema.names.index(index))
    if index == "time":
        return [None if v is None else v / 1e9 for v in col.cast("int64").to_pylist()]
    return col.to_pylist()


def component_series(batches: list, component: str, index: str = "tick"
                     ) -> tuple[np.ndarray, list]:
    """(index values, the component's value per row) of an entity, sorted by the index;
    rows not on timeline ``index`` (static ones, or the start move on ``tick``) are left
    out. ``component`` as rerun names the column, e.g. ``Transform3D:translation``."""
    idx, vals = [], []
    for rb in batches:
        names = rb.schema.names
        if component not in names or index not in names:
            continue
        for i, v in zip(_index_values(rb, index), rb.column(names.index(component)).to_pylist(),
                        strict=True):
            if i is not None and v is not None:
                idx.append(i)
                vals.append(v)
    order = np.argsort(idx, kind="stable")
    return np.array(idx)[order], [vals[i] for i in order]


def scalar_series(batches: list, index: str = "tick") -> tuple[np.ndarray, np.ndarray]:
    """(index values, scalar values) of a scalar entity, sorted by the index (``time`` in
    seconds); rows not on that timeline are left out."""
    names = next((rb.schema.names for rb in batches
                  if any(n.endswith("scalars") for n in rb.schema.names)), [])
    col = next((n for n in names if n.endswith("scalars")), "Scalars:scalars")
    idx, vals = component_series(batches, col, index)
    return idx, np.array([v[0] if isinstance(v, list) else v for v in vals], dtype=float)


def body_poses(batches: list, index: str = "tick") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body's world pose as recorded on ``robot``: (index values, positions (N, 3),
    quaternions (N, 4) as rerun stores them: x, y, z, w)."""
    idx, tr = component_series(batches, "Transform3D:translation", index)
    idx_q, quat = component_series(batches, "Transform3D:quaternion", index)
    if not np.array_equal(idx, idx_q):
        raise ValueError("translation and rotation rows of the body's pose differ")
    return (idx, np.array([v[0] for v in tr], dtype=float).reshape(-1, 3),
            np.array([v[0] for v in quat], dtype=float).reshape(-1, 4))


def text_log(batches: list) -> list[tuple[float, str]]:
    """(time in s, text) of a text-log entity, in time order."""
    out = []
    for rb in batches:
        names = rb.schema.names
        if "time" not in names or "TextLog:text" not in names:
            continue
        times = rb.column(names.index("time")).cast("int64").to_pylist()  # ns
        texts = rb.column(names.index("TextLog:text")).to_pylist()
        for t, txt in zip(times, texts, strict=True):
            out.append((t / 1e9, txt[0] if isinstance(txt, list) else txt))
    return sorted(out, key=lambda x: x[0])


def text_document(batches: list) -> str | None:
    """The text of a (static) text-document entity such as ``gait/phases``, or None."""
    for rb in batches:
        names = rb.schema.names
        if "TextDocument:text" in names and rb.num_rows:
            v = rb.column(names.index("TextDocument:text")).to_pylist()[-1]
            return v[0] if isinstance(v, list) else v
    return None


def blueprint_views(path: str | Path) -> list[str]:
    """The names of the views of the layout an .rrd carries (sorted; empty without one)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    names: list[str] = []
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).collect().stream():
            rb = chunk.to_record_batch()
            if "ViewBlueprint:display_name" in rb.schema.names:
                col = rb.column(rb.schema.names.index("ViewBlueprint:display_name"))
                names += [v[0] if isinstance(v, list) else v for v in col.to_pylist() if v]
    return sorted(names)
