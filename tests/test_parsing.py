"""Bounded parsing: a corpus of malformed files of every kind, each run through every
command that reads that kind, and a fuzz of the readers.

Every run must end in exit 2 with one line naming the file: 0 tracebacks, 0 hangs (each
run is bounded by a timer), 0 accepted nonsense. The counts are printed as a table
(``pytest tests/test_parsing.py -s``). Commands run in-process (``firmware_tools.cli.main``)
to keep the suite fast; a blocking read would be interrupted by the timer and counted
as a hang.
"""

from __future__ import annotations

import functools
import os
import shutil
import signal
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_tools import cli
from firmware_tools.calibration.file import MAX_OFFSET, Calibration, calibration_from_dict
from firmware_tools.calibration.jig import MAX_MARKS, jig_from_dict, load_jig
from firmware_tools.cli import main
from firmware_tools.io.errors import UserError
from firmware_tools.io.fileio import MAX_FILE_BYTES, dump_yaml, load_yaml, parse_yaml
from firmware_tools.io.schema import name_problem
from firmware_tools.model.gait import MAX_WAYPOINTS, gait_from_dict
from firmware_tools.model.hardware import ACTUATOR_BOUNDS
from firmware_tools.model.robot import BOUNDS, load_robot, robot_from_dict
from firmware_tools.runtime.store import index_from_dict
from tests.conftest import GAITS

CORPUS = Path(__file__).parent / "data" / "malformed"
TIMEOUT = 20.0  # s per run; a refusal takes milliseconds


class Hang(BaseException):
    pass


def run_bounded(argv: list[str], capsys) -> tuple[str, str]:
    """(outcome, detail): refused / accepted / traceback / hang / other."""
    def on_alarm(signum, frame):
        raise Hang()

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, TIMEOUT)
    code, outcome, detail = None, None, ""
    try:
        code = main(argv)
    except Hang:
        outcome, detail = "hang", f"still running after {TIMEOUT} s"
    except SystemExit as exc:
        code = exc.code
    except BaseException:  # noqa: BLE001 - that is what is counted
        outcome, detail = "traceback", traceback.format_exc(limit=-3)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    out, err = capsys.readouterr()
    if outcome is not None:
        return outcome, detail
    lines = err.strip().splitlines()
    if code == 0:
        return "accepted", out.strip()[-200:]
    if code == 2 and len(lines) == 1:
        return "refused", lines[0]
    return "other", f"exit {code}: {err.strip()[-300:]}"


@pytest.fixture(scope="module")
def rig(tmp_path_factory, robot):
    tmp = tmp_path_factory.mktemp("parsing")
    cal = tmp / "cal.yaml"
    Calibration.identity(robot).save(cal)
    return tmp, cal


def generated(kind: str, tmp: Path) -> dict[str, Path]:
    """Inputs too big or too special to commit: a FIFO, a device, a folder, 5 MiB, and
    (for gaits / index) huge lists."""
    out: dict[str, Path] = {}
    folder = tmp / f"gen-{kind}"
    folder.mkdir(exist_ok=True)
    fifo = folder / f"fifo.{'rrd' if kind == 'rrd' else 'yaml'}"
    if not fifo.exists():
        os.mkfifo(fifo)
    out["fifo"] = fifo
    out["dev-zero"] = Path("/dev/zero")
    d = folder / f"folder.{'rrd' if kind == 'rrd' else 'yaml'}"
    d.mkdir(exist_ok=True)
    out["directory"] = d
    big = folder / "five-mib.yaml"
    with open(big, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1024 * 1024)
    out["five-mib"] = big
    if kind == "gait":
        data = yaml.safe_load((GAITS / "trot-sprint.yaml").read_text())
        many = dict(data, rp=[True] * 5000 + [False] * 5000,
                    legs={leg: [[0.0, 0.3, 1.5]] * 10_000 for leg in data["legs"]})
        out["waypoints-1e4"] = folder / "waypoints-1e4.yaml"
        out["waypoints-1e4"].write_text(yaml.safe_dump(many, default_flow_style=True))
        out["list-1e6"] = folder / "list-1e6.yaml"
        text = (GAITS / "trot-sprint.yaml").read_text().replace(
            "rp: [", "rp: [" + "true, " * 1_000_000, 1)
        out["list-1e6"].write_text(text)
    if kind == "index":
        sha = "0" * 64
        entries = "".join(f"  g{i}: {{file: g{i}.yaml, sha256: {sha}, event: sprint}}\n"
                          for i in range(1000))
        out["entries-1000"] = folder / "entries-1000.yaml"
        out["entries-1000"].write_text(f"format: firmware-tools/store@1\ngaits:\n{entries}")
    return out


