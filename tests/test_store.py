"""The gait store cannot lose or be tricked: concurrent uploads under a lock, a validated
index, names that cannot become other paths, ``run NAME`` meaning the store's gait."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time

import pytest
import yaml

from firmware_tools.calibration.file import Calibration, default_calibration_path
from firmware_tools.cli import main
from firmware_tools.io.errors import UserError
from firmware_tools.model.robot import load_robot
from firmware_tools.runtime import store as store_mod
from firmware_tools.runtime.store import INDEX, read_index, resolve, upload
from tests.conftest import GAITS, REPO_ROOT


@pytest.fixture
def cal(tmp_path, robot):
    c = Calibration.identity(robot)
    c.save(tmp_path / "cal.yaml")
    return c


def gait_named(tmp_path, name, base="trot-sprint"):
    data = yaml.safe_load((GAITS / f"{base}.yaml").read_text())
    data["name"] = name
    p = tmp_path / f"src-{len(list(tmp_path.glob('src-*')))}.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


# One upload per process, as `firmware-tools upload` does it (the store's own function,
# without importing every command), all released at once.
CHILD = """
import sys, time
from pathlib import Path
from firmware_tools.calibration.file import load_calibration
from firmware_tools.model.robot import load_robot
from firmware_tools.runtime.store import upload
gait, cal, store, ready, go = sys.argv[1:6]
robot = load_robot(None)
calibration = load_calibration(cal, robot)
Path(ready).touch()
while not Path(go).exists():
    time.sleep(0.001)
