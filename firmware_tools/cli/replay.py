"""``firmware-tools replay FILE.rrd``: open a recording in the rerun viewer, or summarise it."""

from __future__ import annotations

import argparse
import os
import stat
import sys
import time
import warnings
from pathlib import Path

from firmware_tools.cli import command_parser, report
from firmware_tools.io.errors import UserError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = command_parser(sub, "replay",
        description="Open a recording in the rerun viewer (its data port on 127.0.0.1; it "
        "needs a display, else use --web); --web serves rerun's web viewer on 127.0.0.1 only "
        "and prints the URL; --summary prints the entities, row counts, time span, layout and "
        "events without any viewer.")
    p.add_argument("rrd", metavar="FILE.rrd")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1")
    g.add_argument("--summary", action="store_true", help="print a summary, no viewer")
    p.add_argument("--port", "--web-port", dest="port", type=_port, default=WEB_PORT,
                   help=f"--web: HTTP port of the web viewer, on 127.0.0.1 ({WEB_PORT})")
    p.add_argument("--grpc-port", type=_port, default=GRPC_PORT,
                   help="port of rerun's data server (the viewer's, or the one behind --web), "
                   f"on 127.0.0.1 ({GRPC_PORT})")
    return p


WEB_PORT = 9090
GRPC_PORT = 9876
#: What writes a recording, for the errors that say what to give instead.
WRITERS = "`simulate --log`, `physics --log`, `run --log` or `optimise --log`"
#: The first bytes of every rerun recording (RRF0 ... RRF2 across rerun's versions).
RRD_MAGIC = b"RRF"


def _port(text: str) -> int:
    """A TCP port number, 1-65535 (argparse reports anything else in one line)."""
    value = int(text)
    if not 1 <= value <= 65535:
        raise ValueError(text)
    return value


_port.__name__ = "port (1-65535)"  # what argparse's one-line error calls it


def check_recording(path: Path) -> None:
    """Refuse, in one line naming what ``path`` is, anything that is not a rerun
    recording: a missing file, a directory, a FIFO, device or socket (checked with
    ``os.stat`` before opening: reading a FIFO would block), an empty file, or a file that
    does not start with rerun's header (a gait table, a CAN log, ...)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UserError(f"{path}: no such file; give a recording (FILE.rrd, as {WRITERS} "
                        "write it)") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        inside = sorted(p.name for p in path.glob("*.rrd") if p.is_file())
        which = (f"it holds {', '.join(inside[:3])}{', ...' if len(inside) > 3 else ''}: "
                 "give one of them" if inside else f"give the FILE.rrd that {WRITERS} wrote")
        raise UserError(f"{path}: is a directory, not a recording; {which}")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else
                "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
                "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise UserError(f"{path}: is {kind}, not a recording file; give the FILE.rrd that "
                        f"{WRITERS} wrote")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        try:
            head = os.read(fd, 256)
        finally:
            os.close(fd)
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not head:
        raise UserError(f"{path}: is empty, not a rerun recording (a run stopped before it "
                        "wrote anything?)")
    if not head.startswith(RRD_MAGIC):
        try:
            text = head.decode("utf-8")
            what = ("a text file" if all(c.isprintable() or c in "\t\r\n" for c in text)
                    else "a binary file")
        except UnicodeDecodeError:
            what = "a binary file"
        raise UserError(f"{path}: is not a rerun recording ({what} without rerun's "
                        f"{RRD_MAGIC.decode()} header); give the FILE.rrd that {WRITERS} "
                        "wrote")


def check_port(port: int, option: str, taken: tuple[int, ...] = ()) -> None:
    """Refuse, in one line naming it and a port to try, a port on 127.0.0.1 that the
    viewer could not listen on (already in use, or privileged): rerun's own error is a
    screenful. Bound with SO_REUSEADDR as the viewer binds it, so a port a closed
    connection still holds (TIME_WAIT) is not mistaken for one in use."""
    problem = _bind_problem(port)
    if problem is None:
        return
    free = next((p for p in range(port + 1, min(port + 101, 65536))
                 if p not in taken and _bind_problem(p) is None), None)
    todo = f"try {option} {free}" if free is not None else f"give another {option}"
    raise UserError(f"port {port} on 127.0.0.1 {problem}; {todo}")


def _bind_problem(port: int) -> str | None:
    """Why the viewer could not listen on 127.0.0.1:``port``, or None."""
    import errno
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("127.0.0.1", port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return "is already in use (another viewer, or another program)"
            if exc.errno == errno.EACCES:
                return "needs privileges (a port below 1024)"
            return f"cannot be listened on ({exc.strerror or exc})"
    return None


def summary(path: Path) -> str:
    from firmware_tools.recording.rerun import (
        blueprint_views,
        read_rrd,
        scalar_series,
        text_document,
        text_log,
    )

    data = read_rrd(path)
    lines = [f"{path}:"]
    t_lo, t_hi = float("inf"), float("-inf")
    for entity in sorted(data):
        rows = 0
        for rb in data[entity]:
            rows += rb.num_rows
            if "time" in rb.schema.names and rb.num_rows:
                ns = rb.column(rb.schema.names.index("time")).cast("int64").to_pylist()
                t_lo, t_hi = min(t_lo, min(ns) / 1e9), max(t_hi, max(ns) / 1e9)
        lines.append(f"  {entity:34s} {rows:7d} rows")
    if t_hi >= t_lo:
        lines.append(f"time span {t_lo:.3f} s .. {t_hi:.3f} s")
    views = blueprint_views(path)
    lines.append(f"layout: {len(views)} views" + (f" ({'; '.join(views)})" if views else ""))
    phases = text_document(data.get("/gait/phases", []))
    if phases:
        lines.append(phases.splitlines()[0] + _in_air_counts(
            scalar_series(data.get("/gait/in_air", []))[1], phases))
    events = text_log(data.get("/events", []))
    lines.append(f"events ({len(events)}):")
    lines += [f"  {t:9.3f} s  {text}" for t, text in events]
    return "\n".join(lines)


def _in_air_counts(in_air: object, phases: str) -> str:
    """``; in the air (gait ticks): A 60, B 60, none 12`` from the ``gait/in_air`` series
    (group indices, -1 none), labelled as the ``gait/phases`` document's key says."""
    import re

    import numpy as np

    values = np.asarray(in_air, dtype=float)
    key = next((ln for ln in phases.splitlines() if ln.startswith("gait/in_air:")), "")
    labels = re.findall(r"(?<![-\d])(\d+) = ([A-Z])\b", key)
    if not len(values) or not labels:
        return ""
    counts = [f"{lab} {int(np.sum(values == int(g)))}" for g, lab in labels]
    return "; in the air (gait ticks): " + ", ".join([*counts,
                                                       f"none {int(np.sum(values < 0))}"])


