"""An installed package works anywhere: build the wheel, install it into a new venv (its
dependencies at the lock's versions, from the package index pip is configured with), and in
an empty folder run ``demo`` and ``evaluate sprint``. Nothing may be written inside the
installed package or the source tree. About a minute: most of it is pip and numba."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest
import yaml

from tests.conftest import REPO_ROOT

LOCK = REPO_ROOT / "requirements-dev.lock"
# Not part of a build: venvs, VCS, caches, build output, and what the tools write.
SKIP = (".venv*", ".git", "__pycache__", "*.pyc", ".pytest_cache", ".ruff_cache", ".hypothesis",
        "build", "dist", "*.egg-info", "out", "*.nbi", "*.nbc")
# Python's bytecode and numba's compiled-function caches (cache=True) are the only files a
# run may add inside the installed package, and only in __pycache__: caches of the code,
# never state.
CODE_CACHES = (".pyc", ".nbi", ".nbc")


def run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600):
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True,
                         text=True, timeout=timeout)
    assert res.returncode == 0, f"{cmd[:3]} exit {res.returncode}:\n{res.stdout}\n{res.stderr}"
    return res


def snapshot(root: Path, skip_caches: bool) -> dict[str, tuple[int, int]]:
    """Every file under ``root`` with its size and mtime (ns)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        if skip_caches:
            dirnames[:] = [d for d in dirnames
                           if not any(Path(d).match(p) for p in SKIP)]
        for f in filenames:
            p = Path(dirpath) / f
            if skip_caches and any(p.match(pat) for pat in SKIP):
                continue
            st = p.stat()
            out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out


def locked(name: str) -> str:
    """The lock's version of ``name`` (normalised: lower case, ``-`` for ``_``)."""
    for line in LOCK.read_text().splitlines():
        if line.lower().replace("_", "-").startswith(f"{name}=="):
            return line.split("==", 1)[1].strip()
    raise AssertionError(f"{name} not in {LOCK.name}")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A new venv with the wheel installed; its python and the test's clean environment."""
    tmp = tmp_path_factory.mktemp("install")
    src = tmp / "src"  # build from a copy: setuptools writes build/ and *.egg-info in place
    shutil.copytree(REPO_ROOT, src, ignore=shutil.ignore_patterns(*SKIP))
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "VIRTUAL_ENV", "FIRMWARE_TOOLS_ROBOT", "PYTHONHOME")}
    env["RERUN_ANALYTICS"] = "off"
    env["XDG_DATA_HOME"] = str(tmp / "xdg")  # a new user: per-user data and caches of its own
    env["XDG_CACHE_HOME"] = str(tmp / "cache")
    run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", tmp / "wheels",
         src], tmp, env)
    wheels = list((tmp / "wheels").glob("firmware_tools-*.whl"))
    assert len(wheels) == 1, wheels
    venv.create(tmp / "venv", with_pip=True, symlinks=True)
    py = tmp / "venv" / "bin" / "python"
    # The dependencies at the lock's exact versions (a constraint: the dev tools stay out).
    run([py, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", wheels[0],
         "-c", LOCK], tmp, env)
    return py, env, tmp


def test_wheel_ships_the_data_and_hil(installed):
    py, env, tmp = installed
    res = run([py, "-c", "import firmware_tools, hil, numpy; from firmware_tools.io import paths;"
               "print(firmware_tools.__file__); print(hil.__file__); print(numpy.__version__);"
               "print(paths.packaged('robot.yaml'))"], tmp, env)
    pkg, hil, numpy_version, robot = res.stdout.split()
    site = tmp / "venv" / "lib"
    for f in (pkg, hil, robot):  # the installed copy, not the source tree
        assert Path(f).is_relative_to(site) and not Path(f).is_relative_to(REPO_ROOT), f
    assert numpy_version == locked("numpy")
    # every dependency installed is the lock's version (the lock is what a new machine gets)
    freeze = run([py, "-m", "pip", "freeze", "--disable-pip-version-check"], tmp, env).stdout
    pins = dict(line.lower().replace("_", "-").split("==") for line in freeze.split()
                if "==" in line and not line.lower().startswith("firmware"))
    assert {"numpy", "mujoco", "numba", "python-can", "rerun-sdk"} <= pins.keys()
    for name, version in pins.items():
        assert version == locked(name), f"{name} {version}, lock says {locked(name)}"
    data = Path(pkg).parent / "data"
    names = sorted(p.name for p in data.glob("*.yaml"))
    assert names == sorted(p.name for p in (REPO_ROOT / "firmware_tools" / "data").glob("*.yaml"))
    assert {"jig.yaml", "robot.yaml", "rotation.yaml", "sprint.yaml", "trot-rotation.yaml",
            "trot-sprint.yaml"} <= set(names)
    assert list((Path(pkg).parent / "servos").glob("*.dbc"))
    assert (Path(hil).parent / "emulator.py").is_file()