print(upload(gait, robot, calibration, Path(store)))
"""


def test_twenty_concurrent_uploads_are_all_in_the_index(tmp_path, cal):
    store = tmp_path / "store"
    names = [f"g{i:02d}" for i in range(20)]
    paths = [gait_named(tmp_path, n) for n in names]
    go = tmp_path / "go"
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
    procs = [subprocess.Popen([sys.executable, "-c", CHILD, str(p), str(tmp_path / "cal.yaml"),
                               str(store), str(tmp_path / f"ready-{i}"), str(go)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=env, cwd=REPO_ROOT)
             for i, p in enumerate(paths)]
    deadline = time.monotonic() + 120
    while len(list(tmp_path.glob("ready-*"))) < len(procs) and time.monotonic() < deadline:
        time.sleep(0.01)
    go.touch()  # all twenty start their upload at once
    results = [p.communicate(timeout=120) for p in procs]
    codes = [p.returncode for p in procs]
    assert codes == [0] * 20, [r[1] for r in results]
    index = read_index(store)
    assert sorted(index) == names
    for n, p in zip(names, paths, strict=True):
        assert index[n].sha256 == hashlib.sha256(p.read_bytes()).hexdigest()
        assert (store / f"{n}.yaml").read_bytes() == p.read_bytes()


def test_a_held_lock_makes_an_upload_wait_then_refuse(tmp_path, robot, cal, monkeypatch):
    store = tmp_path / "store"
    src = gait_named(tmp_path, "waits")
    with store_mod.store_lock(store):
        monkeypatch.setattr(store_mod, "LOCK_TIMEOUT", 0.2)
        import fcntl

        fd = os.open(store / ".lock", os.O_RDWR)
        try:  # the lock really is held: a second descriptor cannot take it
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
        real = store_mod.store_lock
        monkeypatch.setattr(store_mod, "store_lock",
                            lambda s, shared=False: real(s, shared, timeout=0.2))
        t0 = time.monotonic()
        with pytest.raises(UserError, match="locked by another process"):
            upload(src, robot, cal, store)
        assert time.monotonic() - t0 >= 0.2
    assert not (store / "waits.yaml").exists()


@pytest.mark.parametrize("name, words", [
    ("index", "'index' is reserved"),
    ("INDEX", "'INDEX' is reserved"),
    ("evil\n", "is not usable as a name"),
    ("../x", "is not usable as a name"),
    (".hidden", "is not usable as a name"),
    ("a" * 65, "is not usable as a name"),
    ("with space", "is not usable as a name"),
])
def test_unusable_names_are_refused_and_the_store_kept(tmp_path, robot, cal, name, words):
    store = tmp_path / "store"
    upload(GAITS / "sprint.yaml", robot, cal, store)
    before = {p.name: p.read_bytes() for p in store.iterdir()}
    with pytest.raises(UserError, match=words):
        upload(gait_named(tmp_path, name), robot, cal, store)
    assert {p.name: p.read_bytes() for p in store.iterdir()} == before


def test_names_differing_only_by_case_are_refused(tmp_path, robot, cal):
    store = tmp_path / "store"
    upload(gait_named(tmp_path, "fast"), robot, cal, store)
    with pytest.raises(UserError, match="differs from the installed 'fast' only by case"):
        upload(gait_named(tmp_path, "FAST"), robot, cal, store)


def write_index(store, text):
    store.mkdir(parents=True, exist_ok=True)
    (store / INDEX).write_text(text)


def entry(name="sprint", file="sprint.yaml", sha=None, event="sprint"):
    sha = sha or hashlib.sha256((GAITS / "sprint.yaml").read_bytes()).hexdigest()
    return f"  {name}:\n    file: {file}\n    sha256: {sha}\n    event: {event}\n"


HEAD = "format: firmware-tools/store@1\ngaits:\n"


@pytest.mark.parametrize("text, words", [
    ("", "index.yaml: empty; a store index starts"),
    (HEAD + entry(file="../outside.yaml"), "gaits.sprint.file: '../outside.yaml': an entry may "
     "only name its own file sprint.yaml inside the store"),
    (HEAD + entry(file="/etc/passwd"), "gaits.sprint.file"),
    (HEAD + entry() + entry(), "key 'sprint' given twice"),
    (HEAD + entry(name="index", file="index.yaml"), "gaits.index: 'index' is reserved"),
    (HEAD + entry(sha="abc"), "gaits.sprint.sha256: must be 64 lowercase hex digits"),
    (HEAD + entry(event="walk"), "gaits.sprint.event: must be one of"),
    ("format: firmware-tools/store@1\ngaits: [sprint]\n", "gaits: this field must be a mapping"),
    (HEAD + "  sprint: 3\n", "gaits.sprint: this field must be a mapping"),
    (HEAD + entry().replace("    file: sprint.yaml\n", ""), "gaits.sprint.file: missing"),
])
def test_a_bad_index_is_one_line_for_list_run_and_upload(tmp_path, capsys, text, words):
    store = tmp_path / "store"
    write_index(store, text)
    (store / "sprint.yaml").write_bytes((GAITS / "sprint.yaml").read_bytes())
    before = (store / INDEX).read_bytes()
    cal = tmp_path / "cal.yaml"
    Calibration.identity(load_robot()).save(cal)
    for argv in (["upload", "--list", "--store", str(store)],
                 ["run", "sprint", "--store", str(store), "--calibration", str(cal),
                  "--bus", "virtual"],
                 ["upload", str(GAITS / "rotation.yaml"), "--store", str(store),
                  "--calibration", str(cal)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0] and str(store / INDEX) in err[0], err
    # An empty or broken index is never replaced by a fresh one holding only the new gait.
    assert (store / INDEX).read_bytes() == before


def test_run_name_means_the_store_and_dot_slash_means_a_file(tmp_path, robot, cal,
                                                            monkeypatch):
    store = tmp_path / "store"
    upload(GAITS / "sprint.yaml", robot, cal, store)
    monkeypatch.chdir(tmp_path)
    # A file named like the stored gait, in the current folder: not what `sprint` means.
    (tmp_path / "sprint").write_text((GAITS / "rotation.yaml").read_text())
    assert resolve("sprint", store, robot).name == "sprint"
    assert resolve("./sprint", store, robot).name == "rotation"
    assert resolve(str(GAITS / "rotation.yaml"), store, robot).name == "rotation"
    with pytest.raises(UserError, match="no gait 'rotation' in the store"):
        resolve("rotation", store, robot)
    with pytest.raises(UserError, match=r"give a file \(./FILE or FILE.yaml\)"):
        resolve("rotation", store, robot)


def test_a_stored_file_changed_after_upload_is_refused(tmp_path, robot, cal):
    store = tmp_path / "store"
    upload(GAITS / "sprint.yaml", robot, cal, store)
    f = store / "sprint.yaml"
    f.write_text(f.read_text().replace("name: sprint", "name: sprint  # edited"))
    with pytest.raises(UserError, match="does not match the sha256 recorded at upload"):
        resolve("sprint", store, robot)


def test_a_symlinked_store_file_outside_is_read_only_through_the_sha(tmp_path, robot, cal):
    # The entry's file may only be <name>.yaml in the store; even a symlink there must
    # still match the recorded hash, so swapping the target is refused.
    store = tmp_path / "store"
    upload(GAITS / "sprint.yaml", robot, cal, store)
    outside = tmp_path / "outside.yaml"
    outside.write_text((GAITS / "rotation.yaml").read_text())
    (store / "sprint.yaml").unlink()
    os.symlink(outside, store / "sprint.yaml")
    with pytest.raises(UserError, match="does not match the sha256"):
        resolve("sprint", store, robot)


def test_robot_name_cannot_make_the_calibration_path_leave_the_folder(tmp_path, robot):
    text = (GAITS / "robot.yaml").read_text().replace("name: default", "name: ../../x")
    bad = tmp_path / "robot.yaml"
    bad.write_text(text)
    with pytest.raises(UserError, match=r"robot.yaml: name: '../../x' is not usable as a name"):
        load_robot(bad)
    import dataclasses

    sneaky = dataclasses.replace(robot, name="../../x", source=bad)  # built in code
    with pytest.raises(UserError, match="robot name"):
        default_calibration_path(sneaky)


def test_calibrate_with_a_bad_robot_name_writes_nothing(tmp_path, capsys):
    text = (GAITS / "robot.yaml").read_text().replace("name: default", "name: ../../x")
    (tmp_path / "robot.yaml").write_text(text)
    assert main(["calibrate", "--bus", "virtual", "--robot", str(tmp_path / "robot.yaml")]) == 2
    assert "is not usable as a name" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.parent.rglob("x.yaml")) == []
