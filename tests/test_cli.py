"""The ``firmware-tools`` command line: evaluate's JSON, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.conftest import GAITS, REPO_ROOT  # noqa: F401


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "firmware_tools", *args], capture_output=True,
                          text=True, cwd=cwd or REPO_ROOT, timeout=120)


def test_evaluate_json_fields():
    res = cli("evaluate", "trot-sprint", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("valid", "score", "speed", "penalty", "cycle_time", "reason", "max_level",
                "max_slip"):
        assert key in out
    assert out["valid"] is True and out["reason"] is None
    assert out["score"] > 0 and out["fitness"] == "grounded" and out["event"] == "sprint"


def test_evaluate_event_and_fitness_options():
    res = cli("evaluate", "trot-rotation", "--json", "--fitness", "report")
    out = json.loads(res.stdout)
    assert out["event"] == "rotation" and out["fitness"] == "report"
    res = cli("evaluate", "trot-rotation", "--json", "--event", "sprint")
    assert json.loads(res.stdout)["event"] == "sprint"


def test_invalid_gait_still_exits_zero_with_null_score(tmp_path, trot_sprint):
    d = trot_sprint.to_dict()
    for leg in ("FR", "RL"):  # swing waypoints far below the stance feet
        d["legs"][leg][5][1] = 1.2
        d["legs"][leg][6][1] = 1.2
    p = tmp_path / "low.yaml"
    p.write_text(yaml.safe_dump(d))
    res = cli("evaluate", str(p), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["valid"] is False and out["score"] is None
    assert out["reason"].startswith("swing foot below stance feet")


def test_bad_field_is_one_line_without_traceback(tmp_path, trot_sprint):
    d = trot_sprint.to_dict()
    d["legs"]["RL"][3][0] = 7.0
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    res = cli("evaluate", str(p))
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert "legs.RL[3][0]" in lines[0] and "bad.yaml" in lines[0]


def test_missing_file_and_bad_robot_are_one_line(tmp_path):
    res = cli("evaluate", str(tmp_path / "none.yaml"))
    assert res.returncode == 2 and "no such file" in res.stderr
    bad = tmp_path / "robot.yaml"
    bad.write_text("format: firmware-tools/robot@1\nname: x\n")
    res = cli("evaluate", "trot-sprint", "--robot", str(bad))
    assert res.returncode == 2 and "geometry: missing" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_trot_script_rebuilds_the_shipped_trots(tmp_path):
    # Another numpy/libm build may differ in the last bit of the IK: the shipped trots are
    # compared within 1e-12 rad (the rounding they are written with), figures within 1e-9.
    import numpy as np

    for event in ("sprint", "rotation"):
        out = tmp_path / f"{event}.yaml"
        res = cli("trot", "--event", event, "--out", str(out))
        assert res.returncode == 0, res.stderr
        made = yaml.safe_load(out.read_text())
        shipped = yaml.safe_load((GAITS / f"trot-{event}.yaml").read_text())
        assert made["rp"] == shipped["rp"] and list(made["legs"]) == list(shipped["legs"])
        for leg, rows in made["legs"].items():
            np.testing.assert_allclose(rows, shipped["legs"][leg], rtol=0, atol=1e-12,
                                       err_msg=f"trot-{event} {leg}")
            # written canonical: rounded to 12 places, no -0.0, so git stays clean
            assert all(v == round(v, 12) and str(v) != "-0.0" for row in rows for v in row)
        for key, value in shipped["evaluation"].items():
            if isinstance(value, float):
                assert made["evaluation"][key] == pytest.approx(value, abs=1e-9), key
                assert value == round(value, 9), key
            else:
                assert made["evaluation"][key] == value, key


def test_demo_runs_the_whole_chain(tmp_path):
    out = tmp_path / "demo"
    res = cli("demo", "--out", str(out), "--cycles", "2")
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr
    text = res.stdout
    assert text.count("standing after 20 cycles") == 2  # the physics check of both gaits
    assert "signs all recovered" in text
    assert text.count("controlled stop (completed 2 cycles)") == 2, text
    for name in ("calibration.yaml", "calibrate.log", "store/index.yaml",
                 "store/sprint.yaml", "store/rotation.yaml", "sprint.rrd", "sprint.log",
                 "rotation.rrd", "rotation.log"):
        assert (out / name).stat().st_size > 0, name
    assert f"firmware-tools replay {out / 'sprint.rrd'} " in text  # the real --out


def test_demo_replay_hint_names_the_real_out_folder(tmp_path):
    from firmware_tools.cli.demo import replay_hint

    assert "replay out/demo/sprint.rrd " in replay_hint(Path("out/demo"))
    assert f"replay {tmp_path}/runs/sprint.rrd " in replay_hint(tmp_path / "runs")
    assert "replay 'my runs/sprint.rrd' " in replay_hint(Path("my runs"))  # pasteable
