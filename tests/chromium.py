"""Headless Chromium driven through the Chrome DevTools protocol, over a pipe (no websocket needed).

``chromium --remote-debugging-pipe`` reads protocol commands on its file
descriptor 3 and writes replies and events on 4, each a JSON message ended by
a NUL byte. :class:`Browser` opens a page, waits until the page says it is
ready, takes a screenshot and records every request the page made (DevTools'
``Network.requestWillBeSent``), console errors and uncaught exceptions. WebGL
runs on SwiftShader, in software.
"""

from __future__ import annotations

import base64
import fcntl
import io
import json
import os
import queue
import shutil
import subprocess
import tempfile
import threading
import time

import numpy as np

NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str | None:
    """The browser's path: ``$CHROMIUM``, else the first of :data:`NAMES` on the PATH."""
    given = os.environ.get("CHROMIUM")
    if given:
        return given
    return next((path for path in map(shutil.which, NAMES) if path), None)


class Browser:
    """One headless Chromium; use as a context manager."""

    def __init__(self, executable: str, size=(800, 600)):
        self.size = size
        self.profile = tempfile.mkdtemp(prefix="ilmshade-chromium-")
        to_browser_r, to_browser_w = os.pipe()
        from_browser_r, from_browser_w = os.pipe()
        # Keep our descriptors clear of 3 and 4, which the child's must be.
        fds = [fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in (to_browser_r, from_browser_w)]
        for fd in (to_browser_r, from_browser_w):
            os.close(fd)
        child_read, child_write = fds

        def place():
            os.dup2(child_read, 3, inheritable=True)
            os.dup2(child_write, 4, inheritable=True)

        args = [executable, "--headless", "--remote-debugging-pipe", "--no-sandbox", "--no-first-run",
                "--no-default-browser-check", "--disable-gpu-sandbox", "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--mute-audio", "--hide-scrollbars",
                f"--user-data-dir={self.profile}", f"--window-size={size[0]},{size[1]}", "about:blank"]
        # close_fds=False: the child would close 3 and 4 after ``place``; Python's own descriptors
        # are not inheritable (PEP 446), so nothing else leaks into the browser.
        self.process = subprocess.Popen(args, preexec_fn=place, close_fds=False, stdin=subprocess.DEVNULL,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(child_read)
        os.close(child_write)
        self._write = os.fdopen(to_browser_w, "wb", buffering=0)
        self._read = os.fdopen(from_browser_r, "rb", buffering=0)
        self._next_id = 0
        self._replies: dict[int, queue.Queue] = {}
        self.events: list[dict] = []
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read_messages, daemon=True)
        self._reader.start()
        self.session = None

    # --- the protocol ----------------------------------------------------------------------

    def _read_messages(self) -> None:
        pending = b""
        while True:
            data = self._read.read(1 << 16)
            if not data:
                return
            pending += data
            while b"\0" in pending:
                raw, pending = pending.split(b"\0", 1)
                message = json.loads(raw)
                if "id" in message:
                    with self._lock:
                        box = self._replies.get(message["id"])
                    if box is not None:
                        box.put(message)
                else:
                    self.events.append(message)

    def send(self, method: str, params: dict | None = None, *, session: bool = True, timeout: float = 60.0):
        """Send one command; its ``result`` (raises on a protocol error)."""
        with self._lock:
            self._next_id += 1
            ident = self._next_id
            box: queue.Queue = queue.Queue()
            self._replies[ident] = box
        message = {"id": ident, "method": method, "params": params or {}}
        if session and self.session is not None:
            message["sessionId"] = self.session
        self._write.write(json.dumps(message).encode() + b"\0")
        try:
            reply = box.get(timeout=timeout)
        except queue.Empty:
            raise TimeoutError(f"Chromium did not answer {method} within {timeout:g} s") from None
        if "error" in reply:
            raise RuntimeError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    # --- pages -----------------------------------------------------------------------------

    def open(self, url: str, *, ready: str = "window.ilmshadeReady === true",
             failed: str = "window.ilmshadeError || null", timeout: float = 60.0) -> None:
        """Open ``url`` in a new tab and wait until ``ready`` is true (or ``failed`` says why not)."""
        self.events.clear()
        target = self.send("Target.createTarget", {"url": "about:blank"}, session=False)["targetId"]
        self.session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True},
                                 session=False)["sessionId"]
        for method in ("Network.enable", "Runtime.enable", "Page.enable", "Log.enable"):
            self.send(method)
        self.send("Emulation.setDeviceMetricsOverride",
                  {"width": self.size[0], "height": self.size[1], "deviceScaleFactor": 1, "mobile": False})
        self.send("Page.navigate", {"url": url})
        deadline = time.monotonic() + timeout
        while True:
            if self.evaluate(ready):
                return
            reason = self.evaluate(failed)
            if reason:
                raise RuntimeError(f"the page failed: {reason}; console: {self.console_errors()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"the page was not ready within {timeout:g} s; console: {self.console_errors()}")
            time.sleep(0.1)

    def evaluate(self, expression: str):
        result = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True})
        return result.get("result", {}).get("value")

    def screenshot(self) -> np.ndarray:
        """The page as uint8 RGB, (height, width, 3)."""
        from PIL import Image

        data = self.send("Page.captureScreenshot", {"format": "png"})["data"]
        with Image.open(io.BytesIO(base64.b64decode(data))) as image:
            return np.asarray(image.convert("RGB"))

    def requested_urls(self) -> list[str]:
        """Every URL the page asked for (documents, scripts, images, fetches), in order."""
        return [e["params"]["request"]["url"] for e in self.events
                if e.get("method") == "Network.requestWillBeSent"]

    def console_errors(self) -> list[str]:
        found = []
        for e in self.events:
            method, params = e.get("method"), e.get("params", {})
            if method == "Runtime.exceptionThrown":
                details = params.get("exceptionDetails", {})
                found.append(details.get("exception", {}).get("description") or details.get("text", ""))
            elif method == "Runtime.consoleAPICalled" and params.get("type") == "error":
                found.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", [])))
            elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
                found.append(params["entry"].get("text", ""))
        return found

    # --- closing ---------------------------------------------------------------------------

    def close(self) -> None:
        try:
            self.send("Browser.close", session=False, timeout=10)
        except (OSError, RuntimeError, TimeoutError):
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        for stream in (self._write, self._read):
            try:
                stream.close()
            except OSError:
                pass
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
