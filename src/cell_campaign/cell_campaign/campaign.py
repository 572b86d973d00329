"""The main job: a whole campaign on the simulated cell, recorded, with its report.

``cell run`` (``run_campaign``):

1. makes a run folder (``runs/<campaign id>/`` by default) and writes ``run.json`` (the options);
2. launches the default graph (cell_bringup/config/cell.yaml) with the campaign's parameters
   (real-time factor, seed, scenario, thresholds, the orchestrator's journal and the GPR's data
   directory inside the run folder) plus a ``bag_record`` node recording every topic into
   ``bag/`` (``--no-images`` / ``--no-raw-signals`` leave the camera images / the DAQ's raw blocks
   out); the nodes' output goes to ``cell.log``;
3. starts the campaign through the orchestrator's ``~/start`` service and shows a progress bar
   (panel, hole, inspections so far, ETA) from its latched ``~/state``; Ctrl-C aborts the
   campaign (the orchestrator leaves the cell safe) and still writes what was done;
4. shuts the graph down (the recorder closes the bag), then reads the bag: the orchestrator's
   HoleRecords and, for evaluation only, the simulator's ``sim/hole_truth`` (the orchestrator
   never reads it) -> ``holes.csv``, ``summary.json``, ``report.html`` and the figures
   (cell_campaign.report), and prints the summary beside the paper's figures and the wall time.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import yaml

from cell_bag.reader import read_metadata
from cell_bringup.config import CELL_GRAPH, GraphConfig, NodeSpec, load_config, make_node_spec
from cell_bringup.errors import CellError, ConfigError, GraphTimeoutError
from cell_bringup.launcher import Launcher, Restart
from cell_campaign import report
from cell_campaign.run_records import latest_per_hole, read_run_bag, read_step_times
from cell_common.errors import EXIT_NODE_FAILED, EXIT_OK
from cell_common.stop import StopRequest, stop_on_signals
from cell_sim.scenario import ScenarioError, check_camera_field, load_scenario
from gpr_service.model import GprConfig
from orchestrator.errors import JournalError
from orchestrator.journal import Journal
from orchestrator.procedure import FINAL_STATES, HOLES_PER_PANEL, PAPER, PROTOCOLS, State, Verdict

VERDICTS = {int(v): v.label for v in Verdict}
FINAL_STATE_NAMES = frozenset(s.name for s in FINAL_STATES)  # CellState.state_name


@dataclasses.dataclass(frozen=True)
class CampaignOptions:
    """What ``cell run`` can change; the defaults are the paper's campaign."""

    panels: int = 7
    first_panel: int = 1
    # Holes machined per panel (the first ones; fewer for a quick run).
    holes_per_panel: int = HOLES_PER_PANEL
    scenario_file: str = ''
    seed: int = PAPER.seed
    theta1_mm: float = PAPER.theta1_mm
    theta2_mm: float = PAPER.theta2_mm
    initial_dataset_size: int = PAPER.initial_dataset_size
    # Simulated seconds per wall second; RTF_MAX (0): as fast as the graph keeps up (sim_clock's holds).
    real_time_factor: float = 0.0
    protocol: str = PAPER.protocol
    bag_images: bool = True
    bag_raw_signals: bool = True
    campaign_id: str = ''
    output: str = ''
    config: str = CELL_GRAPH
    # Wall-time bound of the whole campaign, s.
    timeout_s: float = 7200.0
    # HOST:PORT of a live view (cell_view's live_view node, Foxglove WebSocket) to serve; '': none.
    live: str = ''

    def check(self) -> None:
        if self.panels < 1 or self.first_panel < 1:
            raise ConfigError('--panels and --first-panel must be >= 1')
        if not 1 <= self.holes_per_panel <= HOLES_PER_PANEL:
            raise ConfigError(f'--holes must be in [1, {HOLES_PER_PANEL}], got {self.holes_per_panel}')
        if not (self.real_time_factor == RTF_MAX or 0.1 <= self.real_time_factor <= 1000):
            raise ConfigError(f'--rtf must be "max" or in [0.1, 1000], got {self.real_time_factor:g}')
        fewest = GprConfig().min_fit_samples  # the gpr's first fit refuses fewer rows (a fault mid-campaign)
        if self.initial_dataset_size < fewest:
            raise ConfigError(f'--initial-dataset-size must be >= {fewest} (the GP models\' min_fit_samples), '
                              f'got {self.initial_dataset_size}')
        if not (0 <= self.theta1_mm < math.inf and 0 <= self.theta2_mm < math.inf):
            raise ConfigError(f'--theta1 and --theta2 must be finite and >= 0, got {self.theta1_mm:g} and '
                              f'{self.theta2_mm:g}')
        if self.seed < 0:
            raise ConfigError(f'--seed must be >= 0, got {self.seed}')
        if not 0 < self.timeout_s < math.inf:
            raise ConfigError(f'--timeout must be finite and > 0 s, got {self.timeout_s:g}')
        if self.protocol not in PROTOCOLS:
            raise ConfigError(f'--protocol must be one of {", ".join(PROTOCOLS)}, got {self.protocol!r}')
        if self.campaign_id and not all(c.isalnum() or c in '_-' for c in self.campaign_id):
            raise ConfigError(f'--campaign-id {self.campaign_id!r}: letters, digits, "_" and "-" only')
        if self.scenario_file and not Path(self.scenario_file).is_file():
            why = 'is not a file' if Path(self.scenario_file).exists() else 'does not exist'
            raise ConfigError(f'--scenario {self.scenario_file!r} {why}')
        if self.live:
            check_live_address(self.live)
        self._check_scenario()

    def _check_scenario(self) -> None:
        try:  # here, not in seven nodes that would each die of it
            scenario = load_scenario(self.scenario_file or None)
            check_camera_field(scenario)
            layout = scenario.layout
        except ScenarioError as error:
            raise ConfigError(f'--scenario: {error}') from error
        # Panels and holes the cell does not have would fault the campaign when it reached them.
        last = self.first_panel + self.panels - 1
        if last > layout.panels:
            raise ConfigError(f'--first-panel {self.first_panel} --panels {self.panels} ends at panel {last}; '
                              f'the scenario has {layout.panels} panels')
        if self.holes_per_panel > layout.holes_per_panel:
            raise ConfigError(f'--holes {self.holes_per_panel}: the scenario\'s panels have {layout.holes_per_panel} '
                              f'holes ({layout.rows} rows x {layout.columns} columns); give --holes '
                              f'{layout.holes_per_panel} or fewer')


