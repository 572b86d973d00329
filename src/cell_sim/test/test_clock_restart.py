"""The clock's time file and watchdog (cell_sim.clock_restart)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cell_sim.clock_restart import KeptTime, TimeFile, TimeFileError


def test_a_new_clock_reads_the_last_time_and_holds_written_even_after_longer_ones(tmp_path: Path) -> None:
    path = tmp_path / 'sim' / 'clock.txt'
    kept = TimeFile(path)
    kept.write(KeptTime(123_456_789_012, {f'/cell/node{i}/wait#{i}': 10**12 + i for i in range(40)}, 9))
    kept.write(KeptTime(5, {'/cell/daq/streams': 7}, 1))  # one block: nothing of the longer one left behind
    assert TimeFile(path).read() == KeptTime(5, {'/cell/daq/streams': 7}, 1)
    kept.write(KeptTime(2**62, {}))
    assert TimeFile(path).read() == KeptTime(2**62, {}, 0)
    kept.close()
    assert path.stat().st_size == 4096


def test_holds_that_do_not_fit_are_left_out_the_latest_first(tmp_path: Path) -> None:
    holds = {f'/cell/a_node_with_a_long_name_{i:03d}/its_hold#{i}': 1_000_000_000 * (500 - i) for i in range(200)}
    kept = TimeFile(tmp_path / 'clock.txt')
    kept.write(KeptTime(1, holds, 3))
    read = TimeFile(tmp_path / 'clock.txt').read()
    assert read is not None and read.publishers == 3
    back = read.holds
    assert 0 < len(back) < len(holds)
    assert min(back.values()) == min(holds.values()) and max(back.values()) < max(holds.values())
    assert all(holds[holder] == until for holder, until in back.items())


def test_no_file_is_no_time_and_a_file_that_is_not_a_time_is_an_error(tmp_path: Path) -> None:
    assert TimeFile(tmp_path / 'none.txt').read() is None
    for text in ('', 'twelve\n', '-5\n', '12.5\n'):
        (tmp_path / 'bad.txt').write_text(text)
        with pytest.raises(TimeFileError, match='not a time'):
            TimeFile(tmp_path / 'bad.txt').read()
    for text in ('5\n[1, 2]\n', '5\n{"holds": {"a": "b"}}\n', '5\n{"holds": \n', '5\n{"publishers": "x"}\n'):
        (tmp_path / 'bad.txt').write_text(text)
        with pytest.raises(TimeFileError, match='holds'):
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
