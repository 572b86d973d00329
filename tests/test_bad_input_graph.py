"""Bad input, table-driven: every kind of malformed or hostile input the cell's interfaces take,
each answered by a named refusal, with every node still up (the same process) and its state
unchanged afterwards; and at the end the same cell still runs a campaign.

One cell in one namespace serves the whole table (no node respawns: a crash shows as a dead
process). The kinds are listed, with what each gets, in the README's reliability section.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cell_msgs.action import Capture, Clamp, Countersink, Inspect, MoveToHole, SetPivot
from cell_msgs.msg import (
    CellState,
    CountersinkMeasurement,
    CutFeatures,
    GprStatus,
    HoleRecord,
    RobotStatus,
    SensorBlock,
)
from cell_msgs.srv import GprInfo, GprPredict, GprReset, GprTrain, StartCampaign
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger

from cell_bringup.config import CELL_GRAPH, load_config
from cell_bringup.errors import GraphTimeoutError
from cell_bringup.graph import GraphProbe
from cell_bringup.launcher import Launcher
from cell_bringup.testing import GraphHarness, reserve_domain_id
from cell_common.journal import Journal
from cell_common.qos import LATCHED_QOS, RECORD_QOS, SENSOR_QOS
from cell_sim.camera_node import camera_info
from cell_sim.geometry import top_diameter_mm
from cell_sim.renderer import render_countersink
from cell_sim.scenario import load_scenario
from gpr_service import store

NS = '/bad_input'
D = 30
NAMES = [f'feature_{i:02d}' for i in range(D)]
CAMERA = load_scenario().camera
NODES = ('sim_clock', 'master_robot', 'slave_robot', 'spindle_drive', 'daq', 'camera', 'inspector', 'gpr',
         'feature_extractor', 'orchestrator')
CHANNELS = ('accel_z', 'accel_x', 'ae_rms', 'spindle_power', 'encoder')
HOLES = 3


class Cell:
    """The cell under test, the probe's view of it, and what it publishes."""

    def __init__(self, launcher: Launcher, probe: GraphProbe, workdir: Path) -> None:
        self.launcher, self.probe, self.workdir = launcher, probe, workdir
        self.pids = {name: launcher.process(f'{NS}/{name}').pid for name in NODES}
        self.lock = threading.Lock()
        self.measurements: list[CountersinkMeasurement] = []
        self.features: list[CutFeatures] = []
        self.records: list[HoleRecord] = []
        self.states: list[CellState] = []
        self.status: dict[str, RobotStatus] = {}
        node = probe.node
        self.subscriptions = [
            node.create_subscription(CountersinkMeasurement, f'{NS}/inspector/measurement',
                                     self._keep(self.measurements), 10),
            node.create_subscription(CutFeatures, f'{NS}/feature_extractor/features', self._keep(self.features),
                                     RECORD_QOS),
            node.create_subscription(HoleRecord, f'{NS}/orchestrator/hole_records', self._keep(self.records),
                                     RECORD_QOS),
            node.create_subscription(CellState, f'{NS}/orchestrator/state', self._keep(self.states), LATCHED_QOS)]
        self.subscriptions += [
            node.create_subscription(RobotStatus, f'{NS}/{device}/status',
                                     functools.partial(self.status.__setitem__, device), LATCHED_QOS)
            for device in ('master_robot', 'slave_robot', 'spindle_drive')]
        self.images = node.create_publisher(Image, f'{NS}/camera/image', qos_profile_sensor_data)
        self.infos = node.create_publisher(CameraInfo, f'{NS}/camera/camera_info', qos_profile_sensor_data)
        self.blocks = {c: node.create_publisher(SensorBlock, f'{NS}/daq/{c}', SENSOR_QOS) for c in CHANNELS}
        self.stamps = itertools.count(1)
        self.records_sent = itertools.count(1)
        self.reference: tuple[Any, ...] = ()

    def _keep(self, into: list[Any]) -> Callable[[Any], None]:
        def keep(message: Any) -> None:
            with self.lock:
                into.append(message)
        return keep

    def close(self) -> None:
        for subscription in self.subscriptions:
            self.probe.node.destroy_subscription(subscription)

    # -- calls

    def call(self, service: Any, name: str, **fields: Any) -> Any:
        return self.probe.call(service, f'{NS}/{name}', service.Request(**fields), timeout_s=60.0)

    def act(self, action: Any, name: str, **goal: Any) -> Any:
        return self.probe.run_action(action, f'{NS}/{name}', action.Goal(**goal), timeout_s=60.0)

    def train(self, model: str, ids: list[str], x: np.ndarray, y: np.ndarray, **extra: Any) -> GprTrain.Response:
        fields = dict(model_name=model, sample_ids=ids, num_features=x.shape[-1], features=x.ravel().tolist(),
                      targets=np.atleast_1d(y).tolist(), feature_names=NAMES)
        return self.call(GprTrain, 'gpr/train', **(fields | extra))

    def predict(self, model: str, x: np.ndarray, **extra: Any) -> GprPredict.Response:
        fields = dict(model_name=model, num_features=x.shape[-1], features=np.asarray(x).ravel().tolist())
        return self.call(GprPredict, 'gpr/predict', **(fields | extra))

    def set_parameter(self, node: str, name: str, value: ParameterValue) -> Any:
        response = self.call(SetParameters, f'{node}/set_parameters', parameters=[Parameter(name=name, value=value)])
        return response.results[0]

    # -- topics

    def send_image(self, pixels: np.ndarray | None = None, *, encoding: str = 'mono8', step: int | None = None,
                   data: bytes | None = None, info: CameraInfo | bool = True,
                   timeout_s: float = 10.0) -> CountersinkMeasurement:
        """Publish an image (and its CameraInfo unless ``info`` is False) and return its measurement."""
        pixels = np.zeros((0, 0), np.uint8) if pixels is None else pixels
        height, width = pixels.shape[:2]
        for _ in range(5):  # a best-effort image can be lost to a path not yet warm: sent again
            sec = next(self.stamps)
            image = Image(height=height, width=width, encoding=encoding,
                          step=width * (pixels.shape[2] if pixels.ndim == 3 else 1) if step is None else step)
            image.data = pixels.tobytes() if data is None else data
            image.header.stamp.sec, image.header.frame_id = sec, 'camera_optical'
            if info is not False:
                message = camera_info(max(width, 1), max(height, 1), CAMERA.mm_per_pixel) if info is True else info
                assert message is not None
                message.header.stamp.sec, message.header.frame_id = sec, 'camera_optical'
                self.infos.publish(message)
            self.images.publish(image)
            try:
                return self.probe.wait_until(functools.partial(self._measurement, sec), timeout_s / 5,
                                             f'a measurement of {sec}')
            except GraphTimeoutError:
                continue
        raise GraphTimeoutError(f'no measurement of the image within {timeout_s:g} s')

    def _measurement(self, sec: int) -> CountersinkMeasurement | None:
        with self.lock:
            return next((m for m in self.measurements if m.header.stamp.sec == sec), None)

    def send_record(self, bad: dict[str, Any], channel: str = 'accel_z', timeout_s: float = 20.0) -> CutFeatures:
        """Publish one short record on every channel, one block of ``channel`` spoilt by ``bad``
        (SensorBlock fields), and return the features the extractor published for it."""
        for _ in range(4):
            record_id = f'bad_record_{next(self.records_sent)}'
            for name, publisher in self.blocks.items():
                for index in range(2):
                    block = SensorBlock(channel=name, unit='x', sample_rate_hz=1000.0, first_sample_index=index * 64,
                                        record_id=record_id, panel=1, hole=1, cut=1, end_of_record=index == 1,
                                        range_min=-10.0, range_max=10.0,
                                        data=np.sin(np.arange(64) + index * 64.0).astype(np.float32).tolist())
                    block.header.stamp.sec = 1
                    if name == channel and index == 1:
                        for field, value in bad.items():
                            setattr(block, field, value)
                    publisher.publish(block)
            try:
                return self.probe.wait_until(functools.partial(self._features, record_id), timeout_s / 4,
                                             'its features')
            except GraphTimeoutError:
                continue
        raise GraphTimeoutError('the extractor published no features for the records sent')

    def _features(self, record_id: str) -> CutFeatures | None:
        with self.lock:
            return next((f for f in self.features if f.record_id == record_id), None)

    # -- state

    def alive(self) -> list[str]:
        """Names of the nodes that are no longer the processes started (dead, or another pid)."""
        gone = []
        for name, pid in self.pids.items():
            process = self.launcher.process(f'{NS}/{name}')
            if process.pid != pid or process.poll() is not None:
                gone.append(name)
        return gone

    def snapshot(self) -> tuple[Any, ...]:
        """What the nodes hold: the robots' and drive's status, the models, the campaign state."""
        def status(node: str) -> tuple[Any, ...]:
            message: RobotStatus = self.probe.wait_until(lambda: self.status.get(node), 20.0, f'a status of {node}')
            return (message.moving, message.panel, message.hole, message.clamped, message.clamp_force_newton,
                    message.pivot, message.in_contact, message.cutting)

        models = self.call(GprInfo, 'gpr/info', model_name='').models
        with self.lock:
            state = self.states[-1] if self.states else None
        return (status('master_robot'), status('slave_robot'), status('spindle_drive'),
                [(m.model_name, m.ready, m.dataset_size, m.model_version) for m in models],
                None if state is None else (state.state_name, state.campaign_id, state.holes_done))


