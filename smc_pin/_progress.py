"""Progress bars without a thread of their own (tqdm's monitor) and a way to stop that thread.

tqdm starts a monitor thread (`TMonitor`) in every new bar, a disabled one included, and a
disabled bar never stops it. `progress_bar` builds bars that start none; `stop_monitor`
ends one that another bar started, before a loop that must not be woken (the robot loop).
"""

from __future__ import annotations

from typing import Any

from tqdm import tqdm

__all__ = ["progress_bar", "stop_monitor"]


class _Bar(tqdm):  # type: ignore[misc]
    monitor_interval = 0  # no monitor thread


def progress_bar(**kwargs: Any) -> Any:
    """A tqdm bar (`tqdm(**kwargs)`) that starts no monitor thread."""
    return _Bar(**kwargs)


def stop_monitor() -> bool:
    """Stop tqdm's monitor thread if one runs (the next plain tqdm bar starts it again).

    Returns:
        True when a monitor was running.
    """
    monitor = getattr(tqdm, "monitor", None)
    if monitor is None:
        return False
    with tqdm.get_lock():
        monitor.exit()
        tqdm.monitor = None
    return True
