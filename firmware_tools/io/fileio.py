"""Atomic file writes (a temp file beside the target, fsync, then rename) and bounded reads.

A reader never sees a half-written file, and a failed write leaves the old one.
Every file the tools read goes through :func:`read_file_bytes` (regular files only,
at most :data:`MAX_FILE_BYTES`, never blocking) and :func:`parse_yaml` (a strict,
bounded YAML loader), so whatever a file holds, reading it ends in a value or a
one-line :class:`~firmware_tools.io.errors.FileFormatError`. The limits are stated
in docs/FORMATS.md.

Permissions are those of an ordinary ``open(path, "w")``, not ``mkstemp``'s 0600: a new
file gets ``0666 & ~umask``; a file that is replaced keeps its own permission bits (a
calibration the user made private stays private, a shared one stays shared).
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

import numpy as np
import yaml


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, backup: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; with ``backup`` keep the old file as ``path.bak``."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~current_umask()
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), mode)
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if backup and target.exists():
            shutil.copy2(target, target.with_name(target.name + ".bak"))
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def current_umask() -> int:
    """The process's umask, read without changing it where the system allows (Linux's
    /proc/self/status): ``os.umask`` can only be read by setting it, which races with
    files other threads create meanwhile."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike[str], text: str, backup: bool = False) -> Path:
    """Write ``text`` (UTF-8) atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"), backup=backup)


def dump_yaml(data: object) -> str:
    """YAML as this project writes it: block style, keys in the order given, flow leaf lists."""
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=100)


class _Dumper(yaml.SafeDumper):
    """Writes short lists of scalars (joint triples, flags) on one line."""


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flow = all(not isinstance(v, (list, dict, tuple)) for v in data) and len(data) <= 16
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


def _represent_float(dumper: yaml.SafeDumper, value: float) -> yaml.Node:
    # repr() round-trips exactly; YAML wants .inf/.nan spelled its way.
    if value != value:
        text = ".nan"
    elif value in (float("inf"), float("-inf")):
        text = ".inf" if value > 0 else "-.inf"
    else:
        text = repr(float(value))
        if "e" in text and "." not in text:
            mant, exp = text.split("e")
            text = f"{mant}.0e{exp}"
    return dumper.represent_scalar("tag:yaml.org,2002:float", text)


#: Numbers in exponent form that YAML 1.1 (PyYAML's resolver) reads as text: no dot
#: (``2e-3``, ``1e5``) or an unsigned exponent (``1.5e3``). YAML 1.2 and every other
#: reader take them as numbers, and so do the project's loader and dumper (the dumper
#: then quotes text that looks like one, so that what it writes reads back the same).
EXPONENT_FLOAT = re.compile(
    r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")
_EXPONENT_FIRST = list("-+0123456789.")


_Dumper.add_implicit_resolver("tag:yaml.org,2002:float", EXPONENT_FLOAT, _EXPONENT_FIRST)
_Dumper.add_representer(list, _represent_list)
_Dumper.add_representer(tuple, _represent_list)
_Dumper.add_representer(float, _represent_float)
_Dumper.add_multi_representer(np.generic, lambda d, v: d.represent_data(v.item()))


#: Largest file any reader accepts (robot, gait, calibration, jig, store index): far above
#: any real one (the shipped gaits are a few KiB), far below what would exhaust memory.
MAX_FILE_BYTES = 4 * 1024 * 1024
#: Deepest nesting of lists / mappings in a YAML file (the deepest real one is 4).
MAX_YAML_DEPTH = 32
#: Most YAML nodes (scalars, lists, mappings) in one file: a gait of 64 waypoints is ~1,400
#: (pure-Python parsing costs ~40 µs a node, so this bounds a file to about a second).
MAX_YAML_NODES = 20_000
#: Longest integer literal, in digits (Python refuses to convert above 4,300; nothing real
#: comes close to 30).
MAX_INT_DIGITS = 30


def read_file_bytes(path: str | os.PathLike[str], limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes, else a one-line error.

    Checked with ``os.stat`` before opening, so a FIFO, device (``/dev/zero``), socket or
    directory is refused without blocking or reading; the file is opened with
    ``O_NONBLOCK`` (a FIFO swapped in after the check cannot block the open either) and
    checked again on the open descriptor; at most ``limit + 1`` bytes are ever read."""
    from firmware_tools.io.errors import FileFormatError

    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise FileFormatError(p, None, "no such file") from None
    except OSError as exc:
        raise FileFormatError(p, None, f"cannot read: {exc.strerror or exc}") from None
    _check_regular(p, st, limit)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise FileFormatError(p, None, f"cannot read: {exc.strerror or exc}") from None
    try:
        _check_regular(p, os.fstat(fd), limit)
        chunks = []
        left = limit + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as exc:
        raise FileFormatError(p, None, f"cannot read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > limit:
        raise FileFormatError(p, None, f"larger than the {limit // 1024} KiB limit for a file "
                              "of this kind; is it the right file?")
    return data


def _check_regular(p: Path, st: os.stat_result, limit: int) -> None:
    import stat

    from firmware_tools.io.errors import FileFormatError

    if stat.S_ISDIR(st.st_mode):
        raise FileFormatError(p, None, "is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else
                "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
                "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise FileFormatError(p, None, f"is {kind}, not a regular file; give a file")
    if st.st_size > limit:
        raise FileFormatError(p, None, f"is {st.st_size:,} bytes, above the "
                              f"{limit // 1024} KiB limit for a file of this kind; "
                              "is it the right file?")


def load_yaml(path: str | os.PathLike[str]) -> object:
    """Read a YAML file, turning I/O and syntax problems into one-line user errors.

    Bounded (see :func:`read_file_bytes` and :func:`parse_yaml`): whatever the file
    holds, this returns or raises :class:`~firmware_tools.io.errors.FileFormatError`."""
    return parse_yaml(read_file_bytes(path), path)


def parse_yaml(data: bytes, path: str | os.PathLike[str] | None = None) -> object:
    """Parse YAML bytes already read (e.g. by :func:`read_file_bytes`, so that what is
    hashed is what is parsed) with the project's strict loader.

    Strict where PyYAML is lax: a key given twice in one mapping is an error naming the
    key and both lines (PyYAML would keep the last silently); anchors and aliases are
    counted in full, so that they cannot multiply a file's size; nesting deeper than
    :data:`MAX_YAML_DEPTH`, more than :data:`MAX_YAML_NODES` nodes, and integers longer
    than :data:`MAX_INT_DIGITS` digits are refused before anything big is built."""
    from firmware_tools.io.errors import FileFormatError

    p = Path(path) if path is not None else None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(p, None, f"not UTF-8 text (byte {exc.start}): is it the right "
                              "file?") from None
    if "\x00" in text:
        raise FileFormatError(p, None, "holds a NUL byte: not a text file")
    deep = _OPENERS.search(text)
    if deep:  # found at C speed, before PyYAML's scanner looks ahead through them
        line = text.count("\n", 0, deep.start()) + 1
        raise FileFormatError(p, f"line {line}", f"nested more than {MAX_YAML_DEPTH} levels deep")
    loader = _StrictLoader(text)
    try:
        return loader.get_single_data()
    except _Refused as exc:
        raise FileFormatError(p, exc.where, exc.message) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise FileFormatError(p, where, f"not valid YAML: {problem}") from None
    except RecursionError:  # not expected: the depth is bounded first
        raise FileFormatError(p, None, "nested too deeply") from None
    except (ValueError, OverflowError, TypeError) as exc:  # a scalar PyYAML cannot convert
        raise FileFormatError(p, None, f"not valid YAML: {str(exc).splitlines()[0]}") from None
    finally:
        loader.dispose()


_OPENERS = re.compile(r"(?:[\[{][ \t\r\n]*){" + str(MAX_YAML_DEPTH + 1) + "}")


class _Refused(Exception):
    def __init__(self, mark: yaml.Mark | None, message: str) -> None:
        self.where = f"line {mark.line + 1}" if mark is not None else None
        self.message = message
        super().__init__(message)


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with bounded composition and no duplicate keys (see :func:`parse_yaml`)."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._peak = 0  # deepest level reached so far
        self._nodes = 0
        self._anchored: dict[str, tuple[int, int]] = {}  # anchor -> (nodes, levels) below it

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node | None:
        # The composer recurses once per nesting level: count before going deeper. An alias
        # counts as everything its anchor holds (and as deep), so aliases cannot multiply a
        # file's size or depth past the limits ("billion laughs").
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            size, levels = self._anchored.get(event.anchor, (0, 0))
            self._count(event, size, self._depth + levels)
            return super().compose_node(parent, index)
        self._count(event, 1, self._depth)
        nests = isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent))
        anchor = getattr(event, "anchor", None)
        nodes0, depth0, peak0 = self._nodes, self._depth, self._peak
        self._peak = self._depth
        if nests:
            self._depth += 1
            self._count(event, 0, self._depth)
        try:
            return super().compose_node(parent, index)
        finally:
            if nests:
                self._depth -= 1
            if anchor:
                self._anchored[anchor] = (self._nodes - nodes0, self._peak - depth0)
            self._peak = max(peak0, self._peak)

    def _count(self, event: yaml.Event, nodes: int, depth: int) -> None:
        self._nodes += nodes
        self._peak = max(self._peak, depth)
        if self._nodes > MAX_YAML_NODES:
            raise _Refused(event.start_mark, f"more than {MAX_YAML_NODES:,} values (aliases "
                           "counted in full): far larger than any file of this kind")
        if depth > MAX_YAML_DEPTH:
            raise _Refused(event.start_mark, f"nested more than {MAX_YAML_DEPTH} levels deep")

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        if isinstance(node, yaml.MappingNode):
            # Keys written in this mapping; keys merged in with `<<:` may be overridden.
            seen: dict[object, yaml.Node] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: PyYAML says so itself
                    continue
                if first is not None:
                    raise _Refused(key_node.start_mark,
                                   f"key {key!r} given twice (first on line "
                                   f"{first.start_mark.line + 1}); keep one")
                seen[key] = key_node
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        digits = sum(c.isalnum() for c in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise _Refused(node.start_mark, f"an integer of {digits} digits: out of range")
        return super().construct_yaml_int(node)


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _StrictLoader.construct_yaml_int)
# On the project's loader only (add_implicit_resolver copies the resolver table first):
# ``yaml.safe_load`` elsewhere is unchanged.
_StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", EXPONENT_FLOAT, _EXPONENT_FIRST)