def problem(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, D))
    return x, 2.0 + 0.1 * np.sin(x[:, 3]) + 0.003 * rng.normal(size=n)


def rendered(depth: float = 2.5) -> np.ndarray:
    top = top_diameter_mm(depth, pilot_diameter_mm=4.8, included_angle_deg=100.0)
    return render_countersink(CAMERA, top_diameter_mm=top, hole_diameter_mm=4.8, offset_mm=(0.1, -0.2),
                              rng=np.random.default_rng(0)).image


@pytest.fixture(scope='module')
def cell(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cell]:
    # One graph for the whole table (its own domain, held for the module): the cases share its start-up.
    with reserve_domain_id() as domain_id:
        yield from _cell(domain_id, tmp_path_factory)


def _cell(ros_domain: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cell]:
    workdir = tmp_path_factory.mktemp('bad_input')
    (workdir / 'gpr').mkdir()
    # A model file of another version of this code, found at start: refused by name until reset.
    np.savez(workdir / 'gpr' / 'model2.gpr.npz', meta=np.array(json.dumps(
        {'format': store.FORMAT, 'format_version': store.FORMAT_VERSION + 1, 'name': 'model2'})))
    base = load_config(CELL_GRAPH)
    extra: dict[str, dict[str, Any]] = {
        'sim_clock': {'real_time_factor': 20.0},
        'gpr': {'data_dir': str(workdir / 'gpr'), 'min_feature_subset': 5, 'max_feature_subset': 10,
                'noise_floor_mm': 0.001},
        'orchestrator': {'initial_dataset_size': 10, 'holes_per_panel': HOLES, 'last_panel': 1,
                         'journal_path': str(workdir / 'journal.jsonl')}}
    nodes = tuple(dataclasses.replace(spec, namespace=NS, respawn=False,
                                      parameters=(*spec.parameters, extra.get(spec.executable, {})))
                  for spec in base.nodes)
    # A probe of its own, closed with the module: the 100 MB image and the dozens of endpoints this
    # table makes go with it.
    with GraphProbe(domain_id=ros_domain, name='bad_input_probe') as probe:
        harness = GraphHarness(probe, workdir=workdir)
        problems: list[str] = []
        try:
            launcher = harness.launch(dataclasses.replace(base, nodes=nodes, namespace=NS))
            for action in ('master_robot/move_to_hole', 'slave_robot/move_to_hole', 'master_robot/clamp',
                           'master_robot/set_pivot', 'spindle_drive/countersink', 'camera/capture',
                           'inspector/inspect'):
                probe.wait_for_action(f'{NS}/{action}', 30.0)
            for service in ('gpr/train', 'orchestrator/start'):
                probe.wait_for_service(f'{NS}/{service}', 30.0)
            cell = Cell(launcher, probe, workdir)
            x, y = problem(20)
            trained = cell.train('model1', [f's{i}' for i in range(20)], x, y)
            assert trained.success, trained.message
            yield cell
            cell.close()
        finally:
            problems = harness.close()
    if problems:
        pytest.fail('\n\n'.join(problems), pytrace=False)