def live_address(text: str) -> tuple[str, int]:
    """``--live``'s HOST:PORT (or PORT) as (host, port)."""
    host, _, port = text.rpartition(':')
    host = host.strip('[]') or '127.0.0.1'
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(f'--live {text!r}: expected HOST:PORT or PORT, the port in [0, 65535]')
    return host, int(port)


def check_live_address(text: str) -> None:
    """``--live``'s address is well formed and free to serve on (before the graph starts)."""
    host, port = live_address(text)
    if port == 0:
        return
    with socket.socket(socket.AF_INET6 if ':' in host else socket.AF_INET) as probe:
        try:
            probe.bind((host, port))
        except OSError as error:
            raise ConfigError(f'--live {text!r}: cannot serve there ({error.strerror}); another live view? '
                              'name another port') from error


def _with_parameters(spec: NodeSpec, parameters: dict[str, Any]) -> NodeSpec:
    return dataclasses.replace(spec, parameters=(*spec.parameters, parameters))


STATE_RATE_WALL_HZ = 20.0
# --rtf max as CampaignOptions and sim_clock's real_time_factor say it.
RTF_MAX = 0.0
# At --rtf max the clock goes to each hold the moment it changes; its ticks only move it on while
# nothing holds it (the graph computes) and repeat a held time. Every node of the cell takes every
# /clock message: 10 ticks a second instead of 100, 5 s each (the same 50 simulated seconds per wall
# second unheld), took a third off the CPU of a panel and 14 % off its wall time, the same holes.
MAX_CLOCK = {'publish_rate_hz': 10.0, 'max_step_s': 5.0}
# What --rtf max runs at while the cell moves (this machine), for rates meant per wall second.
RTF_MAX_TYPICAL = 400.0
# How long an aborted campaign may take to leave the cell safe and say so: wall seconds (beyond
# the orchestrator's own bounds on it: a cut's cancel 10 s and result 30, the release and the
# pivot 60 each), and simulated seconds of motion on top at the run's real-time factor.
ABORT_WAIT_S, ABORT_WAIT_SIMULATED_S = 180.0, 60.0
# ... and after the orchestrator refused the abort (it runs no campaign), s.
ABORT_REFUSED_WAIT_S = 5.0


def abort_wait_s(real_time_factor: float) -> float:
    """The wall time ``cell run`` waits for an aborted campaign's final state."""
    return ABORT_WAIT_S + (0.0 if real_time_factor == RTF_MAX else ABORT_WAIT_SIMULATED_S / real_time_factor)


def rtf_text(real_time_factor: float) -> str:
    return 'max' if real_time_factor == RTF_MAX else f'{real_time_factor:g}'
DAQ_BLOCK_SIZE = 16384


def campaign_config(options: CampaignOptions, run_dir: Path, *, start_time_s: float = 0.0) -> GraphConfig:
    """The default graph with the campaign's parameters and a recorder writing a new bag of ``run_dir``.

    Each start of the recorder (the run's, a resumed run's, one restarted after a crash) writes a bag
    of its own: ``bag``, then ``bag_2``, ``bag_3``... (:func:`run_bags`). A resumed run's clock starts
    where the last bag ended.
    """
    base = load_config(options.config)
    per_node = node_parameters(options, run_dir, start_time_s=start_time_s)
    specs = list(base.nodes)
    if options.live:
        host, port = live_address(options.live)
        specs.append(make_node_spec({'package': 'cell_view', 'executable': 'live_view', 'name': 'live_view',
                                     'respawn': True,
                                     'parameters': [{'use_sim_time': False, 'host': host, 'port': port}]},
                                    namespace=base.namespace))
    nodes = [_with_parameters(spec, per_node[spec.executable]) if per_node.get(spec.executable) else spec
             for spec in specs]
    # With its time file the clock goes on where it died: it can be restarted like every other node.
    nodes = [dataclasses.replace(spec, respawn=True) if spec.executable == 'sim_clock' else spec for spec in nodes]
    return _recorder_and(base, nodes, options, run_dir)


# The simulator's nodes that draw from the campaign's scenario and seed.
SIMULATED_NODES = ('master_robot', 'slave_robot', 'spindle_drive', 'daq', 'camera')


