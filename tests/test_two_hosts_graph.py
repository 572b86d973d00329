"""The cell over two hosts: two Linux network namespaces joined by a veth pair, DDS over UDP
between them. Host "hw" runs `cell run --config cell_hardware.yaml` (the simulated hardware, the
inspector, the feature extractor and the recorder); host "models" runs `cell launch
cell_models.yaml` (the gpr service and the orchestrator) with the run's node parameters, over UDP
only. The campaign completes with the holes of the same campaign on one host. (A lossy link is not
tested: this machine's kernel has no netem qdisc, nor iptables or nft to drop packets with.)
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from cell_bringup.ament import find_executable, resolve_path
from cell_bringup.process import FASTDDS_PROFILE_VARIABLE, child_environment
from cell_campaign.report import read_holes_csv

CAMPAIGN = ['--panels', '1', '--holes', '12', '--initial-dataset-size', '10', '--rtf', '30', '--no-raw-signals']
# What a hole's record says, beside the wall-clock things (none of these depend on the transport).
COMPARED = ('verdict', 'target1_mm', 'measured1_mm', 'inspected1', 'pred1_mm', 'target2_mm', 'measured2_mm',
            'inspected2', 'pred2_mm', 'true_depth2_mm')


def sh(*command: str) -> None:
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=30)


@pytest.fixture
def two_hosts() -> Iterator[tuple[str, str]]:
    """Namespaces ``hw`` (10.213.0.1) and ``models`` (10.213.0.2), a veth pair between them."""
    tag = str(os.getpid() % 100000)
    hw, models, a, b = f'cell_hw{tag}', f'cell_md{tag}', f'vcella{tag}', f'vcellb{tag}'
    try:
        sh('ip', 'netns', 'add', hw)
        sh('ip', 'netns', 'add', models)
        sh('ip', 'link', 'add', a, 'type', 'veth', 'peer', 'name', b)
        for end, ns, address in ((a, hw, '10.213.0.1/24'), (b, models, '10.213.0.2/24')):
            sh('ip', 'link', 'set', end, 'netns', ns)
            sh('ip', '-n', ns, 'addr', 'add', address, 'dev', end)
            sh('ip', '-n', ns, 'link', 'set', end, 'up')
            sh('ip', '-n', ns, 'link', 'set', 'lo', 'up')
            sh('ip', '-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', end)  # DDS discovery's multicast
        yield hw, models
    finally:
        for ns in (hw, models):  # anything of ours still running there ends with its namespace
            left = subprocess.run(['ip', 'netns', 'pids', ns], capture_output=True, text=True, check=False)
            for pid in left.stdout.split():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), signal.SIGKILL)
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True, check=False)


def profile(name: str) -> str:
    return str(resolve_path(f'package://cell_bringup/config/{name}', Path.cwd()))


def run_split(hw: str, models: str, run_dir: Path, extra_env: dict[str, str]) -> tuple[int, str, str]:
    """The campaign over the two hosts; (exit code of cell run, its output, the models host's output)."""
    cell = str(find_executable('cell_campaign', 'cell'))
    env_hw = child_environment({FASTDDS_PROFILE_VARIABLE: profile('fastdds_hosts.xml'),
                                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', **extra_env})
    env_models = child_environment({FASTDDS_PROFILE_VARIABLE: profile('fastdds_udp.xml'),
                                    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', **extra_env})
    run = subprocess.Popen(['ip', 'netns', 'exec', hw, cell, 'run', *CAMPAIGN, '--campaign-id', 'split',
                            '--config', 'package://cell_bringup/config/cell_hardware.yaml', '-o', str(run_dir)],
                           env=env_hw, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    parameters = run_dir / 'node_parameters.yaml'
    deadline = time.monotonic() + 60.0
    while not parameters.exists() and time.monotonic() < deadline and run.poll() is None:
        time.sleep(0.2)
    assert parameters.exists(), 'cell run wrote no node_parameters.yaml'
    launch = subprocess.Popen(['ip', 'netns', 'exec', models, cell, 'launch',
                               'package://cell_bringup/config/cell_models.yaml', '--params-file', str(parameters)],
                              env=env_models, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = run.communicate(timeout=600)
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate()
        launch.send_signal(signal.SIGINT)
        try:
            launch_out, _ = launch.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            launch.kill()
            launch_out, _ = launch.communicate()
    return run.returncode, out, launch_out


def rows_of(run_dir: Path) -> list[dict[str, object]]:
    return [{key: row[key] for key in ('panel', 'hole', *COMPARED)} for row in read_holes_csv(run_dir / 'holes.csv')]


def same(rows: list[dict[str, object]], reference: list[dict[str, object]]) -> bool:
    def key(row: dict[str, object]) -> tuple[str, ...]:
        return tuple('nan' if value != value else repr(value) for value in row.values())  # noqa: PLR0124 (NaN)
    return [key(r) for r in rows] == [key(r) for r in reference]


def test_a_campaign_over_two_hosts_is_the_campaign_on_one(ros_domain: int, tmp_path: Path,
                                                        two_hosts: tuple[str, str]) -> None:
    hw, models = two_hosts
    one = subprocess.run([str(find_executable('cell_campaign', 'cell')), 'run', *CAMPAIGN, '--campaign-id', 'split',
                          '-o', str(tmp_path / 'one_host')], env=child_environment(), capture_output=True, text=True,
                         timeout=600, check=False)
    assert one.returncode == 0, one.stdout[-3000:]
    code, out, launch_out = run_split(hw, models, tmp_path / 'two_hosts', {})
    assert code == 0, out[-3000:] + launch_out[-3000:]
    assert same(rows_of(tmp_path / 'two_hosts'), rows_of(tmp_path / 'one_host'))
    assert any((tmp_path / 'two_hosts' / 'gpr').glob('model1*'))  # the models host wrote the run's models