# -- the table: (kind, what sends it and checks its refusal)

def refused(response: Any, *needles: str) -> None:
    assert not response.success, response
    for needle in needles:
        assert needle in response.message, (needle, response.message)


def coded(result: Any, code: int, *needles: str) -> None:
    assert not result.success and result.code == code, (result.code, result.message)
    for needle in needles:
        assert needle in result.message, (needle, result.message)


def invalid(measurement: CountersinkMeasurement, reason: int, needle: str) -> None:
    assert not measurement.valid and measurement.reason_code == reason, (measurement.reason_code, measurement.reason)
    assert needle in measurement.reason, measurement.reason
    assert math.isnan(measurement.depth_mm) or measurement.depth_mm == 0.0  # never a number


def not_valid(features: CutFeatures, needle: str) -> None:
    assert not features.signal_valid, features.quality_issues
    assert any(needle in issue for issue in features.quality_issues), list(features.quality_issues)
    assert all(math.isfinite(v) for v in features.values)


X1 = problem(1, seed=5)[0]
NAN_ROW = X1.copy()
NAN_ROW[0, 4] = math.nan
INF_ROW = X1.copy()
INF_ROW[0, 7] = math.inf
M = Countersink.Result
R = CountersinkMeasurement


def busy_move(cell: Cell) -> None:
    """A second goal while a move runs: BUSY, and the first move ends where it was sent."""
    first = cell.probe.send_goal(MoveToHole, f'{NS}/slave_robot/move_to_hole',
                                 MoveToHole.Goal(panel=1, hole=HOLES + 5), timeout_s=30.0)
    second = cell.act(MoveToHole, 'slave_robot/move_to_hole', panel=1, hole=HOLES + 6)
    done = cell.probe.action_result(first, timeout_s=60.0)
    coded(second, MoveToHole.Result.BUSY)
    assert done.success, done.message
    cell.probe.wait_until(lambda: (cell.status['slave_robot'].panel, cell.status['slave_robot'].hole)
                          == (1, HOLES + 5), 10.0, 'the slave at the hole of the first goal')
    cell.reference = cell.snapshot()  # the legitimate move changed the slave's place