def node_parameters(options: CampaignOptions, run_dir: Path, *, start_time_s: float = 0.0
                    ) -> dict[str, dict[str, Any]]:
    """The parameters the campaign gives each node of the cell, by executable."""
    simulated = {'seed': options.seed, 'scenario_file': str(Path(options.scenario_file).resolve())
                 if options.scenario_file else ''}
    per_node: dict[str, dict[str, Any]] = {
        'sim_clock': {'real_time_factor': options.real_time_factor, 'start_time_s': start_time_s,
                      'time_file': str(run_dir / 'sim' / 'clock.txt'),
                      **(MAX_CLOCK if options.real_time_factor == RTF_MAX else {})},
        # Blocks of 16384 samples (640 ms of vibration at 25.6 kHz, 16 ms of wall time at RTF 40):
        # a sixteenth of the messages, the same samples. The DAQ holds the clock at every block's
        # time, so fewer blocks are also fewer clock steps for every node: one panel at --rtf max
        # took 57.6 CPU s and 49.9 s instead of 70 and 56 with blocks of 4096, holes.csv the same.
        'daq': {'block_size': DAQ_BLOCK_SIZE},
        'gpr': {'data_dir': str(run_dir / 'gpr')},
        # What a restarted simulator node needs to go on in the same world (cell_sim's README).
        'spindle_drive': {'world_file': str(run_dir / 'sim' / 'world.jsonl')},
        'orchestrator': {
            'theta1_mm': options.theta1_mm, 'theta2_mm': options.theta2_mm,
            'initial_dataset_size': options.initial_dataset_size, 'seed': options.seed,
            'protocol': options.protocol, 'first_panel': options.first_panel,
            'last_panel': options.first_panel + options.panels - 1, 'holes_per_panel': options.holes_per_panel,
            'journal_path': str(run_dir / 'journal.jsonl')},
    }
    # The robots' joint states and poses: about 20 per wall second whatever the real-time factor
    # (more only loads a CPU that the campaign already fills).
    state_rate_hz = min(50.0, max(0.1, STATE_RATE_WALL_HZ / (options.real_time_factor or RTF_MAX_TYPICAL)))
    for robot in ('master_robot', 'slave_robot'):
        per_node[robot] = {'state_rate_hz': state_rate_hz, 'state_file': str(run_dir / 'sim' / f'{robot}.json')}
    for node in SIMULATED_NODES:
        per_node.setdefault(node, {}).update(simulated)
    per_node['live_view'] = {'scenario_file': simulated['scenario_file']}  # its panel layout
    return per_node


def write_node_parameters(path: Path, namespace: str, per_node: dict[str, dict[str, Any]]) -> None:
    """The campaign's parameters of every node as a ROS 2 parameter file, for nodes started elsewhere
    (``cell launch CONFIG --params-file``, e.g. on another host)."""
    document = {f'{namespace.rstrip("/")}/{node}': {'ros__parameters': values} for node, values in per_node.items()}
    path.write_text('# The parameters `cell run` gives each node of this campaign.\n'
                    + yaml.safe_dump(document, sort_keys=True), encoding='utf-8')


def _recorder_and(base: GraphConfig, nodes: list[NodeSpec], options: CampaignOptions, run_dir: Path) -> GraphConfig:
    """``base`` with ``nodes`` and, first, a recorder of the whole graph into the run's next bag."""
    # Hidden topics too: the actions' goal status, as the interlocks saw it; not their feedback
    # (progress nobody reads back, and load on a campaign timed to the second).
    # Nor the clock's holds (--rtf max): the clock's plumbing, not the cell's.
    exclude = [r'.*/_action/feedback', r'/clock_holds'] + [pattern for wanted, pattern in (
        (options.bag_images, r'.*/camera/image'), (options.bag_raw_signals, r'.*/daq/.*')) if not wanted]
    arguments = ['-a', '--include-hidden-topics', '-o', str(run_dir / 'bag'), '--next-free-name',
                 '--queue-depth', '2000', '-x', '|'.join(exclude)]
    # Restarted after a crash, it records into a new bag; what was published while it was down is not
    # in any bag, but the hole records are latched (HOLE_RECORD_QOS) and come again to the new one.
    recorder = make_node_spec({'package': 'cell_bag', 'executable': 'bag_record', 'name': 'recorder',
                               'arguments': arguments, 'required': True, 'respawn': True,
                               'parameters': [{'use_sim_time': True}]},
                              namespace=base.namespace)
    # First in, last out: the recorder starts before the cell and stops after it.
    return dataclasses.replace(base, nodes=(recorder, *nodes))


# -- the record of a run, from its bag


def _cut_columns(n: int, cut: Any) -> dict[str, Any]:
    return {
        f'target{n}_mm': cut.target_mm, f'predicted{n}': cut.predicted, f'pred{n}_mm': cut.predicted_depth_mm,
        f'std_f{n}_mm': cut.predicted_std_f_mm, f'std_y{n}_mm': cut.predicted_std_y_mm,
        f'threshold{n}_mm': cut.threshold_mm, f'dataset_size{n}': cut.dataset_size,
        f'inspected{n}': cut.inspected, f'inspection_valid{n}': cut.inspection_valid,
        f'measured{n}_mm': cut.measured_depth_mm, f'added{n}': cut.added_to_dataset,
        f'evaluation{n}_mm': cut.evaluation_depth_mm if cut.evaluated else math.nan,
        f'error{n}_mm': cut.error_mm, f'error_estimated{n}': cut.error_estimated,
        f'features_valid{n}': cut.features_valid,
    }


