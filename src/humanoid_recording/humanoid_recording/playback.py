"""Replay timing (no ROS): the map between bag time and wall time, with a rate factor.

Bag time ``b`` is played at wall time ``w = w0 + (b - b0) / rate``; changing the rate
re-anchors at the present moment so playback neither jumps nor stalls.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class PlaybackClock:
    """Bag time (ns, the recorded log times) against a monotonic wall clock (s).

    :param bag_start_ns: the bag time played at ``wall_start``.
    :param rate: playback speed factor (> 0): 2 plays twice as fast.
    :param now: the wall clock, default ``time.monotonic``.
    """

    def __init__(self, bag_start_ns: int, rate: float = 1.0, wall_start: float | None = None,
                 now: Callable[[], float] = time.monotonic) -> None:
        if not rate > 0:
            raise ValueError(f'rate must be > 0, not {rate}')
        self._now = now
        self._lock = threading.Lock()
        self._wall0 = now() if wall_start is None else wall_start
        self._bag0 = int(bag_start_ns)
        self._rate = float(rate)

    @property
    def rate(self) -> float:
        """The playback speed factor."""
        return self._rate

    def wall_for(self, bag_ns: int) -> float:
        """The wall time (s) at which bag time ``bag_ns`` is due."""
        with self._lock:
            return self._wall0 + (bag_ns - self._bag0) * 1e-9 / self._rate

    def bag_at(self, wall: float | None = None) -> int:
        """The bag time (ns) being played at wall time ``wall`` (default: now)."""
        wall = self._now() if wall is None else wall
        with self._lock:
            return self._bag0 + int(round((wall - self._wall0) * self._rate * 1e9))

    def set_rate(self, rate: float) -> None:
        """Change the speed from now on (re-anchors at the present bag time)."""
        if not rate > 0:
            raise ValueError(f'rate must be > 0, not {rate}')
        now = self._now()
        bag_now = self.bag_at(now)
        with self._lock:
            self._wall0, self._bag0, self._rate = now, bag_now, float(rate)