def train_million(cell: Cell) -> None:
    n = 1_000_000
    response = cell.call(GprTrain, 'gpr/train', model_name='model1', sample_ids=[f'm{i}' for i in range(n)],
                         num_features=1, features=[0.0] * n, targets=[2.0] * n, feature_names=['only'])
    refused(response, 'beyond max_dataset_rows')


def truncated_journal(cell: Cell) -> None:
    journal = cell.workdir / 'journal.jsonl'
    journal.write_text(json.dumps({'event': 'campaign', 'campaign_id': 'old', 'holes': [[1, HOLES + 3]]})
                       + '\n{"event": "cut_st')
    # The orchestrator resumes from the complete lines and says what it ignored; the campaign is
    # then aborted (on a hole the last test's campaign does not cut).
    response = cell.call(StartCampaign, 'orchestrator/start', campaign_id='old', resume=True)
    assert response.success and 'cut short by a crash, was ignored' in response.message, response.message
    assert cell.call(Trigger, 'orchestrator/abort').success
    cell.probe.wait_until(lambda: cell.states and cell.states[-1].campaign_id == 'old'
                          and cell.states[-1].state_name in ('ABORTED', 'DONE', 'FAULT'),
                          60.0, 'the resumed campaign aborted')
    assert cell.states[-1].state_name == 'ABORTED', cell.states[-1]
    assert Journal(journal).read()[0]['campaign_id'] == 'old'  # nothing appended onto the cut-short line
    cell.reference = cell.snapshot()


def corrupt_journal(cell: Cell) -> None:
    (cell.workdir / 'journal.jsonl').write_text('{"event": "campaign"\nnot json\n{"event": "x"}\n')
    refused(cell.call(StartCampaign, 'orchestrator/start', resume=True), 'cannot resume', 'line 1')


def blocked_camera_info(k0: float) -> CameraInfo:
    info = camera_info(1600, 1600, CAMERA.mm_per_pixel)
    info.k[0] = info.k[4] = k0
    return info