def _rerun() -> str:
    """The viewer binary itself (not the Python launcher that would run it as a child)."""
    from firmware_tools.recording.rerun import rerun_executable

    found = rerun_executable()
    if not found:
        raise UserError("the rerun viewer is not installed (pip install rerun-sdk)")
    return found


def run(args: argparse.Namespace) -> int:
    path = Path(args.rrd)
    check_recording(path)
    if args.summary:
        try:
            with warnings.catch_warnings():  # rerun warns about damaged files: we say it once
                warnings.simplefilter("ignore")
                text = summary(path)
        except Exception as exc:  # noqa: BLE001 - rerun's reader raises its own types
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise UserError(f"{path}: not a readable rerun recording: {first}") from None
        # Printed outside the reader's error handling: a closed stdout is not a bad file.
        return report(text, 0)
    from firmware_tools.recording.rerun import analytics_off_env

    if args.web and args.port == args.grpc_port:
        raise UserError(f"--port and --grpc-port are both {args.port}: the web viewer and "
                        "its data server need a port each")
    if not args.web:
        if not has_display():
            raise UserError(NO_DISPLAY.format(path=path, why="no $DISPLAY or $WAYLAND_DISPLAY"))
        check_port(args.grpc_port, "--grpc-port")
        # The native viewer also serves its data port: 127.0.0.1 only.
        cmd = [_rerun(), "--bind", "127.0.0.1", "--port", str(args.grpc_port), str(path)]
        return native_viewer(cmd, analytics_off_env(exe=cmd[0]), path)
    check_port(args.port, "--port", taken=(args.grpc_port,))
    check_port(args.grpc_port, "--grpc-port", taken=(args.port,))
    cmd = [_rerun(), "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port",
           str(args.port), "--port", str(args.grpc_port), str(path)]
    url = (f"http://127.0.0.1:{args.port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A"
           f"{args.grpc_port}%2Fproxy")
    print(f"web viewer (127.0.0.1 only): {url}  (Ctrl-C stops)", flush=True)
    env = analytics_off_env(exe=cmd[0])  # the viewer's own config home: analytics off
    sys.stdout.flush()
    # Become the viewer (no child left behind when this process is stopped).
    os.execve(cmd[0], cmd, env)
    return 0  # not reached


NO_DISPLAY = ("replay {path}: the native viewer cannot open a window here ({why}); use "
              "`firmware-tools replay {path} --web` and open the URL it prints in a browser, "
              "or --summary for text")
# What the viewer's windowing library (winit) says when it finds no display server.
HOLD_BACK = 5.0  # s
_DISPLAY_ERRORS = ("winit", "failed to open connection to x server", "wayland_display")


def has_display(env: dict[str, str] | None = None) -> bool:
    """Whether a native window can be tried: an X or Wayland display is named."""
    env = os.environ if env is None else env
    return any(env.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def native_viewer(cmd: list[str], env: dict[str, str], path: Path) -> int:
    """Run the native viewer as a child (ended with this process: Linux's parent-death
    signal), passing its output through; a viewer that dies because it found no display
    (a winit error) becomes the one-line hint to use --web."""
    import signal
    import subprocess

    def _die_with_parent() -> None:
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass

    proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True,
                            errors="replace", preexec_fn=_die_with_parent)  # noqa: PLW1509
    # The viewer's log is held back for its first seconds: a viewer that dies for want of
    # a display then says nothing but the hint; one that runs shows all it wrote.
    held: list[str] | None = []
    err: str | None = None
    t0 = time.monotonic()
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            if err is None and any(e in line.lower() for e in _DISPLAY_ERRORS):
                err = line.strip()
            if held is None:
                sys.stderr.write(line)
                continue
            held.append(line)
            if time.monotonic() - t0 > HOLD_BACK:
                sys.stderr.writelines(held)
                held = None
        code = proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        proc.wait(timeout=10)
        return 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if err is not None:  # the exit code may be 0: the message is what counts
        why = err.rsplit(": ", 1)[-1].rstrip(".")
        raise UserError(NO_DISPLAY.format(path=path, why=f"the viewer says: {why}"))
    if held:
        sys.stderr.writelines(held)
    return code