def hole_rows(records: list[Any], truths: list[Any]) -> list[dict[str, Any]]:
    """holes.csv rows from HoleRecord messages and (evaluation only) the simulator's HoleTruth."""
    # By the cut's record id: the drive counts a hole's cuts itself, and a cut the orchestrator
    # died before sending never reached it. An interrupted cut's truth is where the tool stopped.
    depth = {t.record_id: t.depth_mm for t in truths}
    rows = []
    for record in records:
        row: dict[str, Any] = {
            'panel': record.panel, 'hole': record.hole, 'x_mm': record.x_mm, 'y_mm': record.y_mm,
            'perturbation_mm': record.perturbation_mm, 'third_cut': record.third_cut,
            'final_error_mm': record.final_error_mm, 'final_error_estimated': record.final_error_estimated,
            'verdict': VERDICTS.get(record.verdict, str(record.verdict)), 'verdict_detail': record.verdict_detail}
        for cut in record.cuts:
            row |= _cut_columns(cut.cut, cut)
        for n in (1, 2, 3):
            row[f'true_depth{n}_mm'] = math.nan
        for cut in record.cuts:
            row[f'true_depth{cut.cut}_mm'] = depth.get(cut.record_id, math.nan)
        rows.append(row)
    return rows


# -- running it


class _Progress:
    """A progress bar from the orchestrator's CellState (tqdm on a terminal, lines otherwise)."""

    def __init__(self, stream: TextIO) -> None:
        from tqdm import tqdm  # noqa: PLC0415
        self._bar = tqdm(total=0, unit='hole', file=stream, dynamic_ncols=True, mininterval=0.5)
        self.state: Any = None
        self.changed = threading.Event()
        self._lock = threading.Lock()

    def update(self, state: Any) -> None:
        with self._lock:
            self.state = state
            if state.holes_total and self._bar.total != state.holes_total:
                self._bar.total = state.holes_total
            self._bar.n = state.holes_done
            self._bar.set_description(f'panel {state.panel} hole {state.hole:2d} {state.state_name:<15}',
                                      refresh=False)
            self._bar.set_postfix_str(f'inspections M1 {state.inspections_model1} M2 {state.inspections_model2}')
        self.changed.set()

    def close(self) -> None:
        with self._lock:
            self._bar.close()


def _wait_recorder(probe: Any, namespace: str, timeout_s: float) -> None:
    """Until the recorder subscribes to the campaign's records (so that the bag holds every hole)."""
    wanted = [f'{namespace}/orchestrator/hole_records', f'{namespace}/orchestrator/state',
              f'{namespace}/sim/hole_truth']

    def subscribed() -> bool:
        return all(any(info.node_name == 'recorder' for info in probe.node.get_subscriptions_info_by_topic(topic))
                   for topic in wanted)
    probe.wait_until(subscribed, timeout_s, 'the recorder did not subscribe to the campaign topics')


def _wait_respawned_recorder(launcher: Launcher, probe: Any, namespace: str, out: Callable[[str], None]) -> None:
    """A recorder restarted near the end of the campaign: its respawn (the launcher's back-off) and its
    subscriptions, so that the latched hole records reach its bag before the graph stops."""
    deadline = time.monotonic() + 60.0
    while any(r.name == f'{namespace}/recorder' and r.restarted_at is None for r in launcher.restarts):
        if time.monotonic() > deadline:
            out('[cell run] the recorder did not come back within 60 s: the last holes may be in no bag')
            return
        launcher.poll()
        time.sleep(0.1)
    try:
        _wait_recorder(probe, namespace, 60.0)
    except GraphTimeoutError as error:
        out(f'[cell run] {error}: the last holes may be in no bag')
        return
    # Matched, but the latched history comes after the match: the orchestrator's wait for every
    # reader's acknowledgement was over before this reader came.
    time.sleep(1.0)


def _prepare(options: CampaignOptions) -> tuple[str, Path, GraphConfig, report.ReportParameters]:
    options.check()
    campaign_id = options.campaign_id or time.strftime('c%Y%m%d_%H%M%S')
    run_dir = Path(options.output or Path('runs') / campaign_id).resolve()
    if run_dir.exists() and not run_dir.is_dir():
        raise ConfigError(f'-o {run_dir}: exists and is not a folder')
    if run_dir.exists() and any(run_dir.iterdir()):
        raise ConfigError(f'{run_dir} exists and is not empty: a run is never overwritten')
    config = campaign_config(options, run_dir)  # before the folder: a bad --config leaves nothing behind
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f'-o {run_dir}: cannot make the run folder ({error.strerror})') from error
    parameters = report.ReportParameters(
        theta1_mm=options.theta1_mm, theta2_mm=options.theta2_mm, initial_dataset_size=options.initial_dataset_size,
        seed=options.seed, panels=options.panels, campaign_id=campaign_id, holes_per_panel=options.holes_per_panel,
        protocol=options.protocol)
    report.write_run_json(run_dir / 'run.json', parameters)
    recorded = {**dataclasses.asdict(options), 'campaign_id': campaign_id, 'output': str(run_dir),
                'started_at': time.time()}
    (run_dir / OPTIONS_FILE).write_text(json.dumps(recorded, indent=2) + '\n', encoding='utf-8')
    write_node_parameters(run_dir / NODE_PARAMETERS_FILE, config.namespace, node_parameters(options, run_dir))
    return campaign_id, run_dir, config, parameters


