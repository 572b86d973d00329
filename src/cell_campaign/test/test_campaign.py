"""The campaign's pure parts: the graph it launches, its options, and holes.csv from the bag's records."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from cell_bringup.errors import CellError, ConfigError, NodeNotReadyError, RequiredNodeExitedError
from cell_campaign import report
from cell_campaign.campaign import (
    RTF_MAX,
    CampaignOptions,
    CpuMeter,
    campaign_config,
    hole_rows,
    node_parameters,
    rtf_text,
    run_campaign,
)
from cell_common.errors import EXIT_NODE_FAILED, EXIT_NOT_READY, EXIT_USAGE

REPO = Path(__file__).resolve().parents[3]


def parameters_of(spec: object) -> dict[str, object]:
    merged: dict[str, object] = {}
    for entry in spec.parameters:  # type: ignore[attr-defined]
        if isinstance(entry, dict):
            merged |= entry
    return merged


def test_the_campaign_graph_records_every_topic_first_and_passes_the_options(tmp_path: Path) -> None:
    options = CampaignOptions(panels=2, first_panel=3, seed=5, theta1_mm=0.05, real_time_factor=25.0)
    config = campaign_config(options, tmp_path)
    names = [spec.executable for spec in config.nodes]
    assert names[0] == 'bag_record' and 'orchestrator' in names and len(names) == 11
    recorder = config.nodes[0]
    assert recorder.required and recorder.respawn and recorder.name == 'recorder'
    # Each start of it (a respawn after a crash, a resumed run) records into a bag of its own.
    assert recorder.arguments[:5] == ('-a', '--include-hidden-topics', '-o', str(tmp_path / 'bag'), '--next-free-name')
    assert recorder.arguments[recorder.arguments.index('-x') + 1] == r'.*/_action/feedback|/clock_holds'
    by_name = {spec.executable: parameters_of(spec) for spec in config.nodes}
    assert by_name['sim_clock']['real_time_factor'] == 25.0
    wanted = {'theta1_mm': 0.05, 'seed': 5, 'first_panel': 3, 'last_panel': 4,
              'journal_path': str(tmp_path / 'journal.jsonl')}
    assert by_name['orchestrator'].items() >= wanted.items()
    assert by_name['gpr']['data_dir'] == str(tmp_path / 'gpr')
    assert by_name['camera']['seed'] == 5 and by_name['daq']['seed'] == 5
    assert by_name['master_robot']['state_rate_hz'] == pytest.approx(0.8)  # about 20 per wall second


def test_a_small_bag_leaves_images_and_raw_signals_out(tmp_path: Path) -> None:
    config = campaign_config(CampaignOptions(bag_images=False, bag_raw_signals=False), tmp_path)
    arguments = config.nodes[0].arguments
    pattern = arguments[arguments.index('-x') + 1]
    assert pattern == r'.*/_action/feedback|/clock_holds|.*/camera/image|.*/daq/.*'
    assert re.fullmatch(pattern, '/cell/daq/accel_z') and re.fullmatch(pattern, '/cell/camera/image')
    assert not re.fullmatch(pattern, '/cell/camera/camera_info')


@pytest.mark.parametrize(('changes', 'named'), [
    ({'panels': 0}, '--panels'), ({'real_time_factor': 0.05}, '--rtf'), ({'initial_dataset_size': 1}, '--initial'),
    ({'initial_dataset_size': 9}, 'min_fit_samples'),
    ({'theta2_mm': -1.0}, '--theta'), ({'seed': -3}, '--seed'), ({'campaign_id': 'a b'}, '--campaign-id'),
    ({'scenario_file': '/nowhere.yaml'}, '--scenario'), ({'scenario_file': '/'}, 'is not a file'),
    ({'first_panel': 7, 'panels': 2}, 'ends at panel 8; the scenario has 7 panels'),
])
def test_bad_options_are_named(changes: dict[str, object], named: str) -> None:
    with pytest.raises(ConfigError, match=named):
        CampaignOptions(**changes).check()  # type: ignore[arg-type]


def test_holes_and_panels_are_those_of_the_scenario(tmp_path: Path) -> None:
    scenario = tmp_path / 'small.yaml'
    scenario.write_text('layout: {panels: 2, rows: 2, columns: 3}\n')
    with pytest.raises(ConfigError, match=re.escape('have 6 holes (2 rows x 3 columns); give --holes 6 or fewer')):
        CampaignOptions(scenario_file=str(scenario), panels=2).check()
    with pytest.raises(ConfigError, match='the scenario has 2 panels'):
        CampaignOptions(scenario_file=str(scenario), holes_per_panel=6).check()
    CampaignOptions(scenario_file=str(scenario), panels=2, holes_per_panel=6).check()


def test_a_bad_graph_config_leaves_no_run_folder(tmp_path: Path) -> None:
    from cell_campaign.campaign import _prepare  # noqa: PLC0415

    with pytest.raises(ConfigError):
        _prepare(CampaignOptions(config=str(tmp_path / 'nope.yaml'), output=str(tmp_path / 'run')))
    assert not (tmp_path / 'run').exists()


def cut(n: int, **changes: object) -> SimpleNamespace:
    values: dict[str, object] = dict(
        cut=n, target_mm=2.0 + n, nominal_mm=2.0, record_id=f'r{n}', features_valid=True, predicted=False,
        predicted_depth_mm=math.nan, predicted_std_f_mm=math.nan, predicted_std_y_mm=math.nan,
        threshold_mm=0.06, dataset_size=3, inspected=True, inspection_valid=True, measured_depth_mm=2.1 + n,
        added_to_dataset=True, evaluated=True, evaluation_depth_mm=2.1 + n, error_mm=0.1, error_estimated=False)
    values.update(changes)
    return SimpleNamespace(**values)


def test_holes_csv_rows_join_the_records_with_the_truth(tmp_path: Path) -> None:
    records = [
        SimpleNamespace(panel=1, hole=1, x_mm=0.0, y_mm=0.0, perturbation_mm=0.1, third_cut=False,
                        final_error_mm=0.01, final_error_estimated=False, verdict=0, verdict_detail='E2',
                        cuts=[cut(1, record_id='h1c1'), cut(2, record_id='h1c2', predicted=True, inspected=False,
                                                            predicted_depth_mm=2.75, measured_depth_mm=math.nan,
                                                            evaluated=False)]),
        SimpleNamespace(panel=1, hole=2, x_mm=25.0, y_mm=0.0, perturbation_mm=-0.2, third_cut=False,
                        final_error_mm=math.nan, final_error_estimated=False, verdict=3, verdict_detail='blurred',
                        cuts=[cut(1, record_id='h2c1', inspection_valid=False)]),
        # Its cut 1 never reached the drive (the orchestrator died first): the drive counts cut 2 as
        # the hole's first, and the truth is found by the record id.
        SimpleNamespace(panel=1, hole=3, x_mm=50.0, y_mm=0.0, perturbation_mm=0.0, third_cut=False,
                        final_error_mm=0.0, final_error_estimated=False, verdict=0, verdict_detail='E2',
                        cuts=[cut(1, record_id='h3c1'), cut(2, record_id='h3c2')]),
    ]
    truths = [SimpleNamespace(record_id='h1c1', panel=1, hole=1, cut=1, depth_mm=2.15, aborted=False),
              SimpleNamespace(record_id='h1c2', panel=1, hole=1, cut=2, depth_mm=2.74, aborted=False),
              SimpleNamespace(record_id='h2c1', panel=1, hole=2, cut=1, depth_mm=1.8, aborted=False),
              SimpleNamespace(record_id='h3c2', panel=1, hole=3, cut=1, depth_mm=2.70, aborted=False)]
    rows = hole_rows(records, truths)
    assert set().union(*rows) <= set(report.HOLE_COLUMNS)
    assert rows[0]['true_depth1_mm'] == 2.15 and rows[0]['true_depth2_mm'] == 2.74
    assert math.isnan(rows[0]['true_depth3_mm'])
    assert rows[0]['pred2_mm'] == 2.75 and math.isnan(rows[0]['evaluation2_mm'])  # not evaluated
    assert rows[1]['verdict'] == 'manual_inspection' and math.isnan(rows[1]['true_depth2_mm'])
    assert math.isnan(rows[2]['true_depth1_mm']) and rows[2]['true_depth2_mm'] == 2.70
    report.write_holes_csv(tmp_path / 'holes.csv', rows)
    again = report.read_holes_csv(tmp_path / 'holes.csv')
    assert again[0]['true_depth2_mm'] == 2.74 and again[1]['verdict'] == 'manual_inspection'


def test_rtf_takes_a_number_or_max(tmp_path: Path) -> None:
    from cell_campaign.cli import parser  # noqa: PLC0415

    def rtf(text: str) -> float:
        return parser().parse_args(['run', '--rtf', text]).rtf

    assert rtf('max') == RTF_MAX == rtf('MAX') and rtf('25') == 25.0
    for bad in ('0', 'fast'):
        with pytest.raises(SystemExit):
            rtf(bad)
    options = CampaignOptions(real_time_factor=RTF_MAX)
    options.check()
    clock = node_parameters(options, tmp_path)['sim_clock']
    assert clock['real_time_factor'] == 0.0 and clock['publish_rate_hz'] == 10.0 and clock['max_step_s'] == 5.0
    assert 'publish_rate_hz' not in node_parameters(CampaignOptions(real_time_factor=40.0), tmp_path)['sim_clock']
    assert rtf_text(RTF_MAX) == 'max' and rtf_text(40.0) == '40'


def test_live_adds_the_live_view_node_where_asked(tmp_path: Path) -> None:
    from cell_campaign.cli import LIVE_DEFAULT, parser  # noqa: PLC0415

    assert parser().parse_args(['run', '--live']).live == LIVE_DEFAULT == '127.0.0.1:8765'
    assert parser().parse_args(['run']).live == ''
    plain = campaign_config(CampaignOptions(), tmp_path)
    assert 'live_view' not in {spec.name for spec in plain.nodes}
    config = campaign_config(CampaignOptions(live='192.168.7.5:9001', scenario_file=''), tmp_path)
    live = next(spec for spec in config.nodes if spec.name == 'live_view')
    assert (live.package, live.executable, live.namespace) == ('cell_view', 'live_view', '/cell')
    merged: dict[str, object] = {}
    for entry in live.parameters:
        merged.update(entry if isinstance(entry, dict) else {})
    assert merged['host'] == '192.168.7.5' and merged['port'] == 9001 and merged['use_sim_time'] is False
    assert merged['scenario_file'] == ''
    for bad in ('host:', 'host:port', '127.0.0.1:70000'):
        with pytest.raises(ConfigError, match='--live'):
            CampaignOptions(live=bad).check()


def test_live_on_a_port_in_use_is_refused_before_the_graph_starts() -> None:
    import socket  # noqa: PLC0415

    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ConfigError, match='cannot serve there'):
            CampaignOptions(live=f'127.0.0.1:{port}').check()
    CampaignOptions(live=f'127.0.0.1:{port}').check()  # free again


def test_the_cpu_of_a_node_counts_its_children() -> None:
    """The gpr's fit workers are its children: their CPU is the gpr's."""
    busy = ('import time\nend = time.process_time() + 0.6\nwhile time.process_time() < end: pass\n'
            'print(1, flush=True)\ninput()')
    child = subprocess.Popen([sys.executable, '-c', busy], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline() == '1\n'
        meter = CpuMeter()
        meter.sample(SimpleNamespace(processes=[SimpleNamespace(pid=os.getpid(), name='/cell/test')]))
        assert (meter.per_node()['test'] - os.times().user - os.times().system) >= 0.5
    finally:
        child.kill()
        child.wait(10)


def test_a_bag_no_recorder_closed_is_recovered_and_one_that_cannot_be_is_set_aside(tmp_path: Path) -> None:
    from cell_bag.writer import BagWriter  # noqa: PLC0415
    from cell_campaign.campaign import mend_bags, run_bags  # noqa: PLC0415
    BagWriter(tmp_path / 'bag').close()  # closed: kept as it is
    # A recorder killed mid-run: no metadata.yaml, the data file cut short.
    recorded = REPO / 'bags' / 'campaign_seed0_paper' / 'campaign_seed0_paper_0.mcap'
    (tmp_path / 'bag_2').mkdir()
    (tmp_path / 'bag_2' / 'bag_2_0.mcap').write_bytes(recorded.read_bytes()[:1_500_000])
    (tmp_path / 'bag_3').mkdir()  # killed before it wrote anything
    open_bag = BagWriter(tmp_path / 'bag_4')  # killed before its first chunk
    open_bag._stream.flush()  # its header on disk, as a killed recorder leaves it
    lines: list[str] = []
    bags = mend_bags(tmp_path, lines.append)
    assert [bag.name for bag in bags] == ['bag', 'bag_2'] == [bag.name for bag in run_bags(tmp_path)]
    assert (tmp_path / 'bag_2' / 'metadata.yaml').exists() and (tmp_path / 'bag_3.unusable').is_dir()
    assert any('bag_2 was not closed: recovering it' in line for line in lines)
    assert any('bag_3 holds no data file: left out (moved to bag_3.unusable)' in line for line in lines), lines
    assert (tmp_path / 'bag_4.unusable' / 'bag_4_0.mcap').is_file()  # as it was
    assert any('bag_4 cannot be recovered' in line and 'moved to bag_4.unusable' in line for line in lines), lines


def test_step_times_count_each_orchestrator_once_across_bags(tmp_path: Path) -> None:
    """Running totals: one orchestrator over two bags (a recorder restarted) counts once; a restarted
    orchestrator's totals (they fall back) add to the earlier one's."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: PLC0415
    from rclpy.serialization import serialize_message  # noqa: PLC0415

    from cell_bag.layout import TopicInfo  # noqa: PLC0415
    from cell_bag.writer import BagWriter  # noqa: PLC0415
    from cell_campaign.run_records import read_step_times  # noqa: PLC0415

    def reading(cuts: int, seconds: float) -> bytes:
        status = DiagnosticStatus(name='/cell/orchestrator', values=[KeyValue(key='step cut',
                                                                              value=f'{cuts} {seconds}')])
        return serialize_message(DiagnosticArray(status=[status]))

    bags = {'bag': [(2, 0.2), (5, 0.5)], 'bag_2': [(7, 0.7), (1, 0.1), (3, 0.3)]}  # a restart in bag_2
    for name, readings in bags.items():
        writer = BagWriter(tmp_path / name)
        writer.add_topic(TopicInfo('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'))
        for i, (cuts, seconds) in enumerate(readings):
            writer.write('/diagnostics', reading(cuts, seconds), log_time_ns=i + 1)
        writer.close()
    calls, seconds = read_step_times([tmp_path / 'bag', tmp_path / 'bag_2'])['cut']
    assert calls == 7 + 3 and seconds == pytest.approx(0.7 + 0.3)