def gated(tmp) -> str:
    """A gait file that passes upload's robustness gate, so `run FILE` gets to the file
    under test (tests/test_upload.py's hand-made report); written once per folder."""
    from firmware_tools.model.robot import load_robot
    from tests.test_upload import with_report

    path = Path(tmp) / "rob.yaml"
    if not path.exists():
        with_report(Path(tmp), load_robot(None))
    return str(path)


def commands(kind: str, f: Path, tmp: Path, cal: Path) -> list[list[str]]:
    """Every command that reads a file of this kind, with ``f`` in that place."""
    o = str(tmp / "out")
    virtual = ["--bus", "virtual", "--emulator-seed", "7"]
    g, sprint = str(GAITS / "trot-sprint.yaml"), str(GAITS / "sprint-dynamic.yaml")
    store = str(tmp / "store")
    if kind == "gait":
        return [["evaluate", str(f)], ["simulate", str(f), "--log", o + ".rrd"],
                ["physics", str(f), "--cycles", "1"],
                ["robustness", str(f), "--cycles", "1", "--random", "0", "--tiny", "0",
                 "--long", "0", "--workers", "1"],
                ["optimise", "--event", "sprint", "--from", str(f), "--out", o + ".yaml",
                 "--generations", "1", "--population", "4", "--quiet"],
                ["upload", str(f), "--calibration", str(cal), "--store", store],
                ["export", str(f), "--out", o + ".h"],
                ["run", str(f), *virtual, "--calibration", str(cal), "--store", store,
                 "--cycles", "1", "--force"]]
    if kind == "robot":
        r = ["--robot", str(f)]
        return [["robot", *r], ["evaluate", "trot-sprint", *r],
                ["simulate", "trot-sprint", "--log", o + ".rrd", *r],
                ["physics", "trot-sprint", "--cycles", "1", *r],
                ["robustness", "trot-sprint", "--cycles", "1", "--random", "0", "--tiny", "0",
                 "--long", "0", "--workers", "1", *r],
                ["optimise", "--event", "sprint", "--out", o + ".yaml", "--generations", "1",
                 "--population", "4", "--quiet", *r],
                ["trot", "--out", o + ".yaml", *r],
                ["jig", "--out", o + ".svg", *r], ["export", g, "--out", o + ".h", *r],
                ["calibrate", *virtual, "--out", o + "-cal.yaml", *r],
                ["servos", *virtual, *r],
                ["upload", g, "--calibration", str(cal), "--store", store, *r],
                ["upload", "--list", "--store", store, *r],
                ["run", g, *virtual, "--calibration", str(cal), "--cycles", "1", "--force", *r]]
    if kind == "calibration":
        return [["upload", g, "--calibration", str(f), "--store", store],
                ["run", g, *virtual, "--calibration", str(f), "--cycles", "1", "--force"],
                ["run", gated(tmp), "--bus", "virtual", "--emulator-truth", str(f),
                 "--calibration", str(cal), "--cycles", "1"],
                ["calibrate", *virtual, "--verify", str(f)],
                ["export", g, "--out", o + ".h", "--calibration", str(f)],
                ["calibrate", "--bus", "virtual", "--emulator-truth", str(f), "--out",
                 o + "-cal.yaml"]]
    if kind == "jig":
        return [["calibrate", *virtual, "--jig", str(f), "--out", o + "-cal.yaml"],
                ["jig", "--jig", str(f), "--out", o + ".svg"]]
    if kind == "index":
        s = str(f.parent)
        return [["upload", "--list", "--store", s],
                ["run", "sprint", *virtual, "--calibration", str(cal), "--store", s,
                 "--cycles", "1"],
                ["upload", sprint, "--calibration", str(cal), "--store", s]]
    if kind == "rrd":
        return [["replay", "--summary", str(f)]]
    raise AssertionError(kind)