# What `cell run` was started with, for `cell run --resume`.
OPTIONS_FILE = 'options.json'
# The parameters it gives each node, for nodes started on another host.
NODE_PARAMETERS_FILE = 'node_parameters.yaml'


def resume_options(run_dir: Path) -> tuple[CampaignOptions, float]:
    """The options a run folder's campaign was started with, and when (s since the epoch)."""
    file = run_dir / OPTIONS_FILE
    if not file.is_file():
        raise ConfigError(f'{run_dir}: not a run folder of `cell run` (no {OPTIONS_FILE})')
    journal = run_dir / 'journal.jsonl'
    if not journal.is_file():
        raise ConfigError(f'{run_dir}: no journal.jsonl: the campaign never started, run it again instead')
    try:
        entries = Journal(journal).read()
    except JournalError as error:
        raise ConfigError(f'{run_dir}: {error}') from error
    started = [e for e in entries if e.get('event') == 'campaign']
    if started and sum(e.get('event') == 'hole_done' for e in entries) >= len(started[-1].get('holes', [])):
        raise ConfigError(f'{run_dir}: its campaign has finished (cell report {run_dir} redraws its report)')
    try:
        recorded = json.loads(file.read_text(encoding='utf-8'))
        started_at = float(recorded.pop('started_at'))
        defaults = CampaignOptions()
        fields = {f.name for f in dataclasses.fields(CampaignOptions)}
        options = CampaignOptions(**{k: v for k, v in recorded.items() if k in fields})
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
        raise ConfigError(f'{file}: unreadable ({error})') from error
    for name in fields:  # a file edited by hand: each option of its type, then checked as cell run checks it
        value, default = getattr(options, name), getattr(defaults, name)
        wanted = (int, float) if isinstance(default, float) else type(default)
        if not isinstance(value, wanted) or isinstance(value, bool) != isinstance(default, bool):
            raise ConfigError(f'{file}: {name} is {value!r}, expected {type(default).__name__}')
    try:
        options.check()
    except ConfigError as error:
        raise ConfigError(f'{file}: {error}') from error
    return options, started_at


def run_bags(run_dir: Path) -> list[Path]:
    """The run's bags in recorded order: ``bag``, then one more per resume (``bag_2``, ...)."""
    def number(path: Path) -> int:
        return 1 if path.name == 'bag' else int(path.name.split('_', 1)[1])
    return sorted((p for p in run_dir.glob('bag*') if p.is_dir() and re.fullmatch(r'bag(_\d+)?', p.name)),
                  key=number)


def mend_bags(run_dir: Path, out: Callable[[str], None]) -> list[Path]:
    """The run's bags, each one a recorder did not close (killed, or killed with its launcher)
    recovered first: every message of its complete chunks."""
    from cell_bag.cli import next_free_name  # noqa: PLC0415
    from cell_bag.errors import BagError  # noqa: PLC0415
    from cell_bag.recover import recover  # noqa: PLC0415

    def set_aside(bag: Path, why: str) -> None:
        aside = next_free_name(bag.with_name(f'{bag.name}.unusable'))
        bag.rename(aside)
        out(f'[cell run] {bag.name} {why}: left out (moved to {aside.name})')

    bags = []
    for bag in run_bags(run_dir):
        if not (bag / 'metadata.yaml').exists() and not any(bag.glob('*.mcap')):
            # A recorder killed before it wrote anything: nothing to recover, nothing to report.
            set_aside(bag, 'holds no data file')
            continue
        if not (bag / 'metadata.yaml').exists():
            out(f'[cell run] {bag.name} was not closed: recovering it')
            try:
                out(recover(bag).summary())
            except BagError as error:  # killed before its first chunk: no message to recover
                set_aside(bag, f'cannot be recovered ({error})')
                continue
        bags.append(bag)
    return bags


def _prepare_resume(run_dir: Path, options: CampaignOptions, out: Callable[[str], None]
                    ) -> tuple[GraphConfig, report.ReportParameters]:
    """Mend the run's bags (a recorder killed with its launcher), and the graph that goes on."""
    parameters = report.read_run_json(run_dir / 'run.json')
    load_config(options.config)  # a graph that cannot start: refused before anything of the run changes
    end_s = 0.0
    bags = mend_bags(run_dir, out)
    for bag in bags:
        metadata = read_metadata(bag)
        end_ns = int(metadata['starting_time']['nanoseconds_since_epoch']) + int(metadata['duration']['nanoseconds'])
        end_s = max(end_s, end_ns / 1e9)
    # Simulated time goes on from the end of the last bag, so the log times of the run only grow.
    start_time_s = float(math.ceil(end_s + 1.0))
    config = campaign_config(options, run_dir, start_time_s=start_time_s)
    # Only now that the resume can go on: a report of the campaign so far (the run that stopped
    # wrote one) is kept aside, never overwritten.
    partial = [p for p in run_dir.iterdir() if p.name in ('holes.csv', 'summary.json', 'report.html')
               or (p.name.startswith('fig') and p.suffix == '.png')]
    if partial:
        aside = run_dir / f'report_before_resume_{len(bags)}'
        aside.mkdir(exist_ok=True)
        for path in partial:
            path.replace(aside / path.name)
        out(f'[cell run] the report of the campaign so far moved to {aside.name}/')
    write_node_parameters(run_dir / NODE_PARAMETERS_FILE, config.namespace,
                          node_parameters(options, run_dir, start_time_s=start_time_s))
    return config, parameters