@pytest.mark.parametrize(('error', 'code'), [
    (ConfigError('a cell is already running in ROS domain 0'), EXIT_USAGE),
    (NodeNotReadyError('nodes not in the graph within 60 s: /cell/gpr'), EXIT_NOT_READY),
    (RequiredNodeExitedError('/cell/orchestrator exited'), EXIT_NODE_FAILED)])
def test_a_run_that_fails_before_its_campaign_exits_with_the_code_of_its_error(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: Exception, code: int) -> None:
    from cell_bringup import graph  # noqa: PLC0415
    from cell_campaign import campaign  # noqa: PLC0415

    def failing_drive(*args: object, **kwargs: object) -> None:
        raise error

    monkeypatch.setattr(campaign, '_drive', failing_drive)
    monkeypatch.setattr(graph, 'GraphProbe', lambda **kwargs: SimpleNamespace(close=lambda: None))
    lines: list[str] = []
    options = CampaignOptions(panels=1, holes_per_panel=1, output=str(tmp_path / 'run'))
    assert campaign.run_campaign(options, out=lines.append) == code
    assert any(str(error) in line for line in lines), lines


class _QuietGraph:
    """What ``_drive`` sees of a launcher and a probe: every node up, an orchestrator that starts the
    campaign and answers the abort with ``abort_success``, and never reports a final state."""

    def __init__(self, abort_success: bool) -> None:
        self.processes: list[object] = []
        self.restarts: list[object] = []
        self.abort_success = abort_success
        self.calls: list[str] = []
        self.node = self

    def start(self) -> None: ...

    def wait_ready(self, probe: object, stop: object) -> None: ...

    def poll(self) -> None: ...

    def node_names(self) -> list[str]:
        return []

    def create_subscription(self, *args: object) -> None: ...

    def wait_until(self, condition: object, timeout_s: float, message: str) -> None: ...

    def call(self, kind: object, service: str, request: object, timeout_s: float) -> SimpleNamespace:
        self.calls.append(service.rsplit('/', 1)[-1])
        if service.endswith('/abort'):
            return SimpleNamespace(success=self.abort_success, message='no campaign is running')
        return SimpleNamespace(success=True, message='started')