KINDS: list[tuple[str, Callable[[Cell], None]]] = [
    # gpr service
    ('predict: unknown model', lambda c: refused(c.predict('model9', X1), "unknown model 'model9'")),
    ('predict: wrong feature count', lambda c: refused(c.predict('model1', X1[:, :29]), 'wrong feature count')),
    ('predict: NaN feature', lambda c: refused(c.predict('model1', NAN_ROW), 'non-finite feature values')),
    ('predict: inf feature', lambda c: refused(c.predict('model1', INF_ROW), 'non-finite feature values')),
    ('predict: empty feature array', lambda c: refused(
        c.call(GprPredict, 'gpr/predict', model_name='model1', num_features=D, features=[]), 'no feature rows')),
    ('predict: num_features 0', lambda c: refused(
        c.call(GprPredict, 'gpr/predict', model_name='model1', num_features=0, features=[1.0]), 'num_features is 0')),
    ('predict: values not a whole number of rows', lambda c: refused(
        c.call(GprPredict, 'gpr/predict', model_name='model1', num_features=D, features=[0.0] * (D + 1)),
        'not a whole number of rows')),
    ('predict: feature names differ', lambda c: refused(
        c.predict('model1', X1, feature_names=NAMES[::-1]), 'feature names differ')),
    ('predict: oversized, 20000 rows', lambda c: refused(
        c.predict('model1', np.zeros((20000, D))), 'beyond max_predict_rows')),
    ('predict: model file of another version', lambda c: refused(
        c.predict('model2', X1), f'format version {store.FORMAT_VERSION + 1}, this code reads', 'Reset')),
    ('train: targets and ids of different lengths', lambda c: refused(
        c.call(GprTrain, 'gpr/train', model_name='model1', sample_ids=['n1', 'n2'], num_features=D,
               features=problem(2)[0].ravel().tolist(), targets=[2.0]), '1 targets for 2 sample ids')),
    ('train: duplicate id in the dataset', lambda c: refused(c.train('model1', ['s3'], *problem(1)),
                                                             "duplicate sample id 's3'")),
    ('train: duplicate id in the request', lambda c: refused(c.train('model1', ['d1', 'd1'], *problem(2)),
                                                             "duplicate sample id 'd1'")),
    ('train: empty sample id', lambda c: refused(c.train('model1', [''], *problem(1)), 'an empty sample id')),
    ('train: NaN target', lambda c: refused(c.train('model1', ['n3'], X1, np.array([math.nan])),
                                            'non-finite target')),
    ('train: out-of-range target (2000 mm)', lambda c: refused(c.train('model1', ['n4'], X1, np.array([2000.0])),
                                                               'beyond max_abs_target_mm')),
    ('train: NaN feature', lambda c: refused(c.train('model1', ['n5'], NAN_ROW, np.array([2.0])),
                                             'non-finite feature values')),
    ('train: a request of 10^6 rows', train_million),
    ('train: unknown model', lambda c: refused(c.train('model9', ['n6'], *problem(1)), "unknown model 'model9'")),
    ('info: unknown model', lambda c: refused(c.call(GprInfo, 'gpr/info', model_name='model9'), 'unknown model')),
    ('reset: unknown model', lambda c: refused(c.call(GprReset, 'gpr/reset', model_name='model9'), 'unknown model')),
    # the simulated hardware's actions
    ('move: panel that does not exist', lambda c: coded(
        c.act(MoveToHole, 'master_robot/move_to_hole', panel=99, hole=1), MoveToHole.Result.INVALID_HOLE)),
    ('move: hole 0', lambda c: coded(
        c.act(MoveToHole, 'slave_robot/move_to_hole', panel=1, hole=0), MoveToHole.Result.INVALID_HOLE)),
    ('move: goal sent while another runs', busy_move),
    ('clamp: NaN force', lambda c: coded(c.act(Clamp, 'master_robot/clamp', clamp=True, force_newton=math.nan),
                                         Clamp.Result.FORCE_NOT_REACHED, "outside the foot's")),
    ('clamp: absurd force (1e9 N)', lambda c: coded(
        c.act(Clamp, 'master_robot/clamp', clamp=True, force_newton=1e9), Clamp.Result.FORCE_NOT_REACHED)),
    ('clamp: negative force', lambda c: coded(
        c.act(Clamp, 'master_robot/clamp', clamp=True, force_newton=-500.0), Clamp.Result.FORCE_NOT_REACHED)),
    ('pivot: position that does not exist', lambda c: coded(
        c.act(SetPivot, 'master_robot/set_pivot', position=7), SetPivot.Result.INVALID_POSITION)),
    ('cut: NaN target', lambda c: coded(c.act(Countersink, 'spindle_drive/countersink', record_id='x', panel=1,
                                              hole=1, cut=1, target_depth_mm=math.nan), M.TARGET_OUT_OF_LIMITS)),
    ('cut: unsafe target (25 mm)', lambda c: coded(c.act(
        Countersink, 'spindle_drive/countersink', record_id='x', panel=1, hole=1, cut=1, target_depth_mm=25.0),
        M.TARGET_OUT_OF_LIMITS, 'outside the soft limits')),
    ('cut: negative target', lambda c: coded(c.act(
        Countersink, 'spindle_drive/countersink', record_id='x', panel=1, hole=1, cut=1, target_depth_mm=-1.0),
        M.TARGET_OUT_OF_LIMITS)),
    ('cut: panel not clamped', lambda c: coded(c.act(
        Countersink, 'spindle_drive/countersink', record_id='x', panel=1, hole=1, cut=1, target_depth_mm=2.0),
        M.NOT_CLAMPED)),
    ('capture: pivot not at the camera', lambda c: coded(
        c.act(Capture, 'camera/capture', record_id='x'), Capture.Result.PIVOT_NOT_IN_CAMERA)),
    ('inspect: infinite timeout', lambda c: refused(c.act(Inspect, 'inspector/inspect', record_id='x',
                                                          timeout_s=math.inf), 'timeout_s inf')),
    ('inspect: negative timeout', lambda c: refused(c.act(Inspect, 'inspector/inspect', record_id='x',
                                                          timeout_s=-3.0), 'timeout_s -3.0')),
    # parameters set at run time
    ('parameter: negative speed', lambda c: assert_refused_parameter(c.set_parameter(
        'master_robot', 'speed_mm_per_s', ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-100.0)))),
    ('parameter: absurd real-time factor', lambda c: assert_refused_parameter(c.set_parameter(
        'sim_clock', 'real_time_factor', ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1e9)))),
    ('parameter: wrong type', lambda c: assert_refused_parameter(c.set_parameter(
        'spindle_drive', 'max_target_depth_mm', ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                               string_value='deep')))),
    ('parameter: read-only at run time', lambda c: assert_refused_parameter(c.set_parameter(
        'gpr', 'min_fit_samples', ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=3)))),
    # images on camera/image
    ('image: wrong encoding', lambda c: invalid(c.send_image(np.zeros((64, 64, 3), np.uint8), encoding='rgb8'),
                                                R.REASON_BAD_ENCODING, "'rgb8' is not mono8")),
    ('image: zero size', lambda c: invalid(c.send_image(np.zeros((0, 0), np.uint8)), R.REASON_SIZE_MISMATCH,
                                           '0 x 0')),
    ('image: step smaller than the width', lambda c: invalid(
        c.send_image(np.zeros((64, 64), np.uint8), step=32), R.REASON_SIZE_MISMATCH, 'with step 32')),
    ('image: fewer bytes than height x step', lambda c: invalid(
        c.send_image(np.zeros((64, 64), np.uint8), data=bytes(100)), R.REASON_SIZE_MISMATCH, 'got 100')),
    ('image: 100 MB', lambda c: invalid(
        c.send_image(np.zeros((10_000, 10_000), np.uint8), timeout_s=60.0), R.REASON_SIZE_MISMATCH,
        'more than max_image_bytes')),
    ('image: no CameraInfo', lambda c: invalid(c.send_image(rendered(), info=False), R.REASON_BAD_SCALE,
                                               'no CameraInfo')),
    ('image: CameraInfo of zero focal length', lambda c: invalid(
        c.send_image(rendered(), info=blocked_camera_info(0.0)), R.REASON_BAD_SCALE, 'missing or outside')),
    ('image: CameraInfo of NaN focal length', lambda c: invalid(
        c.send_image(rendered(), info=blocked_camera_info(math.nan)), R.REASON_BAD_SCALE, 'missing or outside')),
    ('image: absurd scale (1 px per mm)', lambda c: invalid(
        c.send_image(rendered(), info=blocked_camera_info(1.0)), R.REASON_BAD_SCALE, 'outside')),
    ('image: the other contrast polarity (ring light)', lambda c: invalid(
        c.send_image(255 - rendered()), R.REASON_NO_HOLE, 'inverted contrast')),
    ('image: blank', lambda c: invalid(c.send_image(np.full((256, 256), 128, np.uint8)), R.REASON_BLANK, 'blank')),
    ('image: saturated', lambda c: invalid(c.send_image(np.clip(rendered() * 3.0, 0, 255).astype(np.uint8)),
                                           R.REASON_SATURATED, 'saturated')),
    # sample blocks on daq/*
    ('block: NaN samples', lambda c: not_valid(c.send_record({'data': [math.nan] * 64}),
                                               'refused: 64 non-finite samples')),
    ('block: sample rate 0', lambda c: not_valid(c.send_record({'sample_rate_hz': 0.0}), 'refused: sample rate 0.0')),
    ('block: sample rate differs within a channel', lambda c: not_valid(
        c.send_record({'sample_rate_hz': 2000.0}, channel='encoder'), "the channel's earlier blocks 1000 Hz")),
    ('block: absurd sample index (10^15)', lambda c: not_valid(
        c.send_record({'first_sample_index': 10**15}), 'beyond the longest record')),
    # the orchestrator's services
    ('start: first panel after the last', lambda c: refused(
        c.call(StartCampaign, 'orchestrator/start', first_panel=5, last_panel=2), 'need 1 <= first_panel')),
    ('start: campaign id with a path in it', lambda c: refused(
        c.call(StartCampaign, 'orchestrator/start', campaign_id='../etc'), 'letters, digits')),
    ('start: resume with a journal truncated mid-line', truncated_journal),
    ('start: resume with a corrupt journal line', corrupt_journal),
    ('pause: no campaign running', lambda c: refused(c.call(Trigger, 'orchestrator/pause'), 'no campaign')),
    ('resume: not paused', lambda c: refused(c.call(Trigger, 'orchestrator/resume'), 'not paused')),
]