# How long the end of a campaign waits for its last hole records before the graph is stopped, s.
RECORDS_WAIT_S = 10.0


def _wait_records(holes_recorded: set[tuple[int, int]], holes_done: int, out: Callable[[str], None]) -> None:
    """Stop the graph only once the hole records are out: this process has them all. The recorder
    has them too: the orchestrator publishes its final state only once every reader of the records
    has acknowledged them (the recorder's drain on its stop writes what reached it); a respawned
    recorder, matched before the records' latched history reached it, is waited for before this
    (_wait_respawned_recorder)."""
    give_up = time.monotonic() + RECORDS_WAIT_S
    while len(holes_recorded) < holes_done and time.monotonic() < give_up:
        time.sleep(0.05)
    if len(holes_recorded) < holes_done:
        out(f'[cell run] only {len(holes_recorded)} of {holes_done} hole records arrived within '
            f'{RECORDS_WAIT_S:g} s')


class CpuMeter:
    """CPU seconds (user + system) of each process of a launch and its children (the gpr's fit
    workers), summed over a node's restarts: each pid's latest reading from /proc, at most once a
    second (a process's last second before it ends is not seen; a sample reads some 200 files)."""

    TICKS = os.sysconf('SC_CLK_TCK')

    def __init__(self) -> None:
        self._seen: dict[tuple[str, int], float] = {}
        self._began = time.process_time()
        self._sampled_at = -math.inf

    def sample(self, launcher: Launcher, *, every_s: float = 1.0) -> None:
        if time.monotonic() - self._sampled_at < every_s:
            return
        self._sampled_at = time.monotonic()
        for process in launcher.processes:
            try:
                pid = process.pid
            except RuntimeError:  # not started
                continue
            name = process.name.rsplit('/', 1)[-1]
            for each in (pid, *self._children(pid)):
                seconds = self._cpu_s(each)
                if seconds is not None:
                    self._seen[(name, each)] = seconds

    def _cpu_s(self, pid: int) -> float | None:
        try:
            fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / self.TICKS
        except (OSError, IndexError, ValueError):  # gone meanwhile
            return None

    @staticmethod
    def _children(pid: int) -> list[int]:
        """The children any thread of the process started (each thread's list is its own)."""
        children = []
        for listing in Path(f'/proc/{pid}/task').glob('*/children'):
            try:
                children += [int(child) for child in listing.read_text().split()]
            except (OSError, ValueError):
                continue
        return children

    def per_node(self) -> dict[str, float]:
        totals: dict[str, float] = {'cell run': time.process_time() - self._began}
        for (name, _), seconds in self._seen.items():
            totals[name] = totals.get(name, 0.0) + seconds
        return totals


def restarts_text(restarts: list[Restart], began_wall: float) -> str:
    """'gpr at 120 s (down 4.2 s, exit -9); ...': which node, when in the run, how long it was down."""
    parts = []
    for restart in restarts:
        down = 'not back' if restart.down_s is None else f'down {restart.down_s:.1f} s'
        parts.append(f'{restart.name.rsplit("/", 1)[-1]} at {restart.exited_at - began_wall:.0f} s ({down}, '
                     f'exit {restart.exit_code})')
    return '; '.join(parts)


# How long a new probe waits to see a cell already running in its domain, s: on this machine an
# idle probe sees a running node 0.24 s after it is made.
DISCOVERY_S = 1.0
# How long `cell run --resume` waits for the nodes of the stopped run to leave the graph, s.
RESUME_GRAPH_GONE_S = 30.0


def _start(probe: Any, namespace: str, request: Any, progress: _Progress) -> None:
    """Start (or resume) the campaign; CellError if the orchestrator refuses it."""
    from cell_msgs.srv import StartCampaign  # noqa: PLC0415

    for attempt in range(4):
        # A fresh client's first request can go unanswered while discovery settles: ask again
        # unless the orchestrator's state shows that the first request got through.
        try:
            response = probe.call(StartCampaign, f'{namespace}/orchestrator/start', request, timeout_s=15.0)
        except GraphTimeoutError:
            if attempt == 3:
                raise
            time.sleep(2.0)
            state = progress.state
            if state is not None and state.campaign_id == request.campaign_id and state.state_name != 'IDLE':
                return
            continue
        if not response.success:
            if 'a campaign is running' in response.message and request.resume:
                return  # an earlier, unanswered attempt got through
            raise CellError(f'the orchestrator refused the campaign: {response.message}')
        return


