"""What lets sim_clock die and be started again without sending the graph's time back (pure, no rclpy).

- :class:`TimeFile`: the clock writes each simulated time, the holds standing then and how many
  holders' publishers it had matched, to a file *before* it publishes the time, so a new clock
  started on the same file goes on from the last time any node can have seen (or one step later:
  never earlier), keeps the holds that stood and knows how many holders to wait for. A SIGKILL
  cannot tear the write: it is one ``pwrite`` of a fixed-size block (a page).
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
>>> kept.write(KeptTime(12_500_000_000, {'/cell/daq/streams': 12_600_000_000}, publishers=6))
>>> kept.write(KeptTime(13_000_000_001, {}, publishers=5)); kept.close()
>>> TimeFile(path).read()
KeptTime(time_ns=13000000001, holds={}, publishers=5)
"""

from __future__ import annotations

import faulthandler
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

# The longest time in ns a 20-digit field holds is far beyond any campaign (3000 years).
_WIDTH = 20
# One page: the time's line, then the holds as JSON, padded with blanks.
_BLOCK = 4096


class TimeFileError(ValueError):
    """The time file exists but does not hold a time."""


@dataclass(frozen=True)
class KeptTime:
    """What a clock keeps: its time, its standing holds (holder -> ns) and the holders' publishers it had."""

    time_ns: int
    holds: dict[str, int]
    publishers: int = 0


class TimeFile:
    """A clock's :class:`KeptTime`, rewritten in place.

    The holds that do not fit in the block are left out, the latest first (the earliest matter most).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd: int | None = None

    def read(self) -> KeptTime | None:
        """What was kept, or None if there is no file yet; :class:`TimeFileError` if it is not that."""
        try:
            text = self.path.read_text(encoding='utf-8')
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError) as error:
            raise TimeFileError(f'{self.path}: unreadable ({error})') from error
        first, _, rest = text.partition('\n')
        if not first.strip().isdigit():
            raise TimeFileError(f'{self.path}: {first[:40]!r} is not a time in ns')
        try:
            kept = json.loads(rest) if rest.strip() else {}
            holds = kept.get('holds', {})
            return KeptTime(int(first), {str(holder): int(until) for holder, until in holds.items()},
                            int(kept.get('publishers', 0)))
        except (ValueError, TypeError, AttributeError) as error:
            raise TimeFileError(f'{self.path}: not holds and a count of publishers ({error})') from error

    def write(self, kept: KeptTime) -> None:
        if self._fd is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        holds = dict(sorted(kept.holds.items(), key=lambda item: item[1]))
        while True:
            body = json.dumps({'publishers': kept.publishers, 'holds': holds})
            data = f'{kept.time_ns:0{_WIDTH}d}\n{body}\n'.encode()
            if len(data) <= _BLOCK:
                break
            holds.pop(next(reversed(holds)))
        os.pwrite(self._fd, data.ljust(_BLOCK, b' '), 0)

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
