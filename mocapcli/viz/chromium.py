"""Headless Chromium over the DevTools protocol, for screenshots of the HTML player.

Chromium is driven through ``--remote-debugging-pipe``: protocol messages travel on
two inherited file descriptors (3: commands in, 4: replies out), NUL-separated JSON.
No port is opened and no websocket library is needed. The flags keep the browser off
the network entirely (no background updates, sync or QUIC probes).

Used by ``mocapcli view --screenshot`` and ``--sheet`` and by the browser tests.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import queue
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mocapcli.errors import MocapError

__all__ = ["Browser", "Page", "find_chromium", "screenshot_html", "screenshot_sheet",
           "ChromiumError",
           "CHROMIUM_ENV", "CHROMIUM_FLAGS"]

#: Environment variable naming the browser executable, if not on PATH as ``chromium``.
CHROMIUM_ENV = "MOCAPCLI_CHROMIUM"
_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--no-default-browser-check", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--disable-extensions",
    "--disable-default-apps", "--disable-breakpad", "--metrics-recording-only",
    "--mute-audio", "--hide-scrollbars", "--disable-dev-shm-usage",
    # rAF and timers must run at full rate in a page nobody looks at.
    "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
    "--allow-file-access-from-files",
)


class ChromiumError(MocapError):
    """The browser is missing, failed to start, or a protocol call failed."""


def find_chromium() -> str:
    """Path of the Chromium executable: ``$MOCAPCLI_CHROMIUM`` or the first of
    chromium, chromium-browser, google-chrome on PATH."""
    given = os.environ.get(CHROMIUM_ENV)
    if given:
        if shutil.which(given) is None:
            raise ChromiumError(f"{CHROMIUM_ENV}={given} is not an executable")
        return shutil.which(given)  # type: ignore[return-value]
    for name in _NAMES:
        found = shutil.which(name)
        if found:
            return found
    raise ChromiumError("headless Chromium is needed and was not found: install it "
                        "(Debian: apt-get install chromium) or set "
                        f"{CHROMIUM_ENV} to its path")


def _high_fd(fd: int) -> int:
    high = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
    os.close(fd)
    return high


class Browser:
    """A headless Chromium process and its DevTools pipe.

    Use as a context manager; :meth:`new_page` opens a tab. Protocol events are kept
    per session in ``page.events``.
    """

    def __init__(self, executable: str | None = None, *, timeout: float = 30.0):
        self.executable = executable or find_chromium()
        self.timeout = timeout
        self._profile = tempfile.mkdtemp(prefix="mocapcli-chromium-")
        cmd_r, cmd_w = os.pipe()
        out_r, out_w = os.pipe()
        err_r, err_w = os.pipe()
        # Move the child's ends above 9 so that putting them on fds 3 and 4 can never
        # overwrite one of them first.
        cmd_r, out_w, err_w = (_high_fd(fd) for fd in (cmd_r, out_w, err_w))
        args = [self.executable, *CHROMIUM_FLAGS, f"--user-data-dir={self._profile}",
                "--remote-debugging-pipe", "about:blank"]
        actions = [
            (os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0),
            (os.POSIX_SPAWN_OPEN, 1, os.devnull, os.O_WRONLY, 0),
            (os.POSIX_SPAWN_DUP2, err_w, 2),
            (os.POSIX_SPAWN_DUP2, cmd_r, 3),
            (os.POSIX_SPAWN_DUP2, out_w, 4),
        ]
        try:
            self._pid = os.posix_spawn(self.executable, args, os.environ,
                                       file_actions=actions, setsid=True)
        except OSError as err:
            raise ChromiumError(f"cannot start {self.executable}: {err}") from None
        finally:
            for fd in (cmd_r, out_w, err_w):
                os.close(fd)
        self._stderr = os.fdopen(err_r, "rb")
        self._out = os.fdopen(cmd_w, "wb", buffering=0)
        self._in = os.fdopen(out_r, "rb", buffering=0)
        self._stderr_lines: list[str] = []
        self._replies: dict[int, queue.Queue] = {}
        self._events: dict[str | None, list[dict]] = {}
        self._lock = threading.Lock()
        self._next_id = 0
        self._closed = False
        self._reader = threading.Thread(target=self._read_loop, daemon=True)
        self._reader.start()
        self._err_reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._err_reader.start()
        try:
            self.version = self.call("Browser.getVersion")
        except ChromiumError:
            self.close()
            raise

    # ----------------------------------------------------------------- protocol
    def _read_stderr(self) -> None:
        for raw in self._stderr:
            if len(self._stderr_lines) < 200:
                self._stderr_lines.append(raw.decode("utf-8", "replace").rstrip())

    def _read_loop(self) -> None:
        buf = b""
        while True:
            try:
                chunk = self._in.read(1 << 16)
            except OSError:
                chunk = b""
            if not chunk:
                break
            buf += chunk
            while b"\0" in buf:
                raw, buf = buf.split(b"\0", 1)
                msg = json.loads(raw)
                if "id" in msg:
                    with self._lock:
                        q = self._replies.get(msg["id"])
                    if q is not None:
                        q.put(msg)
                else:
                    with self._lock:
                        self._events.setdefault(msg.get("sessionId"), []).append(msg)
        with self._lock:
            for q in self._replies.values():
                q.put({"error": {"message": "the browser closed the DevTools pipe"},
                       "closed": True})

    def call(self, method: str, params: dict | None = None, *, session: str | None = None,
             timeout: float | None = None) -> dict:
        """Send one protocol command and wait for its result."""
        with self._lock:
            self._next_id += 1
            msg_id = self._next_id
            q: queue.Queue = queue.Queue()
            self._replies[msg_id] = q
        msg: dict[str, Any] = {"id": msg_id, "method": method, "params": params or {}}
        if session is not None:
            msg["sessionId"] = session
        try:
            self._out.write(json.dumps(msg).encode("utf-8") + b"\0")
        except OSError as err:
            raise ChromiumError(f"the browser is gone ({err}); stderr: "
                                f"{' | '.join(self._stderr_lines[-5:])}") from None
        try:
            reply = q.get(timeout=timeout or self.timeout)
        except queue.Empty:
            raise ChromiumError(f"no reply to {method} within {timeout or self.timeout} s") \
                from None
        finally:
            with self._lock:
                self._replies.pop(msg_id, None)
        if "error" in reply:
            message = f"{method}: {reply['error'].get('message')}"
            if reply.get("closed") and self._stderr_lines:
                message += "; browser stderr: " + " | ".join(self._stderr_lines[-3:])
            raise ChromiumError(message)
        return reply.get("result", {})

    def events(self, session: str | None) -> list[dict]:
        with self._lock:
            return list(self._events.get(session, []))

    # ----------------------------------------------------------------- pages
    def new_page(self, width: int = 1200, height: int = 700) -> Page:
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.call("Target.attachToTarget",
                            {"targetId": target, "flatten": True})["sessionId"]
        page = Page(self, target, session)
        for domain in ("Page", "Runtime", "Log", "Network"):
            page.call(f"{domain}.enable")
        page.call("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
        return page

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.call("Browser.close", timeout=5)
        except ChromiumError:
            pass
        if not self._wait(10):
            # The browser's whole process group: it was started in a session of its own.
            try:
                os.killpg(self._pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self._wait(None)
        for stream in (self._out, self._in, self._stderr):
            try:
                stream.close()
            except OSError:
                pass
        shutil.rmtree(self._profile, ignore_errors=True)

    def _wait(self, timeout: float | None) -> bool:
        """Reap the browser process; False if it is still running after ``timeout``."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            try:
                pid, _ = os.waitpid(self._pid, 0 if deadline is None else os.WNOHANG)
            except ChildProcessError:
                return True
            if pid:
                return True
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(0.02)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Page:
    """One tab: navigation, script evaluation, input, screenshots, and what it logged."""

    def __init__(self, browser: Browser, target: str, session: str):
        self.browser = browser
        self.target = target
        self.session = session

    def call(self, method: str, params: dict | None = None, **kw) -> dict:
        return self.browser.call(method, params, session=self.session, **kw)

    @property
    def events(self) -> list[dict]:
        return self.browser.events(self.session)

    def wait_for_event(self, method: str, *, after: int = 0, timeout: float = 30.0) -> dict:
        """The first ``method`` event at index >= ``after`` in :attr:`events`."""
        deadline = time.monotonic() + timeout
        while True:
            for ev in self.events[after:]:
                if ev.get("method") == method:
                    return ev
            if time.monotonic() > deadline:
                raise ChromiumError(f"no {method} event within {timeout} s")
            time.sleep(0.005)

    def navigate(self, url: str, *, timeout: float = 60.0) -> float:
        """Load ``url`` and wait for its load event; returns the wall time in seconds."""
        mark = len(self.events)
        start = time.perf_counter()
        reply = self.call("Page.navigate", {"url": url}, timeout=timeout)
        if reply.get("errorText"):
            raise ChromiumError(f"cannot open {url}: {reply['errorText']}")
        self.wait_for_event("Page.loadEventFired", after=mark, timeout=timeout)
        return time.perf_counter() - start

    def evaluate(self, expression: str, *, timeout: float | None = None) -> Any:
        """The JSON value of a JavaScript expression (promises are awaited)."""
        reply = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                               "awaitPromise": True}, timeout=timeout)
        if "exceptionDetails" in reply:
            details = reply["exceptionDetails"]
            text = details.get("exception", {}).get("description") or details.get("text")
            raise ChromiumError(f"JavaScript error: {text}")
        return reply.get("result", {}).get("value")

    def wait_for(self, expression: str, *, timeout: float = 30.0) -> Any:
        """Poll until ``expression`` is truthy; returns its value."""
        deadline = time.monotonic() + timeout
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise ChromiumError(f"timed out waiting for {expression}")
            time.sleep(0.01)

    def screenshot(self) -> bytes:
        """PNG of the viewport."""
        return base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"})["data"])

    def mouse(self, kind: str, x: float, y: float, **extra) -> None:
        self.call("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, **extra})

    def key(self, key: str, code: str | None = None, key_code: int | None = None,
            text: str | None = None) -> None:
        base: dict[str, Any] = {"key": key, "code": code or key}
        if key_code is not None:
            base["windowsVirtualKeyCode"] = key_code
        down = {"type": "keyDown", **base}
        if text is not None:
            down["text"] = text
        self.call("Input.dispatchKeyEvent", down)
        self.call("Input.dispatchKeyEvent", {"type": "keyUp", **base})

    def problems(self) -> list[str]:
        """Console errors and warnings, uncaught exceptions and log errors so far."""
        out = []
        for ev in self.events:
            method, params = ev.get("method"), ev.get("params", {})
            if method == "Runtime.consoleAPICalled" and params.get("type") in (
                    "error", "warning", "assert"):
                args = " ".join(str(a.get("value", a.get("description", "")))
                                for a in params.get("args", []))
                out.append(f"console.{params['type']}: {args}")
            elif method == "Runtime.exceptionThrown":
                d = params.get("exceptionDetails", {})
                out.append("exception: " + str(d.get("exception", {}).get("description")
                                                or d.get("text")))
            elif method == "Log.entryAdded" and params.get("entry", {}).get("level") in (
                    "error", "warning"):
                out.append(f"log {params['entry']['level']}: {params['entry'].get('text')}")
        return out

    def requests(self) -> list[str]:
        """URLs of every request the page made (the document itself included)."""
        return [ev["params"]["request"]["url"] for ev in self.events
                if ev.get("method") == "Network.requestWillBeSent"]


def screenshot_html(html_text: str, *, width: int = 1200, height: int = 700,
                    fragment: str = "", executable: str | None = None) -> bytes:
    """A PNG of an HTML page (e.g. :func:`mocapcli.viz.html.render_html`'s output).

    ``fragment`` is appended to the URL after ``#`` (the player reads ``frame=N``,
    ``camera=NAME``, ``yaw=DEG`` ... from it). Fails if the page logs an error.
    """
    folder = Path(tempfile.mkdtemp(prefix="mocapcli-shot-"))
    try:
        with Browser(executable) as browser:
            page = _open_player(browser, html_text, folder, fragment, width, height)
            return page.screenshot()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


#: Colour of the 1-pixel line drawn over the first column of every sheet tile but the
#: first, so neighbouring frames read apart (a grey between the page's background and
#: its grid lines).
_SHEET_SEPARATOR = "#8a8a85"


def screenshot_sheet(html_text: str, fragments: Sequence[str], *, width: int = 480,
                     height: int = 600, executable: str | None = None) -> bytes:
    """A contact sheet: one PNG with the player at each of ``fragments``, side by side.

    Parameters
    ----------
    html_text : str
        The player page (:func:`mocapcli.viz.html.render_html`).
    fragments : sequence of str
        One URL fragment per tile, left to right (e.g. ``"frame=31"``); equal fragments
        give equal tiles.
    width, height : int
        Pixels of each tile (the page's viewport).

    Returns
    -------
    bytes
        A PNG ``len(fragments) * width`` pixels wide and ``height`` high.

    One browser takes every tile: the page is loaded once and moved between tiles by
    changing its fragment, which the player applies as a link would. The tiles are
    then laid side by side in a second page of the sheet's size and that page is
    captured, so no image library is needed; at a device scale of 1 the tiles are
    copied pixel for pixel.
    """
    if not fragments:
        raise ChromiumError("a contact sheet needs at least one frame")
    folder = Path(tempfile.mkdtemp(prefix="mocapcli-sheet-"))
    try:
        with Browser(executable) as browser:
            page = _open_player(browser, html_text, folder, fragments[0], width, height)
            shots = {fragments[0]: page.screenshot()}
            for fragment in fragments[1:]:
                if fragment in shots:
                    continue
                # The player redraws on hashchange; two animation frames later it is painted.
                page.evaluate(
                    "new Promise(r => { addEventListener('hashchange', () => "
                    "requestAnimationFrame(() => requestAnimationFrame(() => r(true))), "
                    f"{{once: true}}); location.hash = {json.dumps(fragment)}; }})")
                _check(page)
                shots[fragment] = page.screenshot()
            names = {}
            for k, fragment in enumerate(shots):
                names[fragment] = f"tile{k}.png"
                (folder / names[fragment]).write_bytes(shots[fragment])
            tiles = "".join(f'<div class="t"><img src="{names[f]}" width="{width}" '
                            f'height="{height}" alt=""></div>' for f in fragments)
            sheet = folder / "sheet.html"
            sheet.write_text(
                "<!DOCTYPE html><html><head><meta charset='utf-8'><style>"
                "html, body { margin: 0; background: #fff; } body { display: flex; }"
                " .t { position: relative; flex: none; } img { display: block; }"
                f" .t + .t::before {{ content: ''; position: absolute; left: 0; top: 0;"
                f" bottom: 0; width: 1px; background: {_SHEET_SEPARATOR}; }}"
                f"</style></head><body>{tiles}</body></html>", encoding="utf-8")
            board = browser.new_page(width * len(fragments), height)
            board.navigate(sheet.as_uri())
            board.wait_for("Array.from(document.images).every(i => i.complete)")
            if not board.evaluate("Array.from(document.images).every(i => i.naturalWidth > 0)"):
                raise ChromiumError("the contact sheet's tiles did not load")
            return board.screenshot()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _open_player(browser: Browser, html_text: str, folder: Path, fragment: str,
                 width: int, height: int) -> Page:
    """A tab showing ``html_text`` (written into ``folder``) at ``fragment``, drawn."""
    page_path = folder / "view.html"
    page_path.write_text(html_text, encoding="utf-8")
    page = browser.new_page(width, height)
    url = page_path.as_uri() + (f"#{fragment}" if fragment else "")
    page.navigate(url)
    page.wait_for("document.documentElement.getAttribute('data-ready') === '1'"
                  " || document.getElementById('error').textContent !== ''")
    _check(page)
    # Two animation frames: any redraw the page queued has been painted.
    page.evaluate("new Promise(r => requestAnimationFrame(() => "
                  "requestAnimationFrame(() => r(true))))")
    return page


def _check(page: Page) -> None:
    problems = page.problems()
    if problems:
        raise ChromiumError("the page reported: " + "; ".join(problems[:3]))