def _drive(options: CampaignOptions, campaign_id: str, namespace: str, *, launcher: Launcher, probe: Any,
           progress: _Progress, stop: StopRequest, out: Callable[[str], None], resume: bool = False,
           known_holes: set[tuple[int, int]] | None = None, cpu: CpuMeter | None = None) -> Any:
    """Bring the graph up, start the campaign, follow it to its end; the final CellState."""
    from cell_msgs.msg import CellState, HoleRecord  # noqa: PLC0415
    from cell_msgs.srv import StartCampaign  # noqa: PLC0415

    from cell_common.qos import HOLE_RECORD_QOS, LATCHED_QOS  # noqa: PLC0415

    began = time.monotonic()
    time.sleep(DISCOVERY_S)  # let a graph already running in this domain show itself
    # A resumed run may follow a graph that is still going down (its launcher was killed): a while
    # for its nodes to end, and for the graph to forget them.
    give_up = time.monotonic() + (RESUME_GRAPH_GONE_S if resume else 0.0)
    ours = {process.name for process in launcher.processes}  # a split cell's other host may be up already
    while running := sorted(name for name in probe.node_names() if name in ours):
        if time.monotonic() >= give_up:
            break
        time.sleep(0.5)
    if running:
        raise ConfigError(f'a cell is already running in ROS domain {os.environ.get("ROS_DOMAIN_ID", "0")} '
                          f'({", ".join(running[:4])}{", ..." if len(running) > 4 else ""}): stop it, or give this '
                          'run its own ROS_DOMAIN_ID')
    launcher.start()
    launcher.wait_ready(probe, stop=stop)
    _wait_recorder(probe, namespace, 60.0)
    probe.node.create_subscription(CellState, f'{namespace}/orchestrator/state', progress.update, LATCHED_QOS)
    holes_recorded: set[tuple[int, int]] = set(known_holes or ())  # a resumed run's earlier bags hold those
    probe.node.create_subscription(
        HoleRecord, f'{namespace}/orchestrator/hole_records',
        lambda record: holes_recorded.add((record.panel, record.hole)) if record.campaign_id == campaign_id else None,
        HOLE_RECORD_QOS)
    _start(probe, namespace, StartCampaign.Request(campaign_id=campaign_id, resume=resume), progress)
    orchestrator, resumed = f'{namespace}/orchestrator', 0
    aborting, abort_ends, waited = False, math.inf, 0.0
    while True:
        progress.changed.wait(0.5)
        progress.changed.clear()
        launcher.poll()  # restarts the nodes that died; one given up on ends the run
        if cpu is not None:
            cpu.sample(launcher)
        comebacks = [r for r in launcher.restarts if r.name == orchestrator and r.restarted_at is not None]
        if len(comebacks) > resumed and not aborting:
            # A new orchestrator knows nothing: it goes on from the journal when told to.
            resumed = len(comebacks)
            out(f'\n[cell run] the orchestrator was restarted: resuming {campaign_id} from its journal')
            progress.state = None
            _start(probe, namespace, StartCampaign.Request(campaign_id=campaign_id, resume=True), progress)
        state = progress.state
        if state is not None and state.campaign_id == campaign_id and state.state_name in FINAL_STATE_NAMES:
            if any(r.name == f'{namespace}/recorder' for r in launcher.restarts):
                _wait_respawned_recorder(launcher, probe, namespace, out)
            _wait_records(holes_recorded, state.holes_done, out)
            return state
        over = time.monotonic() - began > options.timeout_s
        if (stop.is_set() or over) and not aborting:
            aborting = True
            why = 'interrupted' if stop.is_set() else f'over its {options.timeout_s:g} s bound'
            out(f'\n[cell run] {why}: aborting the campaign (the cell is left safe)')
            waited = _abort(probe, namespace, options.real_time_factor, out)
            abort_ends = time.monotonic() + waited
        if time.monotonic() >= abort_ends:
            raise CampaignNotEndedError(f'the orchestrator did not end campaign {campaign_id} within {waited:g} s '
                                        'of the abort; the graph is stopped as it is')


def _abort(probe: Any, namespace: str, real_time_factor: float, out: Callable[[str], None]) -> float:
    """Ask the orchestrator to abort; how long to wait for the campaign's final state, s.

    An orchestrator that no longer runs the campaign (restarted, or its procedure died) never
    reports it ended: the wait for that is bounded, and short if it says so (a refusal may cross
    the campaign's own end, whose final state gets a moment to come).
    """
    from std_srvs.srv import Trigger  # noqa: PLC0415
    answer = probe.call(Trigger, f'{namespace}/orchestrator/abort', Trigger.Request(), timeout_s=30.0)
    if not answer.success:
        out(f'[cell run] the orchestrator: {answer.message}')
        return ABORT_REFUSED_WAIT_S
    return abort_wait_s(real_time_factor)


class CampaignNotEndedError(CellError):
    """The orchestrator did not bring an aborted campaign to its final state."""

    exit_code = EXIT_NODE_FAILED


def _setup(options: CampaignOptions, resume: Path | None, out: Callable[[str], None]) -> tuple[
        CampaignOptions, str, Path, GraphConfig, report.ReportParameters, float, set[tuple[int, int]]]:
    """(options, campaign id, run folder, graph, report parameters, first start, holes already recorded)."""
    if resume is None:
        campaign_id, run_dir, config, parameters = _prepare(options)
        out(f'[cell run] campaign {campaign_id}: {options.panels} panels, seed {options.seed}, '
            f'RTF {rtf_text(options.real_time_factor)}, run folder {run_dir}')
        if options.live:
            host, port = live_address(options.live)
            out(f'[cell run] live view: ws://{host}:{port} (Foxglove WebSocket; '
                'layout src/cell_view/layouts/cell.json)')
        return options, campaign_id, run_dir, config, parameters, time.time(), set()
    run_dir = resume.resolve()
    options, started_at = resume_options(run_dir)
    config, parameters = _prepare_resume(run_dir, options, out)
    known = {(r.panel, r.hole) for bag in run_bags(run_dir) for r in read_run_bag(bag, config.namespace)[0]}
    out(f'[cell run] resuming campaign {options.campaign_id} in {run_dir} from its journal '
        f'({len(known)} holes recorded)')
    return options, options.campaign_id, run_dir, config, parameters, started_at, known


