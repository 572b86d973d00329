"""The clock's time file and watchdog (cell_sim.clock_restart)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cell_sim.clock_restart import TimeFile, TimeFileError


def test_a_new_clock_reads_the_last_time_written_even_after_a_longer_one(tmp_path: Path) -> None:
    path = tmp_path / 'sim' / 'clock.txt'
    kept = TimeFile(path)
    kept.write(123_456_789_012)
    kept.write(5)  # fixed width: no digits of the longer time are left behind
    assert TimeFile(path).read() == 5
    kept.write(2**62)
    assert TimeFile(path).read() == 2**62
    kept.close()
    assert path.read_text() == f'{2**62:020d}\n'


def test_no_file_is_no_time_and_a_file_that_is_not_a_time_is_an_error(tmp_path: Path) -> None:
    assert TimeFile(tmp_path / 'none.txt').read() is None
    for text in ('', 'twelve\n', '-5\n', '12.5\n'):
        (tmp_path / 'bad.txt').write_text(text)
        with pytest.raises(TimeFileError, match='not a time'):
            TimeFile(tmp_path / 'bad.txt').read()
    (tmp_path / 'dir.txt').mkdir()
    with pytest.raises(TimeFileError, match='unreadable'):
        TimeFile(tmp_path / 'dir.txt').read()


def _run(body: str) -> subprocess.CompletedProcess[str]:
    code = 'import time\nfrom cell_sim.clock_restart import Watchdog\n' + textwrap.dedent(body)
    return subprocess.run([sys.executable, '-c', code], check=False, capture_output=True, text=True, timeout=30)


def test_a_watchdog_not_fed_ends_the_process_with_its_tracebacks() -> None:
    result = _run('''
        watchdog = Watchdog(0.5)
        watchdog.feed()
        def stuck_in_a_publish():
            time.sleep(5)
        stuck_in_a_publish()
        print('not ended')
    ''')
    assert result.returncode == 1
    assert 'not ended' not in result.stdout
    assert 'Timeout' in result.stderr and 'stuck_in_a_publish' in result.stderr


def test_a_watchdog_fed_or_stopped_lets_the_process_live() -> None:
    result = _run('''
        watchdog = Watchdog(0.5)
        for _ in range(30):   # 1.5 s, three timeouts, fed every 50 ms
            watchdog.feed()
            time.sleep(0.05)
        watchdog.stop()
        time.sleep(1.0)
        print('lived')
    ''')
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'lived'
