"""``firmware-tools replay FILE.rrd``: open a recording in the rerun viewer, or summarise it."""

from __future__ import annotations

import argparse
import os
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
    p.add_argument("--port", type=int, default=9090, help="--web: HTTP port (9090)")
    p.add_argument("--grpc-port", type=int, default=9876,
                   help="port of rerun's data server (the viewer's, or the one behind --web), "
                   "on 127.0.0.1 (9876)")
    return p


def summary(path: Path) -> str:
    from firmware_tools.recording.rerun import blueprint_views, read_rrd, text_log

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
    events = text_log(data.get("/events", []))
    lines.append(f"events ({len(events)}):")
    lines += [f"  {t:9.3f} s  {text}" for t, text in events]
    return "\n".join(lines)


def _rerun() -> str:
    """The viewer binary itself (not the Python launcher that would run it as a child)."""
    from firmware_tools.recording.rerun import rerun_executable

    found = rerun_executable()
    if not found:
        raise UserError("the rerun viewer is not installed (pip install rerun-sdk)")
    return found


def run(args: argparse.Namespace) -> int:
    path = Path(args.rrd)
    if not path.is_file():
        raise UserError(f"{path}: no such recording")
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

    if not args.web:
        if not has_display():
            raise UserError(NO_DISPLAY.format(path=path, why="no $DISPLAY or $WAYLAND_DISPLAY"))
        # The native viewer also serves its data port: 127.0.0.1 only.
        cmd = [_rerun(), "--bind", "127.0.0.1", "--port", str(args.grpc_port), str(path)]
        return native_viewer(cmd, analytics_off_env(exe=cmd[0]), path)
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