def run_campaign(options: CampaignOptions, *, out: Callable[[str], None] = print, stream: TextIO | None = None,
                 resume: Path | None = None) -> int:
    """The main job; 0 when the campaign completed, every node stopped cleanly and the report is written.

    With ``resume`` (a run folder), ``options`` are ignored: the campaign recorded there goes on
    from its journal, its models and its simulated world, into a new bag of the same folder.
    """
    import sys  # noqa: PLC0415

    from cell_bringup.graph import GraphProbe  # noqa: PLC0415

    began_wall = time.time()
    options, campaign_id, run_dir, config, parameters, started_at, known = _setup(options, resume, out)
    with stop_on_signals() as stop:
        log = (run_dir / 'cell.log').open('a', encoding='utf-8')
        log_lock = threading.Lock()

        def to_log(line: str) -> None:
            with log_lock:
                log.write(line + '\n')
                log.flush()

        launcher = Launcher(config, output=to_log, log=to_log)
        probe = GraphProbe(name='cell_run')
        progress = _Progress(stream or sys.stderr)
        final: Any = None
        failed = EXIT_NODE_FAILED
        cpu = CpuMeter()
        try:
            final = _drive(options, campaign_id, config.namespace, launcher=launcher, probe=probe, progress=progress,
                           stop=stop, out=out, resume=resume is not None, known_holes=known, cpu=cpu)
        except CellError as error:
            out(f'\n[cell run] error: {error}')
            # A config the graph refused (a cell already running) is 2, nodes not up in time 3.
            failed = error.exit_code
        finally:
            progress.close()
            cpu.sample(launcher, every_s=0.0)
            results = launcher.shutdown()
            probe.close()
            log.close()
    code = EXIT_OK if final is not None and final.state_name == State.DONE.name else failed
    if final is not None and final.state_name == State.FAULT.name:
        out(f'[cell run] the campaign faulted: {final.fault_reason}')
    for result in results:
        if not result.clean:
            code = 1
            out(f'[cell run] {result.name} did not stop cleanly ({result.signal}, exit {result.returncode}); '
                'see cell.log')
    if launcher.restarts:
        parameters = dataclasses.replace(parameters, restarts=len(launcher.restarts),
                                         restarts_detail=restarts_text(launcher.restarts, began_wall))
        out(f'[cell run] node restarts: {parameters.restarts_detail}')
    bags = mend_bags(run_dir, out)  # a recorder restarted after a crash left its bag open
    if not bags:
        out(f'[cell run] no bag in {run_dir}: nothing to report (see cell.log)')
        return code if code != EXIT_OK else EXIT_NODE_FAILED
    # A resumed run adds this start's CPU to that of the starts before (their run.json).
    now = cpu.per_node()
    parameters = dataclasses.replace(parameters, node_cpu_s={
        name: parameters.node_cpu_s.get(name, 0.0) + now.get(name, 0.0) for name in {*parameters.node_cpu_s, *now}})
    # A resumed campaign's wall time runs from its first start, the time it was down included.
    _write_record(run_dir, config.namespace, parameters, time.time() - started_at, out)
    return code


def _write_record(run_dir: Path, namespace: str, parameters: report.ReportParameters, wall_s: float,
                  out: Callable[[str], None]) -> None:
    records, truths = [], []
    for bag in run_bags(run_dir):  # one per start of the campaign; a hole's last record wins
        bag_records, bag_truths = read_run_bag(bag, namespace)
        records += bag_records
        truths += bag_truths
    records = latest_per_hole(records)
    rows = hole_rows(records, truths)
    steps = read_step_times(run_bags(run_dir), namespace)  # each orchestrator accounts for its own steps
    parameters = dataclasses.replace(
        parameters, step_wall_s={k: v[1] for k, v in steps.items()}, step_calls={k: v[0] for k, v in steps.items()})
    report.write_holes_csv(run_dir / 'holes.csv', rows)
    parameters = dataclasses.replace(parameters, wall_time_s=wall_s)
    report.write_run_json(run_dir / 'run.json', parameters)
    summary = report.write_report(run_dir, rows, parameters)
    out(report.summary_text(summary))
    steps_rows, node_rows = report.time_rows(summary)
    if steps_rows:
        out('[cell run] wall time per hole: ' + ', '.join(f'{step} {ms:.0f} ms' for step, _, _, ms in steps_rows[:6]))
    if node_rows:
        out('[cell run] CPU over the run: '
            + ', '.join(f'{name} {seconds:.0f} s' for name, seconds, _ in node_rows[:6]))
    out(f'[cell run] {len(rows)} holes in {wall_s:.0f} s wall time ({wall_s / 60:.1f} min); '
        f'report: {run_dir / "report.html"}')