def as_index(src: Path, tmp: Path, n: int) -> Path:
    """A store whose index is ``src`` (with the sprint installed beside it)."""
    store = tmp / f"index-store-{n}"
    store.mkdir(exist_ok=True)
    shutil.copy(GAITS / "sprint-dynamic.yaml", store / "sprint.yaml")
    target = store / "index.yaml"
    if src.is_dir():
        target.mkdir(exist_ok=True)
    elif src == Path("/dev/zero") or src.is_fifo():
        if not target.exists():
            os.symlink(src, target) if src == Path("/dev/zero") else os.mkfifo(target)
    else:
        shutil.copy(src, target)
    return target


KINDS = ("gait", "robot", "calibration", "jig", "index", "rrd")


def test_malformed_corpus_through_every_command(rig, capsys, monkeypatch):
    tmp, cal = rig
    # Each command's parser built once: argparse is most of what a refusal costs.
    monkeypatch.setattr(cli, "build_parser", functools.lru_cache(maxsize=None)(cli.build_parser))
    table: dict[str, Counter] = {}
    bad: list[str] = []
    slow: list[tuple[float, str]] = []
    for kind in KINDS:
        files = {p.name: p for p in sorted((CORPUS / kind).iterdir())}
        files |= generated(kind, tmp)
        counts = Counter()
        for n, (label, path) in enumerate(files.items()):
            f = as_index(path, tmp, n) if kind == "index" else path
            for argv in commands(kind, f, tmp, cal):
                if label == "robot-sha-other.yaml" and "--emulator-truth" in argv:
                    continue  # the emulator's hidden mounting is not for a robot hash
                t0 = time.perf_counter()
                outcome, detail = run_bounded(argv, capsys)
                took = time.perf_counter() - t0
                slow.append((took, f"{kind}/{label} {argv[0]}"))
                if outcome == "refused" and f.name not in detail and str(f) not in detail:
                    outcome, detail = "other", f"does not name the file: {detail}"
                counts[outcome] += 1
                counts["files"] = len(files)
                if outcome != "refused":
                    bad.append(f"{kind}/{label}: {' '.join(argv[:2])}: {outcome}: {detail}")
        table[kind] = counts
    with capsys.disabled():
        print("\nmalformed corpus: kind, files, runs, one-line refusals, tracebacks, hangs, "
              "accepted, other")
        for kind, c in table.items():
            runs = sum(v for k, v in c.items() if k != "files")
            print(f"  {kind:12s} {c['files']:4d} {runs:5d} {c['refused']:5d} "
                  f"{c['traceback']:4d} {c['hang']:4d} {c['accepted']:4d} {c['other']:4d}")
        total = Counter()
        for c in table.values():
            total.update(c)
        runs = sum(v for k, v in total.items() if k != "files")
        print(f"  {'total':12s} {total['files']:4d} {runs:5d} {total['refused']:5d} "
              f"{total['traceback']:4d} {total['hang']:4d} {total['accepted']:4d} "
              f"{total['other']:4d}")
        worst = max(slow)
        print(f"  {len(slow)} runs in {sum(t for t, _ in slow):.1f} s; slowest {worst[0]:.2f} s "
              f"({worst[1]})")
    assert not bad, "\n".join(bad[:30])
    assert sum(c["files"] for c in table.values()) >= 200


