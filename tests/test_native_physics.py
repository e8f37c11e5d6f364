"""The fast evaluator's compiled control period (physics/native.py): MuJoCo's C ``mj_step``
called from numba gives the bindings' run to the bit; a diverging simulation, a small
arena or a library that cannot be used leave the direct calls for the Python path, with
the same results, never a dead process."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from firmware_tools.physics import native  # noqa: E402
from firmware_tools.physics.check import physics_run  # noqa: E402
from firmware_tools.physics.fast import fast_check, fast_run  # noqa: E402
from firmware_tools.physics.feasibility import Feasibility  # noqa: E402
from firmware_tools.physics.model import PhysicsModel, mjcf  # noqa: E402
from firmware_tools.physics.perturb import Perturbation, fixed_set, random_set  # noqa: E402
from firmware_tools.physics.plant import Plant  # noqa: E402


@pytest.fixture
def fresh_native():
    """The library state forgotten before and after (a test may force the fallback)."""
    native.reset()
    yield
    native.reset()


def _walk(pm, how=None, ticks=300, gain=20.0, seed=0, **plant):
    """A dropped robot kicked by seeded random commands: the state, figures and replies
    after. ``how``: None (the Plant's Python), "period" (:func:`native.advancer`) or "tick"
    (:func:`native.sender`: reply, command and period in one call)."""
    d = pm.data()
    d.qpos[2] = 0.12
    feas = native.feasibility(pm, d) if how is not None else Feasibility(pm, d)
    feas.active = True
    p = Plant(pm, d, 200.0, observer=feas.step, **plant)
    p.set_mode(list(range(12)), True)
    period = native.advancer(p, feas) if how is not None else p.advance
    kp, kd = np.full(12, gain), np.full(12, 0.5)
    send = native.sender(p, period, kp, kd) if how == "tick" else None
    rng = np.random.default_rng(seed)
    replies = []
    cmd = np.zeros((3, 12))
    for t in range(ticks):
        feas.active = t % 50 < 40  # the sampling off and on again, as a run's end does
        cmd[0] = rng.uniform(-0.6, 0.6, 12)
        cmd[1] = rng.uniform(-1.0, 1.0, 12)
        cmd[2] = rng.uniform(-0.3, 0.3, 12)  # the feed-forward torque
        if send is not None:
            send(cmd)
            replies.append(send.reply.copy())
        else:
            replies.append(p.reply()[0])
            p.command(cmd[0].copy(), cmd[1].copy(), kp, kd, cmd[2].copy())
            period()
    return (d.qpos.copy(), d.qvel.copy(), d.actuator_force.copy(), d.time, np.array(replies),
            feas.figures().to_dict()), (send or period), d


def _same(ref, got):
    for a, b in zip(ref[:5], got[:5], strict=True):
        np.testing.assert_array_equal(a, b)
    assert got[5] == ref[5]


def test_the_direct_calls_are_what_the_tests_run():
    assert native.status().startswith("direct C calls into"), native.status()


@pytest.mark.parametrize("options", [{}, {"timestep": 0.0005}, {"friction": 0.3},
                                     {"torque_scale": 0.5}])
def test_a_compiled_period_is_the_bindings_period_to_the_bit(robot, options):
    pm = PhysicsModel(robot, **options)
    ref, _, _ = _walk(pm)
    got, period, _ = _walk(pm, "period")
    assert isinstance(period, native._Advance) and period.direct and period.left is None
    _same(ref, got)
    assert ref[5]["samples"] > 1000 and ref[5]["impact"] > 0 and ref[5]["slip_max"] > 0


@pytest.mark.parametrize("plant", [{}, {"latency": 2}, {"reply_latency": 3},
                                   {"latency": 1, "reply_latency": 1, "kp_scale": 0.7,
                                    "kd_scale": 1.3, "encoder_noise": 0.01, "seed": 5},
                                   {"encoder_noise": 0.0}])
def test_a_compiled_tick_is_the_plants_tick_to_the_bit(robot, plant):
    """Reply (latency, encoder noise drawn ahead from the same Generator, over more than
    one chunk), command (latency queue, real gains) and period in one call: the Plant's."""
    pm = PhysicsModel(robot)
    ref, _, _ = _walk(pm, ticks=600, **plant)
    got, send, _ = _walk(pm, "tick", ticks=600, **plant)
    assert isinstance(send, native._Sender) and send.period.direct
    _same(ref, got)
    if plant.get("encoder_noise", 1.0) > 0:
        assert send.T[native.T_NIDX] > 0  # the noise came from the chunks


def test_latency_and_noise_perturbations_agree_with_the_reference(robot, trot_sprint):
    """The draws of the parity tests that exercise the plant's queues and the noise."""
    fixed = {p.label: p for p in fixed_set()}
    perts = [fixed["1 tick of command latency"], *random_set(robot, 2, seed=11),
             Perturbation("late replies", reply_latency=2)]
    for pert in perts:
        ref = physics_run(trot_sprint, robot, cycles=2, perturbation=pert)[0].to_dict()
        assert fast_check(trot_sprint, robot, cycles=2, perturbation=pert).to_dict() == ref, \
            pert.label


def test_forcing_the_python_path_gives_the_same_results(robot, trot_rotation, fresh_native,
                                                        monkeypatch, capsys):
    direct = fast_check(trot_rotation, robot, cycles=1).to_dict()
    monkeypatch.setenv(native.ENV, "0")
    native.reset()
    assert native.status() == f"through the Python bindings ({native.ENV}=0)"
    assert native.advancer(Plant(PhysicsModel(robot), PhysicsModel(robot).data(), 200.0)
                           ).__name__ == "advance"
    assert fast_check(trot_rotation, robot, cycles=1).to_dict() == direct
    assert capsys.readouterr().err == ""  # asked for: no warning


def test_no_library_falls_back_with_one_warning_line(robot, trot_rotation, fresh_native,
                                                     monkeypatch, capsys):
    direct = fast_check(trot_rotation, robot, cycles=1).to_dict()
    native.reset()

    def missing(mj):
        raise OSError("no MuJoCo shared library in /nowhere")

    monkeypatch.setattr(native, "_library", missing)
    assert fast_check(trot_rotation, robot, cycles=1).to_dict() == direct
    assert fast_check(trot_rotation, robot, cycles=1).to_dict() == direct
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "through its Python bindings" in err and "no MuJoCo shared library" in err


def test_a_layout_that_does_not_check_falls_back(robot, trot_rotation, fresh_native,
                                                 monkeypatch, capsys):
    """The ABI check: a struct field read from C that disagrees with the bindings' view
    (here every int read one off) keeps the Python path."""
    real = native._i32
    monkeypatch.setattr(native, "_i32", lambda addr: real(addr) + 1)
    assert native.status().startswith("through the Python bindings (OSError: mjData layout")
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "mjData layout" in err
    ref = physics_run(trot_rotation, robot, cycles=1)[0].to_dict()
    assert fast_check(trot_rotation, robot, cycles=1).to_dict() == ref


def test_a_diverging_simulation_leaves_the_direct_calls(robot, tmp_path, monkeypatch):
    """A huge gain: MuJoCo counts a bad-ctrl warning and resets the data (its own
    handling, the bindings' too); the direct period notices it in ``d.warning`` and the
    rest of the run goes through the bindings; the same run either way, no crash."""
    monkeypatch.chdir(tmp_path)  # MuJoCo's warning handler writes MUJOCO_LOG.TXT here
    pm = PhysicsModel(robot, torque_scale=1e9)
    ref, _, d_ref = _walk(pm, ticks=30, gain=1e12)
    assert d_ref.warning.number.sum() > 0
    for how in ("period", "tick"):
        got, sent, d = _walk(pm, how, ticks=30, gain=1e12)
        period = sent if how == "period" else sent.period
        np.testing.assert_array_equal(d.warning.number, d_ref.warning.number)
        assert not period.direct and period.left.startswith("MuJoCo warning(s)"), how
        _same(ref, got)


def test_a_diverging_run_is_the_python_paths(robot, trot_sprint, fresh_native, tmp_path,
                                             monkeypatch):
    """The whole fast run of a diverging robot: the direct calls' result is the Python
    path's (and its end the reference's: the feasibility figures of a fall are not the
    reference's on either path, as before: the parity tests leave them out)."""
    monkeypatch.chdir(tmp_path)
    pert = Perturbation("huge gain", kp=1e10, kd=1e9, torque=1e9)
    ref, ref_summary = physics_run(trot_sprint, robot, cycles=1, perturbation=pert)
    got, summary = fast_run(trot_sprint, robot, cycles=1, perturbation=pert)
    assert summary.stop == ref_summary.stop == "safe stop: fell"
    assert summary.ticks == ref_summary.ticks and got.fell
    assert got.distance == ref.distance and got.yaw == ref.yaw
    monkeypatch.setenv(native.ENV, "off")
    native.reset()
    assert fast_run(trot_sprint, robot, cycles=1, perturbation=pert)[0].to_dict() == \
        got.to_dict()


def _small_arena(robot, memory):
    pm = PhysicsModel(robot)
    xml = mjcf(robot).replace("<compiler", f'<size memory="{memory}"/>\n  <compiler')
    pm.model = mujoco.MjModel.from_xml_string(xml)
    return pm


def test_the_memory_guard_hands_the_run_to_the_bindings(robot):
    """An arena of 100 kB: a step's high-water mark is past an eighth of it, so after the
    first period the steps go through the bindings (which raise MuJoCo's out-of-memory
    error where the direct call would end the process); the same run."""
    pm = _small_arena(robot, "100K")
    ref, _, _ = _walk(pm, ticks=20)
    for how in ("period", "tick"):
        got, sent, _ = _walk(pm, how, ticks=20)
        period = sent if how == "period" else sent.period
        assert not period.direct and period.left == "the memory guard", how
        _same(ref, got)


def test_an_arena_too_small_is_an_exception_not_a_dead_process(robot):
    """The first period of a fresh MjData goes through the bindings: MuJoCo's fatal
    out-of-memory error is the bindings' exception, as the reference's."""
    pm = _small_arena(robot, "20K")
    d = pm.data()
    d.qpos[2] = 0.12  # the feet touch down within a few periods: more constraints
    plant = Plant(pm, d, 200.0)
    period = native.advancer(plant, None)
    with pytest.raises(mujoco.FatalError, match="out of memory"):
        for _ in range(100):
            period()
    assert period.left == "the memory guard"


def test_the_kernels_are_cached():
    """numba compiles them once (``make setup``) and loads them after: cache=True."""
    for kernel in (native._tick, native._finish_tick, native._period, native._sample,
                   native._torque_line):
        assert kernel._cache.__class__.__name__ == "FunctionCache", kernel