@pytest.mark.parametrize('abort_success', [True, False])
def test_an_abort_that_never_ends_the_campaign_ends_the_wait(
        monkeypatch: pytest.MonkeyPatch, abort_success: bool) -> None:
    # An orchestrator restarted during the abort, or whose procedure died, reports no final state.
    import io  # noqa: PLC0415
    import threading  # noqa: PLC0415
    import time  # noqa: PLC0415

    from cell_campaign import campaign  # noqa: PLC0415
    monkeypatch.setattr(campaign, 'DISCOVERY_S', 0.0)
    monkeypatch.setattr(campaign, 'ABORT_WAIT_S', 1.0)
    monkeypatch.setattr(campaign, 'ABORT_REFUSED_WAIT_S', 0.5)
    graph, stop, lines = _QuietGraph(abort_success), threading.Event(), []
    stop.set()  # Ctrl-C at once
    began, raised = time.monotonic(), []

    def drive() -> None:
        try:
            campaign._drive(CampaignOptions(), 'c1', '/cell', launcher=graph, probe=graph,  # type: ignore[arg-type]
                            progress=campaign._Progress(io.StringIO()), stop=stop, out=lines.append)
        except campaign.CampaignNotEndedError as error:
            raised.append(error)

    driver = threading.Thread(target=drive, daemon=True)  # a wait that never ends must not hang the tests
    driver.start()
    driver.join(10.0)
    assert not driver.is_alive(), 'cell run still waits for the aborted campaign'
    assert len(raised) == 1 and 'did not end campaign c1 within' in str(raised[0])
    assert graph.calls == ['start', 'abort']
    assert raised[0].exit_code == EXIT_NODE_FAILED
    assert time.monotonic() - began < 5.0
    assert any('no campaign is running' in line for line in lines) != abort_success


