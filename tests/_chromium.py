"""Headless Chromium screenshots of local HTML pages, for the meshcat browser tests."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

__all__ = ["find_chromium", "require_chromium", "screenshot"]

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