def assert_refused_parameter(result: Any) -> None:
    assert not result.successful and result.reason, result


@pytest.mark.parametrize('send', [k[1] for k in KINDS], ids=[k[0] for k in KINDS])
def test_bad_input_is_refused_by_name_and_changes_nothing(cell: Cell, send: Callable[[Cell], None]) -> None:
    cell.reference = cell.snapshot()
    send(cell)
    assert not cell.alive(), f'{cell.alive()} died of it'
    assert cell.snapshot() == cell.reference


def test_the_cell_still_runs_a_campaign_after_all_of_it(cell: Cell) -> None:
    assert len(KINDS) >= 40
    for model in ('model1', 'model2'):
        assert cell.call(GprReset, 'gpr/reset', model_name=model).success
    for robot in ('master_robot', 'slave_robot'):
        assert cell.act(MoveToHole, f'{robot}/move_to_hole', panel=1, hole=HOLES + 1).success
    with cell.lock:
        cell.records.clear()
    started = cell.call(StartCampaign, 'orchestrator/start', campaign_id='after', first_panel=1, last_panel=1)
    assert started.success, started.message
    final = cell.probe.wait_until(
        lambda: next((s for s in cell.states[-1:] if s.campaign_id == 'after'
                      and s.state_name in ('DONE', 'FAULT', 'ABORTED')), None), 300.0, 'the campaign ended')
    assert final is not None and final.state_name == 'DONE', final
    cell.probe.wait_until(lambda: len(cell.records) >= HOLES, 10.0, 'every hole record')
    assert sorted(r.hole for r in cell.records) == list(range(1, HOLES + 1))
    assert all(cut.inspected for r in cell.records for cut in r.cuts[:2])  # the initial phase: all measured
    assert not cell.alive()
    status = cell.probe.latest(GprStatus, f'{NS}/gpr/model2/status')
    assert 'not a readable' not in status.message and 'format version' not in status.message


