"""Headless Chromium screenshots of local HTML pages, for the meshcat browser tests."""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

__all__ = ["PageLoad", "find_chromium", "load_page", "require_chromium", "screenshot"]

_NAMES = ("chromium", "chromium-browser")


def find_chromium() -> str | None:
    """The Chromium executable on PATH, or None."""
    for name in _NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def require_chromium() -> str:
    """Chromium's path; skip the test without it, except on CI (``$CI`` set) where it fails."""
    path = find_chromium()
    if path is None:
        message = "headless chromium is needed for the browser tests (apt-get install chromium)"
        if os.environ.get("CI"):
            pytest.fail(f"CI is set but {message}")
        pytest.skip(message)
    return path


def screenshot(
    chromium: str,
    html: Path,
    png: Path,
    *,
    size: tuple[int, int] = (800, 600),
    budget_ms: int = 8000,
    timeout: float = 90.0,
) -> np.ndarray:
    """Render `html` with headless Chromium (CPU WebGL) and return the PNG as `(H, W, 3)` in [0, 1].

    Chromium runs in its own session (process group), which is killed when it returns or
    times out so that no helper process outlives the call.
    """
    from PIL import Image

    png = Path(png)
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="smc_pin_chromium_") as profile:
        args = [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--use-gl=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--no-first-run",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",  # the PNG is `size` pixels, whatever the display
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={budget_ms}",
            f"--user-data-dir={profile}",
            f"--screenshot={png}",
            Path(html).resolve().as_uri(),
        ]
        proc = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        try:
            output, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            output, _ = proc.communicate()
            log = output.decode("utf-8", "replace")[-2000:]
            pytest.fail(f"chromium did not finish within {timeout} s on {html}:\n{log}")
        finally:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
    if not png.is_file() or png.stat().st_size == 0:
        log = output.decode("utf-8", "replace")[-2000:]
        pytest.fail(f"chromium wrote no screenshot of {html} (exit {proc.returncode}):\n{log}")
    with Image.open(png) as image:
        return np.asarray(image.convert("RGB"), dtype=float) / 255.0


# ------------------------------------------------------------------------------------------
# loading a page through the DevTools protocol: its load time, console errors and requests

_LOCAL_SCHEMES = ("file:", "data:", "about:", "blob:")


@dataclass
class PageLoad:
    """What loading a page showed.

    Attributes:
        load_s: wall time from the navigation to the page's load event [s].
        errors: console errors, uncaught exceptions and error log entries, as text.
        requests: every URL the page asked for.
        png: a screenshot (viewport, or the whole page with `full_page`), or None.
    """

    load_s: float
    errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    png: bytes | None = None

    @property
    def network(self) -> list[str]:
        """The requests that would leave the machine (not file:, data:, about:, blob:)."""
        return [u for u in self.requests if not u.startswith(_LOCAL_SCHEMES)]


def _devtools_url(proc: subprocess.Popen[bytes], timeout: float) -> str:
    """Read chromium's stderr until it prints its DevTools websocket address."""
    assert proc.stderr is not None
    deadline = time.monotonic() + timeout
    seen = b""
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 0.2)
        if ready:
            line = proc.stderr.readline()
            seen += line
            if b"DevTools listening on " in line:
                return line.split(b"DevTools listening on ", 1)[1].strip().decode()
            if not line and proc.poll() is not None:
                break
    pytest.fail(f"chromium printed no DevTools address:\n{seen.decode('utf-8', 'replace')[-2000:]}")


