"""The browser check: a recording served by ``replay --web`` loads in headless Chromium
with its layout.

The viewer draws everything on a canvas, so the page's DOM holds no panel names; what
can be checked is what the viewer itself holds. Its page keeps the viewer handle as
``window._handle``, whose ``save_blueprint()`` and ``save_recording()`` give the active
layout and recording back as .rrd bytes: the test reads those with rerun's own reader
and asserts every view of the layout and every entity path of the file arrived in the
browser. Chromium is driven over the DevTools protocol on a pipe (no debugging port);
the viewer's two ports bind 127.0.0.1. Skipped when Chromium is not installed
(Debian: ``apt-get install -y chromium``).

``FIRMWARE_TOOLS_SCREENSHOT=docs/replay.png`` also keeps the screenshot there.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from firmware_tools.recording.rerun import blueprint_views, read_rrd
from tests.conftest import REPO_ROOT
from tests.test_recording import free_port

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="headless Chromium is not installed (Debian: apt-get install -y "
    "chromium); the browser check of replay --web needs it")
LOAD_TIMEOUT = 300.0  # s: the viewer ingests slowly on a software rasteriser and a busy host


class DevTools:
    """Chromium headless, driven over the DevTools protocol on a pipe (fds 3 and 4)."""

    def __init__(self, url: str, profile: Path, log: Path) -> None:
        to_chrome_r, self._w = os.pipe()
        self._r, from_chrome_w = os.pipe()

        def fds() -> None:  # in the child: its fd 3 reads our commands, fd 4 answers
            a, b = os.dup(to_chrome_r), os.dup(from_chrome_w)
            os.dup2(a, 3)
            os.dup2(b, 4)
            os.set_inheritable(3, True)
            os.set_inheritable(4, True)

        self._err = open(log, "w")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--window-size=1400,800", "--no-first-run",
             "--no-default-browser-check", "--disable-extensions", "--disable-sync",
             f"--user-data-dir={profile}", "--remote-debugging-pipe", url],
            preexec_fn=fds, close_fds=False, stdout=subprocess.DEVNULL, stderr=self._err,
            start_new_session=True)  # noqa: PLW1509
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf = b""
        self._id = 0
        page = next(t for t in self.send("Target.getTargets")["targetInfos"]
                    if t["type"] == "page")
        self.session = self.send("Target.attachToTarget",
                                 {"targetId": page["targetId"], "flatten": True})["sessionId"]

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self._buf:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise RuntimeError("Chromium closed the DevTools pipe")
                self._buf += chunk
            raw, self._buf = self._buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def evaluate(self, expression: str) -> object:
        res = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True},
                        self.session)
        if "exceptionDetails" in res:
            raise RuntimeError(f"{expression[:60]}: {res['exceptionDetails']}")
        return res["result"].get("value")

    def handle_bytes(self, method: str) -> bytes | None:
        """``window._handle.<method>()`` (.rrd bytes), or None while the viewer starts."""
        js = ("(() => { const h = window._handle; if (!h) return null; let b; try { b = h."
              + method + "(); } catch (e) { return null; } let s = ''; for (let i = 0; "
              "i < b.length; i += 32768) s += String.fromCharCode.apply(null, "
              "b.subarray(i, i + 32768)); return btoa(s); })()")
        out = self.evaluate(js)
        return None if out is None else base64.b64decode(out)

    def screenshot(self) -> bytes:
        return base64.b64decode(self.send("Page.captureScreenshot", {"format": "png"},
                                          self.session)["data"])

    def close(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGTERM)  # the browser and its helpers
        except ProcessLookupError:
            pass
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)
        self._err.close()


def _rows(data: dict, entity: str) -> int:
    return sum(rb.num_rows for rb in data.get(entity, []))


def test_replay_web_shows_the_layout_in_headless_chromium(tmp_path):
    from firmware_tools.recording.layout import PHYSICS_ROBOT_VIEW, TORQUE_VIEW, leg_view_name
    from tests.test_cli import cli

    log = tmp_path / "demo.rrd"
    res = cli("physics", "trot-sprint", "--cycles", "1", "--log", str(log))
    assert res.returncode == 1, res.stderr  # the trot is not static walking: a FAIL verdict
    want_views = blueprint_views(log)
    want = read_rrd(log)
    assert PHYSICS_ROBOT_VIEW in want_views and TORQUE_VIEW in want_views
    port, grpc = free_port(), free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "firmware_tools", "replay", str(log), "--web", "--port",
         str(port), "--grpc-port", str(grpc)], cwd=REPO_ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    browser = None
    try:
        line = server.stdout.readline()
        url = line.split("(127.0.0.1 only): ", 1)[1].split()[0]
        assert url.startswith(f"http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A")
        listening = ""
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and f"127.0.0.1:{port} " not in listening:
            time.sleep(0.2)
            listening = subprocess.run(["ss", "-ltn"], capture_output=True, text=True).stdout
        ours = [ln for ln in listening.splitlines() if f":{port} " in ln or f":{grpc} " in ln]
        assert len(ours) >= 2 and all("127.0.0.1:" in ln for ln in ours), listening
        browser = DevTools(url, tmp_path / "profile", tmp_path / "chromium.log")
        # Wait for the viewer to hold the whole recording (it streams in over gRPC).
        got: dict = {}
        saved = tmp_path / "browser.rrd"
        deadline = time.monotonic() + LOAD_TIMEOUT
        while time.monotonic() < deadline:
            data = browser.handle_bytes("save_recording")
            if data:
                saved.write_bytes(data)
                got = read_rrd(saved)
                if all(_rows(got, e) == _rows(want, e) for e in want):
                    break
            time.sleep(2.0)
        assert browser.evaluate("window._handle.has_panicked()") is False
        missing = sorted(e for e in want if _rows(got, e) != _rows(want, e))
        assert not missing, f"not all in the browser after {LOAD_TIMEOUT:g} s: {missing}"
        # The layout the viewer shows is the recording's, every view named.
        bp = tmp_path / "browser-blueprint.rrd"
        bp.write_bytes(browser.handle_bytes("save_blueprint") or b"")
        views = blueprint_views(bp)
        assert views == want_views
        for leg in ("FL", "FR", "RL", "RR"):
            assert leg_view_name(leg) in views
        assert {"events", "stability distance (m)", PHYSICS_ROBOT_VIEW, TORQUE_VIEW} <= set(views)
        for entity in ("/robot", "/robot/legs", "/world/contacts", "/world/contact_forces",
                       "/torques/FL/q2", "/events"):  # the views' contents, row for row
            assert _rows(got, entity) == _rows(want, entity) > 0, entity
        time.sleep(3.0)  # a few frames at the end of the run (the layout follows the end)
        png = browser.screenshot()
        shot = tmp_path / "replay.png"
        shot.write_bytes(png)
        import matplotlib.image

        img = matplotlib.image.imread(shot)
        assert img.shape[0] >= 600 and img.shape[1] >= 1200
        # not a blank page: the plots, text and the robot give many distinct colours
        assert len(np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 200
        keep = os.environ.get("FIRMWARE_TOOLS_SCREENSHOT")
        if keep:
            shutil.copyfile(shot, keep)
    finally:
        if browser is not None:
            browser.close()
        os.killpg(server.pid, signal.SIGTERM)  # the viewer and anything it started
        server.wait(timeout=20)
    assert subprocess.run(["pgrep", "-f", f"web-viewer-port {port}"]).returncode == 1