# -- files and the command line: exit 2, a message naming what is wrong, nothing written

SCENARIO_UNKNOWN_KEY = 'errors:\n  no_such_term_mm: 0.1\n'
SCENARIO_OUT_OF_RANGE = 'layout:\n  panels: 1000\n'


def bag_with(tmp_path: Path, spoil: str) -> Path:
    """A small bag of several chunks, one data file deleted or one chunk's bytes overwritten."""
    from rclpy.serialization import serialize_message  # noqa: PLC0415
    from std_msgs.msg import String  # noqa: PLC0415

    from cell_bag.layout import TopicInfo  # noqa: PLC0415
    from cell_bag.writer import BagWriter  # noqa: PLC0415

    bag = tmp_path / 'bag'
    with BagWriter(bag, chunk_size=1_000, max_bagfile_size=4_000 if spoil == 'missing' else 0) as writer:
        writer.add_topic(TopicInfo('/text', 'std_msgs/msg/String'))
        for i in range(60):
            writer.write('/text', serialize_message(String(data=f'message {i:03d} ' * 8)), 1_000_000_000 + i)
    files = sorted(bag.glob('*.mcap'))
    if spoil == 'missing':
        files[1].unlink()
    else:
        data = bytearray(files[0].read_bytes())
        middle = len(data) // 2
        data[middle:middle + 40] = bytes(40)
        files[0].write_bytes(bytes(data))
    return bag


def corrupt_bag(tmp_path: Path) -> tuple[list[str], str]:
    bag = bag_with(tmp_path, 'corrupt')
    return ['bag', 'play', str(bag)], 'crc validation failed in Chunk'


