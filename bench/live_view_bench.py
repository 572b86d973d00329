"""Live-view benchmark: what the live_view node costs, watched and unwatched. Prints its figures; the last
line is one JSON object.

Two phases, each one panel (``--holes`` holes) of ``cell run --live`` at ``--rtf`` (default max, where
/clock and the robots' poses come fastest): without a client, and with a Foxglove WebSocket client
(cell_view.ws_client) subscribed to everything the view serves (every topic of the graph, the camera
images included, and the derived channels) from start to end. Per phase: the live_view process's CPU
seconds (summary.json's ``node_cpu_s``, from /proc) over the campaign's wall time, as a share of one
core, beside the campaign's wall time; with a client, the messages and MB it received.
The target (issue #17): under 5 % of a core when no client is connected.

Run: tools/in_workspace.sh python bench/live_view_bench.py [--holes 44] [--rtf max]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from cell_bringup.ament import find_executable
from cell_bringup.process import child_environment
from cell_bringup.testing import free_port, reserve_domain_id
from cell_view.ws_client import ClientError, FoxgloveClient

TARGET_IDLE_CORE_PCT = 5.0


def watch_everything(url: str, stop: threading.Event, counts: dict[str, float]) -> None:
    """Connect as soon as the view serves, subscribe to every channel (new ones too) until ``stop``."""
    deadline = time.monotonic() + 120.0
    while not stop.is_set():
        try:
            client = FoxgloveClient(url, open_timeout_s=2.0)
            break
        except OSError:
            if time.monotonic() > deadline:
                return
            time.sleep(0.5)
    else:
        return
    subscribed: set[str] = set()
    with client:
        try:
            while not stop.is_set():
                new = sorted({c.topic for c in client.channels.values()} - subscribed)
                if new:
                    client.subscribe(new)
                    subscribed.update(new)
                try:
                    received = client.next_message(timeout_s=0.5)
                except ClientError as error:
                    if 'closed' in str(error):
                        return
                    continue
                counts['messages'] += 1
                counts['mb'] += len(received.payload) / 1e6
        except ClientError:
            return


def run_phase(work: Path, name: str, args: argparse.Namespace, watched: bool) -> dict[str, Any]:
    port = free_port()
    run_dir = work / name
    command = [str(find_executable('cell_campaign', 'cell')), 'run', '--panels', '1', '--holes', str(args.holes),
               '--rtf', args.rtf, '--campaign-id', name, '-o', str(run_dir), '--live', f'127.0.0.1:{port}']
    stop = threading.Event()
    counts = {'messages': 0.0, 'mb': 0.0}
    watcher = threading.Thread(target=watch_everything, args=(f'ws://127.0.0.1:{port}', stop, counts), daemon=True)
    if watched:
        watcher.start()
    done = subprocess.run(command, env=child_environment(), capture_output=True, text=True,  # noqa: S603
                          timeout=3600, check=False)
    stop.set()
    if watched:
        watcher.join(timeout=10.0)
    if done.returncode != 0:
        raise SystemExit(f'{name}: cell run failed ({done.returncode}):\n{done.stdout[-3000:]}{done.stderr[-3000:]}')
    summary = json.loads((run_dir / 'summary.json').read_text())
    wall = float(summary['wall_time_s'])
    cpu = float(summary['node_cpu_s'].get('live_view', float('nan')))
    return {'wall_s': wall, 'live_view_cpu_s': cpu, 'live_view_core_pct': 100.0 * cpu / wall,
            'client_messages': int(counts['messages']), 'client_mb': counts['mb']}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--holes', type=int, default=44)
    parser.add_argument('--rtf', default='max')
    args = parser.parse_args()
    figures: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix='live-view-bench-') as directory, reserve_domain_id():
        for name, watched in (('unwatched', False), ('watched', True)):
            phase = run_phase(Path(directory), name, args, watched)
            figures.update({f'{name}_{key}': value for key, value in phase.items()})
            print(f'{name:>9}: live_view {phase["live_view_cpu_s"]:.1f} CPU s over {phase["wall_s"]:.0f} s wall = '
                  f'{phase["live_view_core_pct"]:.1f} % of a core'
                  + (f'; the client received {phase["client_messages"]} messages, {phase["client_mb"]:.0f} MB'
                     if watched else ''), flush=True)
    figures['target_idle_core_pct'] = TARGET_IDLE_CORE_PCT
    figures['idle_target_met'] = figures['unwatched_live_view_core_pct'] < TARGET_IDLE_CORE_PCT
    print(f'unwatched live view under {TARGET_IDLE_CORE_PCT:g} % of a core: '
          f'{"yes" if figures["idle_target_met"] else "no"}')
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