async def _drive(
    ws_url: str,
    page_url: str,
    size: tuple[int, int],
    shot: bool,
    full_page: bool,
    timeout: float,
    selector: str | None = None,
) -> PageLoad:
    from tornado.websocket import websocket_connect

    conn = await websocket_connect(ws_url, max_message_size=1 << 28)
    events: list[dict] = []
    counter = 0

    async def receive(wait: float) -> dict | None:
        raw = await asyncio.wait_for(conn.read_message(), wait)
        if raw is None:
            raise ConnectionError("chromium closed the DevTools connection")
        return json.loads(raw)

    async def send(method: str, params: dict | None = None, session: str | None = None) -> dict:
        nonlocal counter
        counter += 1
        message: dict = {"id": counter, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        await conn.write_message(json.dumps(message))
        while True:
            reply = await receive(timeout)
            if reply.get("id") == counter:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            events.append(reply)

    try:
        target = await send("Target.createTarget", {"url": "about:blank"})
        attached = await send(
            "Target.attachToTarget", {"targetId": target["targetId"], "flatten": True}
        )
        session = attached["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            await send(f"{domain}.enable", session=session)
        metrics = {"width": size[0], "height": size[1], "deviceScaleFactor": 1, "mobile": False}
        await send("Emulation.setDeviceMetricsOverride", metrics, session)
        events.clear()
        start = time.perf_counter()
        await send("Page.navigate", {"url": page_url}, session)
        load_s = None
        deadline = start + timeout
        while load_s is None:
            if any(e.get("method") == "Page.loadEventFired" for e in events):
                load_s = time.perf_counter() - start
                break
            event = await receive(max(deadline - time.perf_counter(), 0.01))
            events.append(event)
        with contextlib.suppress(asyncio.TimeoutError):  # late console messages
            settle = time.perf_counter() + 0.5
            while time.perf_counter() < settle:
                events.append(await receive(max(settle - time.perf_counter(), 0.01)))
        png = None
        if shot:
            params: dict = {"format": "png"}
            if selector is not None:
                script = (
                    f"(function () {{ var r = document.querySelector({json.dumps(selector)})"
                    ".getBoundingClientRect(); return [r.left + scrollX, r.top + scrollY, "
                    "r.width, r.height]; })()"
                )
                reply = await send(
                    "Runtime.evaluate", {"expression": script, "returnByValue": True}, session
                )
                x, y, w, h = reply["result"]["value"]
                params["clip"] = {"x": x, "y": y, "width": w, "height": h, "scale": 1}
                params["captureBeyondViewport"] = True
            elif full_page:
                layout = await send("Page.getLayoutMetrics", session=session)
                height = int(layout["cssContentSize"]["height"])
                await send(
                    "Emulation.setDeviceMetricsOverride", {**metrics, "height": height}, session
                )
            import base64

            png = base64.b64decode((await send("Page.captureScreenshot", params, session))["data"])
    finally:
        conn.close()
    out = PageLoad(load_s, png=png)
    for e in events:
        method, p = e.get("method"), e.get("params", {})
        if method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.errors.append(
                " ".join(str(a.get("value", a.get("description"))) for a in p.get("args", []))
            )
        elif method == "Runtime.exceptionThrown":
            out.errors.append(str(p.get("exceptionDetails", {}).get("text")))
        elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            out.errors.append(str(p["entry"].get("text")))
        elif method == "Network.requestWillBeSent":
            out.requests.append(p["request"]["url"])
    return out


def load_page(
    chromium: str,
    html: Path,
    *,
    size: tuple[int, int] = (1200, 900),
    screenshot: bool = False,
    full_page: bool = False,
    timeout: float = 60.0,
    selector: str | None = None,
) -> PageLoad:
    """Load `html` in headless Chromium over the DevTools protocol and report what happened.

    Measures the time from the navigation to the load event (Chromium already started), and
    collects console errors, uncaught exceptions and every request the page makes. With
    `screenshot`, a picture of the viewport, of the whole page (`full_page`) or of the element
    `selector` names. Chromium runs in its own process group, killed on return.
    """
    with tempfile.TemporaryDirectory(prefix="smc_pin_chromium_") as profile:
        args = [
            chromium, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
            "--enable-unsafe-swiftshader", "--disable-background-networking", "--no-first-run",
            "--hide-scrollbars", "--force-device-scale-factor=1", "--remote-debugging-port=0",
            "--remote-allow-origins=*", f"--user-data-dir={profile}", "about:blank",
        ]  # fmt: skip
        proc = subprocess.Popen(
            args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
            start_new_session=True,
        )  # fmt: skip
        try:
            ws_url = _devtools_url(proc, timeout)
            url = Path(html).resolve().as_uri()
            return asyncio.run(
                asyncio.wait_for(
                    _drive(ws_url, url, size, screenshot, full_page, timeout, selector), timeout
                )
            )
        finally:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