CLI_KINDS: list[tuple[str, Callable[[Path], tuple[list[str], str]]]] = [
    ('run: NaN threshold', lambda t: (['run', '--theta1', 'nan', '-o', str(t / 'out')], '--theta1 and --theta2')),
    ('run: negative real-time factor', lambda t: (['run', '--rtf', '-1', '-o', str(t / 'out')], '--rtf must be')),
    ('run: no panels', lambda t: (['run', '--panels', '0', '-o', str(t / 'out')], '--panels and --first-panel')),
    ('run: scenario file not YAML', lambda t: (
        ['run', '--scenario', str(write(t / 's.yaml', 'layout: [1, 2\n')), '-o', str(t / 'out')], '--scenario')),
    ('run: scenario with an unknown term', lambda t: (
        ['run', '--scenario', str(write(t / 's.yaml', SCENARIO_UNKNOWN_KEY)), '-o', str(t / 'out')],
        'no_such_term_mm')),
    ('run: scenario value out of range', lambda t: (
        ['run', '--scenario', str(write(t / 's.yaml', SCENARIO_OUT_OF_RANGE)), '-o', str(t / 'out')], 'panels')),
    ('run: resume a folder that is no run', lambda t: (['run', '--resume', str(t)], str(t))),
    ('run: a camera too small for the deepest countersink', lambda t: (
        ['run', '--scenario', str(write(t / 's.yaml', 'camera: {width_px: 1200}\n')), '-o', str(t / 'out')],
        'cannot hold the deepest countersink')),
    ('run: -o at a file', lambda t: (['run', '-o', str(write(t / 'f.txt', 'x'))], 'exists and is not a folder')),
    ('run: -o inside a file', lambda t: (['run', '-o', str(write(t / 'f.txt', 'x') / 'run')],
                                         'cannot make the run folder')),
    ('run: scenario not text', lambda t: (['run', '--scenario', str(write_bytes(t / 's.yaml')), '-o', str(t / 'out')],
                                          'is not UTF-8 text')),
    ('run: graph config not text', lambda t: (['run', '--config', str(write_bytes(t / 'c.yaml')), '-o',
                                               str(t / 'out')], 'is not UTF-8 text')),
    ('launch: parameter file not text', lambda t: (
        ['launch', '--check', '--params-file', str(write_bytes(t / 'p.yaml')), CELL_GRAPH], 'is not UTF-8 text')),
    ('launch: a folder for the config', lambda t: (['launch', '--check', str(t)], 'is a folder, not a file')),
    ('launch: parameter file not YAML', lambda t: (
        ['launch', '--check', '--params-file', str(write(t / 'p.yaml', 'a: {b\n')), CELL_GRAPH], 'is not valid YAML')),
    ('launch: parameter file without ros__parameters', lambda t: (
        ['launch', '--check', '--params-file', str(write(t / 'p.yaml', '/cell/gpr: {seed: 3}\n')),
         CELL_GRAPH], 'has no "ros__parameters" mapping')),
    ('bag: a data file missing', lambda t: (['bag', 'info', str(bag_with(t, 'missing'))], '_1.mcap missing')),
    ('bag: a corrupt chunk', corrupt_bag),
    ('bag: metadata.yaml not YAML', lambda t: (['bag', 'info', str(broken_metadata(t))], 'unreadable')),
]


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def write_bytes(path: Path) -> Path:
    """A file that is no text: an MCAP file's magic and binary, as a bag's data file passed by mistake."""
    path.write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)))
    return path


def broken_metadata(tmp_path: Path) -> Path:
    bag = bag_with(tmp_path, 'missing')
    (bag / 'metadata.yaml').write_text('{{{ not yaml')
    return bag


@pytest.mark.parametrize('kind', [k[1] for k in CLI_KINDS], ids=[k[0] for k in CLI_KINDS])
def test_bad_files_and_options_exit_2_naming_what_is_wrong(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: Callable[[Path], tuple[list[str], str]]) -> None:
    from cell_campaign import cli  # noqa: PLC0415

    arguments, needle = kind(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob('*'))
    code = cli.main(arguments)
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE and err.startswith('cell: error: ') and needle in err, (code, err)
    assert sorted(p.name for p in tmp_path.rglob('*')) == before  # nothing written, nothing moved


def test_recover_keeps_every_intact_chunk_around_a_corrupt_one(tmp_path: Path) -> None:
    from cell_bag.reader import BagReader  # noqa: PLC0415
    from cell_bag.recover import recover  # noqa: PLC0415

    bag = bag_with(tmp_path, 'corrupt')
    report = recover(bag)
    (_, kept, chunks, lost, corrupt), = report.files
    assert corrupt == 1 and lost == 0 and 0 < 60 - kept <= 60 // chunks + 2, report.summary()
    assert sum(1 for _ in BagReader(bag).messages()) == kept