# ------------------------------------------------------------------------------ the fuzz
# Structure-aware: a valid file with one value replaced by something hostile, written as
# YAML and read back by the kind's reader. Either a one-line UserError, or an accepted
# file whose every number is finite and inside its documented bounds.

NASTY = st.one_of(
    st.none(), st.booleans(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.sampled_from([10**400, -(10**30), 2**63, 0, -1, 1, 12, 10**6]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 1e-9, 5e-324, float("nan"), float("inf")]),
    st.text(max_size=20),
    st.sampled_from(["../../x", "index", "evil\n", "a/b", "", " ", "~", "-1"]),
    st.lists(st.integers(-3, 3), max_size=5),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


def _paths(value, prefix=()):
    """Every path to a leaf or container of a parsed file."""
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _paths(v, (*prefix, i))


def _replace(value, path, new):
    if not path:
        return new
    out = dict(value) if isinstance(value, dict) else list(value)
    out[path[0]] = _replace(value[path[0]], path[1:], new)
    return out


def _robot_data():
    return yaml.safe_load((GAITS / "robot.yaml").read_text())


def _bases(robot):
    return {
        "robot": _robot_data(),
        "gait": yaml.safe_load((GAITS / "trot-sprint.yaml").read_text()),
        "calibration": Calibration.identity(robot).to_dict(),
        "jig": yaml.safe_load((GAITS / "jig.yaml").read_text()),
        "index": {"format": "firmware-tools/store@1", "gaits": {"sprint": {
            "file": "sprint.yaml", "sha256": "0" * 64, "event": "sprint", "score": 0.03,
            "installed": "2026-01-01T00:00:00+00:00"}}},
    }


def _check_accepted(kind, obj, robot):
    """What an accepted file must satisfy (the documented bounds)."""
    if kind == "robot":
        for k, (lo, hi, _) in BOUNDS.items():
            v = np.asarray(getattr(obj, k), dtype=float)
            assert np.all(np.isfinite(v)) and np.all(v >= lo) and np.all(v <= hi), k
        assert name_problem(obj.name) is None
        a = obj.actuator
        assert 0 < a.reply_timeout <= ACTUATOR_BOUNDS["reply_timeout"][1]
    elif kind == "gait":
        assert 1 <= obj.K <= MAX_WAYPOINTS
        assert np.all(obj.waypoints >= robot.q_min_array)
        assert np.all(obj.waypoints <= robot.q_max_array)
    elif kind == "calibration":
        assert np.all(np.abs(obj.offset) <= MAX_OFFSET)
        assert set(np.unique(obj.sign)) <= {-1, 1}
    elif kind == "jig":
        assert 1 <= obj.marks.shape[1] <= MAX_MARKS and np.all(np.isfinite(obj.marks))
    elif kind == "index":
        for name, e in obj.items():
            assert name_problem(name) is None and e.file == f"{name}.yaml"


def _read(kind, text: bytes, robot):
    data = parse_yaml(text, f"fuzz.{kind}.yaml")
    if kind == "robot":
        return robot_from_dict(data, "fuzz.yaml")
    if kind == "gait":
        return gait_from_dict(data, "fuzz.yaml", robot)
    if kind == "calibration":
        return calibration_from_dict(data, "fuzz.yaml", robot)
    if kind == "jig":
        return jig_from_dict(data, "fuzz.yaml", robot)
    return index_from_dict(data, "fuzz.yaml")


def _one_line_or_accepted(kind, text: bytes, robot):
    try:
        obj = _read(kind, text, robot)
    except UserError as exc:
        msg = str(exc)
        assert "\n" not in msg and len(msg) < 600, msg
        assert msg.startswith("fuzz"), msg  # names the file
        return
    _check_accepted(kind, obj, robot)


FUZZ = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.mark.parametrize("kind", ["robot", "gait", "calibration", "jig", "index"])
def test_fuzz_one_value_replaced(kind, robot):
    base = _bases(robot)[kind]
    paths = list(_paths(base))

    @FUZZ
    @given(st.sampled_from(paths), NASTY)
    def one(path, new):
        data = _replace(base, path, new)
        try:
            text = yaml.safe_dump(data).encode()
        except (yaml.YAMLError, OverflowError, ValueError):
            return
        _one_line_or_accepted(kind, text, robot)

    one()


@pytest.mark.parametrize("kind", ["robot", "gait", "calibration", "jig", "index"])
def test_fuzz_text_edits(kind, robot):
    text = dump_yaml(_bases(robot)[kind]).encode()
    pieces = st.sampled_from([b"[", b"]", b"{", b"}", b":", b"-", b" ", b"\n", b"\t", b"&a",
                              b"*a", b"!!python/object:os.system", b"!!binary", b"'", b'"',
                              b"9" * 50, b"1e999", b".nan", b"\xff", b"\x00", b"? ", b"<<: "])

    @FUZZ
    @given(st.lists(st.tuples(st.integers(0, len(text)), st.integers(0, 8), pieces),
                    min_size=1, max_size=6))
    def edits(ops):
        t = text
        for pos, cut, piece in ops:
            pos = min(pos, len(t))
            t = t[:pos] + piece + t[pos + cut:]
        _one_line_or_accepted(kind, t, robot)

    edits()


def test_anchors_aliases_and_merges_are_read_as_yaml_says():
    # yaml.safe_dump writes anchors for shared objects: such files must still load.
    shared = [0.5, 0.6, 1.2]
    text = yaml.safe_dump({"marks": {"FL": [shared], "FR": [shared]}}).encode()
    assert b"&" in text and parse_yaml(text)["marks"]["FR"] == [shared]
    merged = parse_yaml(b"base: &b {x: 1, y: 2}\nleg:\n  <<: *b\n  y: 3\n")
    assert merged["leg"] == {"x": 1, "y": 3}  # a merged key may be overridden


@pytest.mark.parametrize("text, value", [
    ("2e-3", 0.002), ("1e5", 1e5), ("-3E+2", -300.0), ("1.5e3", 1500.0), (".5e1", 5.0),
    ("1_0e2", 1000.0),
])
def test_exponent_numbers_without_a_dot_are_numbers(text, value):
    # PyYAML's YAML 1.1 resolver reads these as text; the project's loader as numbers.
    got = parse_yaml(f"x: {text}\n".encode())["x"]
    assert isinstance(got, float) and got == value
    assert isinstance(yaml.safe_load(f"x: {text}\n")["x"], str)  # only our loader changed
    for text_not_number in ("1e", "e5", "2e-3x", "0x1e5"):
        assert not isinstance(parse_yaml(f"x: {text_not_number}\n".encode())["x"], float)


def test_exponent_numbers_read_in_every_kind_of_file(tmp_path, robot):
    text = (GAITS / "robot.yaml").read_text()
    assert "  z_tol: 0.002 " in text
    f = tmp_path / "robot.yaml"
    f.write_text(text.replace("  z_tol: 0.002 ", "  z_tol: 2e-3 ", 1)
                 .replace("  t_max: 10.0", "  t_max: 1e1", 1))
    r = load_robot(f)
    assert (r.z_tol, r.t_max) == (0.002, 10.0) and r.sha256 == robot.sha256
    jig = (GAITS / "jig.yaml").read_text()
    assert "zero_pose_tolerance: 0.0002" in jig
    j = tmp_path / "jig.yaml"
    j.write_text(jig.replace("zero_pose_tolerance: 0.0002", "zero_pose_tolerance: 2e-4"))
    assert load_jig(j, robot).zero_pose_tolerance == 2e-4


def test_text_that_looks_like_an_exponent_number_is_written_quoted():
    data = {"name": "1e5", "x": 1e-5, "y": 1e16}
    assert parse_yaml(dump_yaml(data).encode()) == data


def test_duplicate_key_names_the_key_and_both_lines(tmp_path):
    f = tmp_path / "g.yaml"
    f.write_text((GAITS / "trot-sprint.yaml").read_text()
                 + "rp: [true, true, true, true, false, false, false]\n")
    with pytest.raises(UserError) as exc:
        load_yaml(f)
    msg = str(exc.value)
    assert f"{f}: line " in msg and "key 'rp' given twice (first on line 4)" in msg


@pytest.mark.parametrize("text, words", [
    (b"x: " + b"[" * 20000, "nested more than 32 levels deep"),
    (b"x:\n" + b"".join(b"  " * i + b"-\n" for i in range(1, 60)), "nested more than 32"),
    (b"x: 1" + b"0" * 400, "an integer of 401 digits: out of range"),
    (b"a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [" + b"*a, " * 9 + b"*a]\nc: &c ["
     + b"*b, " * 9 + b"*b]\nd: &d [" + b"*c, " * 9 + b"*c]\ne: [" + b"*d, " * 9 + b"*d]\n",
     r"more than 20,000 values \(aliases counted in full\)"),
    (b"a: &a [[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]\nb: [[[[[[[[[[[[[[[[[[*a]]]]]]]]]]]]]]]]]]\n",
     "nested more than 32 levels deep"),
    (b"[" + b"0, " * 30000 + b"0]", "more than 20,000 values"),
    (b"\xff\xfe", "not UTF-8 text"),
])
def test_yaml_bounds_are_one_line(text, words):
    with pytest.raises(UserError, match=words):
        parse_yaml(text, "f.yaml")


def test_special_files_are_refused_without_reading(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    for path, words in ((fifo, "is a FIFO"), (Path("/dev/zero"), "is a device"),
                        (tmp_path, "is a directory")):
        with pytest.raises(UserError, match=words):
            load_yaml(path)
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(UserError, match="above the 4096 KiB limit"):
        load_yaml(big)


@pytest.mark.parametrize("section, key, value, words", [
    ("geometry", "l1", 1e308, "geometry.l1: 1e+308 m is outside the plausible range [0, 1] m"),
    ("geometry", "l1", 10**400, "geometry.l1: must be a number in range"),
    ("simulation", "dt", 1e-9, "simulation.dt: 1e-09 s is outside the plausible range"),
    ("actuator", "reply_timeout", 1e308, "actuator.reply_timeout: 1e+308 s is outside"),
    (None, "name", "../../x", "name: '../../x' is not usable as a name"),
    (None, "name", "evil\n", "is not usable as a name"),
])
def test_robot_bounds_name_the_field(section, key, value, words):
    data = _robot_data()
    (data[section] if section else data)[key] = value
    with pytest.raises(UserError) as exc:
        robot_from_dict(data, "r.yaml")
    assert words in str(exc.value)


@pytest.mark.parametrize("argv, words", [
    (["servos", "--bus", "virtual", "--emulator-seed", "-1"],
     "--emulator-seed: invalid non-negative integer value: '-1'"),
    (["calibrate", "--bus", "virtual", "--residual-tol", "nan"], "--residual-tol must be in"),
    (["calibrate", "--bus", "virtual", "--residual-tol", "-1"], "--residual-tol must be in"),
    (["calibrate", "--bus", "virtual", "--placement-noise", "nan"], "--placement-noise must"),
    (["calibrate", "--bus", "virtual", "--samples", "100000000"], "--samples must be in"),
    (["run", "x.yaml", "--duration", "inf"], "--duration must be a positive number"),
    (["servos", "--bus", "virtual", "--rate", "0"], "--rate must be a positive number"),
    (["servos", "--bus", "virtual", "--rate", "nan"], "--rate must be a positive number"),
    (["optimise", "--event", "sprint", "--out", "o.yaml", "--population", "100000000"],
     "--population must be at most 100000"),
    (["trot", "--out", "o.yaml", "--height", "1e308"], "--height must be in [0, 1] m"),
    (["demo", "--out", "/proc/x"], "--out /proc/x: cannot make the folder"),
])
def test_nonsense_options_are_one_line(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    outcome, detail = run_bounded(argv, capsys)
    assert outcome == "refused" and words in detail, (outcome, detail)
