"""What lets sim_clock die and be started again without sending the graph's time back (pure, no rclpy).

- :class:`TimeFile`: the clock writes each simulated time to a file *before* it publishes it, so a new
  clock started on the same file goes on from the last time any node can have seen (or one step
  later: never earlier). A SIGKILL cannot tear the write: it is one ``pwrite`` of a fixed-width line.
- :class:`Watchdog`: a clock that hangs (its ticks stop: seen once, a Fast DDS publish stuck after a
  peer was killed mid-transfer, the process deaf to SIGINT and SIGTERM) stops the whole cell's
  time, and a launcher only restarts a node that exits. The watchdog is faulthandler's: a C thread
  that needs no GIL, which prints every thread's traceback and ends the process with exit code 1
  when it is not fed within its timeout, so the launcher starts a new clock.

>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / 'sim' / 'clock.txt'
>>> TimeFile(path).read() is None
True
>>> kept = TimeFile(path)
>>> kept.write(12_500_000_000); kept.write(13_000_000_001); kept.close()
>>> TimeFile(path).read()
13000000001
"""

from __future__ import annotations

import faulthandler
import os
import time
from pathlib import Path

# The longest time in ns a 20-digit field holds is far beyond any campaign (3000 years).
_WIDTH = 20


class TimeFileError(ValueError):
    """The time file exists but does not hold a time."""


class TimeFile:
    """The clock's last simulated time in ns, one fixed-width decimal line, rewritten in place."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd: int | None = None

    def read(self) -> int | None:
        """The time kept, or None if there is no file yet; :class:`TimeFileError` if it is not one."""
        try:
            text = self.path.read_text(encoding='ascii')
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError) as error:
            raise TimeFileError(f'{self.path}: unreadable ({error})') from error
        if not text.strip().isdigit():
            raise TimeFileError(f'{self.path}: {text[:40]!r} is not a time in ns')
        return int(text)

    def write(self, time_ns: int) -> None:
        if self._fd is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        os.pwrite(self._fd, f'{time_ns:0{_WIDTH}d}\n'.encode('ascii'), 0)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class Watchdog:
    """Ends the process (exit code 1, every thread's traceback on stderr) unless fed within ``timeout_s``.

    Feeding re-arms faulthandler's timer, which starts a thread, so a feed within
    ``timeout_s / 10`` of the last one is skipped: the timeout then runs from that last feed,
    at most a tenth short.
    """

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._fed_at = -float('inf')

    def feed(self) -> None:
        now = time.monotonic()
        if now - self._fed_at >= self.timeout_s / 10.0:
            faulthandler.dump_traceback_later(self.timeout_s, exit=True)
            self._fed_at = now

    def stop(self) -> None:
        faulthandler.cancel_dump_traceback_later()
        self._fed_at = -float('inf')