def test_demo_and_evaluate_run_from_an_empty_folder(installed, tmp_path):
    py, env, tmp = installed
    exe = py.with_name("firmware-tools")
    pkg_root = Path(run([py, "-c", "import firmware_tools, os; "
                         "print(os.path.dirname(os.path.dirname(firmware_tools.__file__)))"],
                        tmp, env).stdout.strip())
    package_dirs = [pkg_root / "firmware_tools", pkg_root / "hil"]
    before_pkg = {d: snapshot(d, skip_caches=False) for d in package_dirs}
    before_src = snapshot(REPO_ROOT, skip_caches=True)
    here = tmp_path / "empty"
    here.mkdir()

    res = run([exe, "evaluate", "sprint", "--json"], here, env)
    ev = json.loads(res.stdout)
    shipped = yaml.safe_load((pkg_root / "firmware_tools" / "data" / "sprint.yaml").read_text())
    assert ev["valid"] is True and ev["event"] == "sprint" and ev["fitness"] == "grounded"
    assert ev["score"] == pytest.approx(shipped["evaluation"]["score"], abs=1e-9)

    res = run([exe, "demo", "--out", "OUT", "--cycles", "2"], here, env, timeout=900)
    text = res.stdout
    assert text.count("standing after 20 cycles") == 2, text  # the physics check of both
    assert "signs all recovered" in text, text
    assert text.count("controlled stop (completed 2 cycles)") == 2, text
    assert sorted(p.name for p in here.iterdir()) == ["OUT"]  # nothing else in the folder
    for name in ("calibration.yaml", "store/index.yaml", "store/sprint.yaml", "sprint.rrd"):
        assert (here / "OUT" / name).stat().st_size > 0, name

    for d in package_dirs:
        after = snapshot(d, skip_caches=False)
        changed = {f for f in after.keys() & before_pkg[d].keys()
                   if after[f] != before_pkg[d][f]}
        added = after.keys() - before_pkg[d].keys()
        bad = {f for f in changed | added
               if not ("__pycache__" in Path(f).parts and f.endswith(CODE_CACHES))}
        assert not bad, f"written inside the installed package {d}: {sorted(bad)}"
        assert before_pkg[d].keys() <= after.keys()  # nothing removed either
    assert snapshot(REPO_ROOT, skip_caches=True) == before_src, "the source tree changed"


def quick_start_lines() -> list[str]:
    """The README's "Quick start" block, line by line, comments cut."""
    text = (REPO_ROOT / "README.md").read_text()
    block = text.split("## Quick start", 1)[1].split("\n\n", 2)[1]
    lines = [ln.strip().split("  #", 1)[0].strip() for ln in block.splitlines()]
    return [ln for ln in lines if ln]


@pytest.mark.xfail(strict=True, reason=(
    "issue 24 item 6: the shipped crawls walk statically on the nominal robot but on "
    "50-62 % of random robots (docs/RESULTS.md), below upload's 70 %, so the quick start "
    "still uploads the sprint with --force"))
def test_the_quick_start_needs_no_force():
    assert not any("--force" in ln for ln in quick_start_lines())


def test_the_readme_quick_start_runs_line_by_line(installed, tmp_path):
    """Issue 26 item 5: every line of the quick start, in order, in an empty folder with
    the installed package, exits 0 (the install line is the fixture's own)."""
    import shlex

    py, env, tmp = installed
    exe = py.with_name("firmware-tools")
    lines = quick_start_lines()
    assert lines[0].startswith("pip install . -c requirements-dev.lock")
    cwd = tmp_path / "empty"
    cwd.mkdir()
    ran = 0
    for line in lines[1:]:
        for part in line.split("&&"):
            words = shlex.split(part)
            if words[0] == "cd":
                cwd = cwd / words[1]
                continue
            assert words[0] == "firmware-tools", line
            res = subprocess.run([str(exe), *words[1:]], cwd=cwd, env=env, capture_output=True,
                                 text=True, timeout=600, stdin=subprocess.DEVNULL)
            assert res.returncode == 0, f"{part}: exit {res.returncode}\n{res.stdout}\n" \
                f"{res.stderr}"
            assert "Traceback" not in res.stderr, part
            ran += 1
    assert ran >= 7