def stopped_run(tmp_path: Path, **recorded: object) -> Path:
    """A run folder as a stopped `cell run` leaves it: its options, an unfinished journal, a report."""
    run_dir = tmp_path / 'run'
    run_dir.mkdir()
    options = {**dataclasses.asdict(CampaignOptions(panels=1, holes_per_panel=2)), 'started_at': 1.0, **recorded}
    (run_dir / 'options.json').write_text(json.dumps(options))
    (run_dir / 'journal.jsonl').write_text(json.dumps({'event': 'campaign', 'holes': [[1, 1], [1, 2]]}) + '\n')
    for name in ('holes.csv', 'summary.json', 'report.html', 'fig6_depths.png'):
        (run_dir / name).write_text('the report so far')
    (run_dir / 'bag').mkdir()  # a recorder's bag left open: a resume mends it (or sets it aside)
    (run_dir / 'bag' / 'bag_0.mcap').write_bytes(b'not an MCAP file')
    return run_dir


@pytest.mark.parametrize(('recorded', 'said'), [
    ({}, r'run\.json: cannot read run parameters'),  # (no run.json)
    ({'panels': 'seven'}, r"options\.json: panels is 'seven', expected int"),
    ({'timeout_s': math.nan}, r'options\.json: --timeout must be finite and > 0 s, got nan'),
    ({'holes_per_panel': 0}, r'options\.json: --holes must be in'),
    ({'config': 'package://no_such_package/cell.yaml'}, 'no_such_package'),
])
def test_a_refused_resume_leaves_the_run_folder_as_it_was(tmp_path: Path, recorded: dict[str, object],
                                                          said: str) -> None:
    run_dir = stopped_run(tmp_path, **recorded)
    if recorded:
        report.write_run_json(run_dir / 'run.json', report.ReportParameters())
    before = sorted(p.name for p in run_dir.iterdir())
    with pytest.raises(CellError, match=said):
        run_campaign(CampaignOptions(), resume=run_dir, out=lambda _: None)
    assert sorted(p.name for p in run_dir.iterdir()) == before  # the report not moved aside
