"""`MeshcatServer`: a meshcat server subprocess whose lifetime smc_pin owns.

meshcat 0.3.2 starts `python -m meshcat.servers.zmqserver` in a new session and leaves it
running when its parent exits or is sent SIGTERM, and its `Visualizer.close()` raises. This
class starts the server itself, bound to 127.0.0.1, and stops it

- on `stop()` / leaving the `with` block;
- at interpreter exit (`atexit`), including after an uncaught exception;
- on SIGINT (Ctrl-C) and SIGTERM: the handler stops every server, then defers to the previous
  handler (KeyboardInterrupt for SIGINT, exit code 128 + 15 for SIGTERM);
- on Linux, when the parent dies by any signal, SIGKILL included (`PR_SET_PDEATHSIG`). Linux
  sends that signal when the *thread* that forked the server exits, so it is armed only for
  servers started from the main thread; others rely on the exit and signal handlers.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import io
import os
import signal
import subprocess
import sys
import threading
import types
import weakref
from typing import Any

from smc_pin.errors import SmcPinError

__all__ = ["MeshcatServer", "running_servers", "stop_all_servers"]

_SERVERS: weakref.WeakSet[MeshcatServer] = weakref.WeakSet()
_HANDLERS_INSTALLED = False
_PREVIOUS: dict[int, Any] = {}


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Ask Linux to SIGKILL this child when its parent dies."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def running_servers() -> list[MeshcatServer]:
    """The servers started by this process and not yet stopped."""
    return [s for s in list(_SERVERS) if s.running]


def stop_all_servers() -> None:
    """Stop every server this process started."""
    for server in list(_SERVERS):
        server.stop()


def _on_signal(signum: int, frame: types.FrameType | None) -> None:
    stop_all_servers()
    previous = _PREVIOUS.get(signum)
    if callable(previous):
        previous(signum, frame)
    elif signum == signal.SIGINT:
        raise KeyboardInterrupt
    else:
        sys.exit(128 + signum)


def _install_handlers() -> None:
    global _HANDLERS_INSTALLED
    if _HANDLERS_INSTALLED:
        return
    atexit.register(stop_all_servers)
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous = signal.getsignal(signum)
            _PREVIOUS[signum] = (
                previous if previous not in (signal.SIG_DFL, signal.SIG_IGN) else None
            )
            if signum == signal.SIGINT and previous is signal.default_int_handler:
                _PREVIOUS[signum] = None
            signal.signal(signum, _on_signal)
    _HANDLERS_INSTALLED = True


class MeshcatServer:
    """A meshcat zmq/web server on 127.0.0.1, stopped with this process.

    Use as a context manager, or call `start()` and `stop()`.

    Attributes:
        zmq_url: where a `meshcat.Visualizer(zmq_url=...)` connects (after `start`).
        web_url: the page a browser opens (after `start`).
    """

    def __init__(self) -> None:
        self._proc: subprocess.Popen[bytes] | None = None
        self.zmq_url = ""
        self.web_url = ""

    @property
    def pid(self) -> int | None:
        """The server's process id while it runs."""
        return None if self._proc is None else self._proc.pid

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self._proc is not None and self._proc.poll() is None

    def start(self, timeout: float = 30.0) -> MeshcatServer:
        """Start the server and wait for its URLs.

        Raises:
            SmcPinError: if the server exits or prints no URL within `timeout` seconds.
        """
        if self.running:
            return self
        from meshcat.servers.zmqserver import match_web_url, match_zmq_url

        _install_handlers()
        args = [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"]
        self._proc = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_die_with_parent if self._may_die_with_parent() else None,
        )
        _SERVERS.add(self)
        lines: list[str] = []
        timer = threading.Timer(timeout, self.stop)
        timer.start()
        try:
            assert self._proc.stdout is not None
            for raw in self._proc.stdout:
                line = raw.decode("utf-8", "replace").strip()
                lines.append(line)
                if "zmq_url" in line:
                    self.zmq_url = match_zmq_url(line)
                elif "web_url" in line:
                    self.web_url = match_web_url(line)
                if self.zmq_url and self.web_url:
                    break
        finally:
            timer.cancel()
        if not (self.zmq_url and self.web_url):
            self.stop()
            raise SmcPinError("the meshcat server did not start: " + " | ".join(lines[-5:]))
        drain = threading.Thread(target=self._drain, daemon=True)  # never let the pipe fill
        drain.start()
        return self

    @staticmethod
    def _may_die_with_parent() -> bool:
        """PDEATHSIG fires when the forking thread exits: only arm it from the main thread."""
        on_linux = sys.platform.startswith("linux")
        return on_linux and threading.current_thread() is threading.main_thread()

    def _drain(self) -> None:
        proc = self._proc
        if proc is not None and proc.stdout is not None:
            with contextlib.suppress(ValueError, OSError):
                for _ in proc.stdout:
                    pass

    def stop(self) -> None:
        """Stop the server (its whole process group) and wait for it."""
        proc = self._proc
        if proc is None:
            return
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=10)
        if proc.stdout is not None:
            with contextlib.suppress(OSError):
                proc.stdout.close()
        self._proc = None

    def visualizer(self) -> Any:
        """A `meshcat.Visualizer` connected to this server (started if needed)."""
        import meshcat

        self.start()
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL
            return meshcat.Visualizer(zmq_url=self.zmq_url)

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.stop()
