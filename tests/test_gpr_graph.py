"""The gpr node through the graph: every service, the latched status, bad requests, one model
training while the other predicts, a killed node restarted from its files, a corrupt file."""

from __future__ import annotations

import itertools
import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cell_msgs.msg import GprStatus
from cell_msgs.srv import GprInfo, GprPredict, GprReset, GprTrain

from cell_bringup.errors import GraphTimeoutError
from cell_bringup.graph import GraphProbe
from cell_bringup.process import NodeProcess
from cell_bringup.testing import GraphHarness
from cell_common.calls import PeerLostError

NAMESPACES = itertools.count(1)
D = 30
NAMES = [f'feature_{i:02d}' for i in range(D)]


def problem(n: int, seed: int = 0, d: int = D) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, d))
    return x, 2.0 + 0.1 * np.sin(x[:, 3]) + 0.05 * np.sin(x[:, 11]) + 0.003 * rng.normal(size=n)


class Gpr:
    """A gpr node in its own namespace and data directory, and calls to it."""

    def __init__(self, graph: GraphHarness, data_dir: Path, namespace: str | None = None) -> None:
        self.graph, self.data_dir = graph, data_dir
        self.namespace = namespace or f'/gpr_test{next(NAMESPACES)}'
        self.process = self.start()

    def start(self) -> NodeProcess:
        return self.graph.start_node('gpr_service', 'gpr', namespace=self.namespace, parameters=[{
            'data_dir': str(self.data_dir), 'min_feature_subset': 5, 'max_feature_subset': 10,
            # The synthetic problem's gauge is 3 um good and its depth hangs on two features of ten.
            'noise_floor_mm': 0.001, 'working_kernel': 'ard', 'predict_wait_s': 2.0}])

    @property
    def probe(self) -> GraphProbe:
        return self.graph.probe

    def call(self, service: Any, verb: str, timeout_s: float = 30.0, **fields: Any) -> Any:
        # Retried as a client of a restarted server must be: the first request can be lost in
        # discovery, and a SIGKILLed server stays listed until its lease ends (20 s), so a call can
        # see the new one appear (PeerLostError) and then the dead one vanish (PeerLostError again).
        attempts = 3
        for attempt in range(attempts):
            try:
                return self.probe.call(service, f'{self.namespace}/gpr/{verb}', service.Request(**fields),
                                       timeout_s=timeout_s if attempt else min(timeout_s, 10.0))
            except (GraphTimeoutError, PeerLostError):
                if attempt == attempts - 1:
                    raise
        raise AssertionError('unreachable')

    def train(self, model: str, ids: list[str], x: np.ndarray, y: np.ndarray, **extra: Any) -> GprTrain.Response:
        return self.call(GprTrain, 'train', model_name=model, sample_ids=ids, num_features=x.shape[-1],
                         features=x.ravel().tolist(), targets=np.atleast_1d(y).tolist(),
                         feature_names=extra.pop('feature_names', NAMES), **extra)

    def predict(self, model: str, x: np.ndarray, **extra: Any) -> GprPredict.Response:
        return self.call(GprPredict, 'predict', model_name=model, num_features=x.shape[-1],
                         features=np.asarray(x).ravel().tolist(), **extra)


@pytest.fixture
def gpr(graph: GraphHarness, tmp_path: Path) -> Gpr:
    return Gpr(graph, tmp_path / 'models')


def test_train_predict_info_and_status(gpr: Gpr) -> None:
    x, y = problem(43)
    trained = gpr.train('model1', [f'p1_h{i}_c1' for i in range(43)], x, y)
    assert trained.success, trained.message
    assert trained.dataset_size == 43 and trained.model_version == 1
    assert 5 <= len(trained.selected_features) <= 10 and {'feature_03', 'feature_11'} <= set(trained.selected_features)
    assert trained.fit_time_s > 0 and np.isfinite(trained.log_marginal_likelihood)

    rows, truth = problem(5, seed=7)
    predicted = gpr.predict('model1', rows)
    assert predicted.success, predicted.message
    assert len(predicted.mean) == len(predicted.std_f) == len(predicted.std_y) == 5
    assert predicted.dataset_size == 43 and predicted.model_version == 1
    assert np.max(np.abs(np.array(predicted.mean) - truth)) < 0.05
    assert np.all(np.array(predicted.std_y) > np.array(predicted.std_f))

    info = gpr.call(GprInfo, 'info', model_name='')
    assert info.success and [m.model_name for m in info.models] == ['model1', 'model2']
    assert info.models[0].ready and info.models[0].dataset_size == 43 and not info.models[1].ready
    status = gpr.probe.latest(GprStatus, f'{gpr.namespace}/gpr/model1/status')
    assert status.ready and status.model_version == 1 and status.dataset_size == 43 and not status.fitting
    assert list(status.selected_features) == list(trained.selected_features)
    assert 'cold fit of 43 rows' in status.message
    assert status.last_fit_stamp.sec > 0 and status.noise_std >= 0.001 * (1 - 1e-9)
    assert (gpr.data_dir / 'model1.gpr.npz').exists()

    deferred = gpr.train('model1', ['p2_h0_c1'], *problem(1, seed=3), defer_fit=True)
    assert deferred.success and deferred.dataset_size == 44 and deferred.model_version == 1
    again = gpr.predict('model1', rows)
    assert again.dataset_size == 43 and again.mean == predicted.mean  # answered by the same fit

    reset = gpr.call(GprReset, 'reset', model_name='model1')
    assert reset.success and 'moved to' in reset.message
    assert not gpr.predict('model1', rows).success
    assert not (gpr.data_dir / 'model1.gpr.npz').exists()
    assert list(gpr.data_dir.glob('model1.gpr.npz.reset-*'))


def test_bad_requests_get_a_reason_and_change_nothing(gpr: Gpr) -> None:
    x, y = problem(20)
    assert 'not been fitted yet' in gpr.predict('model1', x[:1]).message
    few = gpr.train('model1', ['a', 'b'], x[:2], y[:2])
    assert not few.success and 'too few samples to fit: 2 < min_fit_samples 10' in few.message
    assert gpr.train('model1', [f's{i}' for i in range(20)], x, y).success
    nan_row = x[:1].copy()
    nan_row[0, 4] = np.nan
    cases = {
        'unknown model': gpr.predict('model9', x[:1]),
        'wrong feature count': gpr.predict('model1', x[:1, :29]),
        'non-finite feature values': gpr.predict('model1', nan_row),
        'no feature rows': gpr.call(GprPredict, 'predict', model_name='model1', num_features=D, features=[]),
        'not a whole number of rows': gpr.call(GprPredict, 'predict', model_name='model1', num_features=D,
                                               features=[0.0] * 31),
        'feature names differ': gpr.predict('model1', x[:1], feature_names=NAMES[::-1]),
        'duplicate sample id': gpr.train('model1', ['s3'], x[:1], y[:1]),
        'targets for': gpr.call(GprTrain, 'train', model_name='model1', sample_ids=['n1', 'n2'], num_features=D,
                                features=x[:2].ravel().tolist(), targets=[2.0]),
        'non-finite target': gpr.train('model1', ['n3'], x[:1], np.array([np.inf])),
        'unknown model ': gpr.train('model9', ['n4'], x[:1], y[:1]),
        'unknown model  ': gpr.call(GprInfo, 'info', model_name='model9'),
        'unknown model   ': gpr.call(GprReset, 'reset', model_name='model9'),
    }
    for expected, response in cases.items():
        assert not response.success and expected.strip() in response.message, (expected, response.message)
    info = gpr.call(GprInfo, 'info', model_name='model1')
    assert info.models[0].dataset_size == 20 and info.models[0].model_version == 1


def test_training_one_model_does_not_block_predictions_of_the_other(gpr: Gpr) -> None:
    x, y = problem(20)
    assert gpr.train('model1', [f's{i}' for i in range(20)], x, y).success
    big_x, big_y = problem(150, seed=1, d=230)
    names = [f'f{i}' for i in range(230)]
    result: dict[str, Any] = {}

    def train_model2() -> None:
        result['response'] = gpr.train('model2', [f'b{i}' for i in range(150)], big_x, big_y, feature_names=names,
                                       timeout_s=120.0)
        result['done'] = time.monotonic()

    gpr.predict('model1', x[:1])  # the client exists before the threads share it
    worker = threading.Thread(target=train_model2)
    worker.start()
    gpr.probe.wait_until(lambda: gpr.probe.call(GprInfo, f'{gpr.namespace}/gpr/info',
                                                GprInfo.Request(model_name='model2')).models[0].fitting,
                         10.0, 'model2 is fitting')
    latencies = []
    while 'done' not in result and len(latencies) < 200:
        began = time.monotonic()
        answer = gpr.predict('model1', x[:1])
        latencies.append(time.monotonic() - began)
        assert answer.success, answer.message
    worker.join(130.0)
    assert result['response'].success, result['response'].message
    assert len(latencies) >= 3, 'model2 fitted too fast to test anything'
    assert max(latencies) < 1.0, latencies  # answered while model2's cold fit of 150 x 230 ran


def test_a_killed_node_restarts_from_its_files_and_answers_exactly_as_before(gpr: Gpr) -> None:
    x, y = problem(30)
    assert gpr.train('model1', [f's{i}' for i in range(25)], x[:25], y[:25]).success
    assert gpr.train('model1', [f's{i}' for i in range(25, 30)], x[25:], y[25:], defer_fit=True).success
    rows = problem(6, seed=11)[0]
    before = gpr.predict('model1', rows)
    gpr.process.send_signal(signal.SIGKILL)
    assert gpr.process.wait(10.0) is not None
    gpr.graph.stop(gpr.process)
    gpr.process = gpr.start()
    after = gpr.predict('model1', rows)
    assert after.success, after.message
    # The same numbers, to rounding: the restarted process's arrays sit at other addresses, and
    # torch's MKL rounds differently with the alignment on some CPUs (an AMD EPYC: one std 3e-14
    # off, relative; MKL_CBWR=AUTO fixed that but made whole campaigns differ run to run).
    for now, was in ((after.mean, before.mean), (after.std_f, before.std_f), (after.std_y, before.std_y)):
        assert list(now) == pytest.approx(list(was), rel=1e-12, abs=0.0)
    assert (after.model_version, after.dataset_size) == (1, 25)
    info = gpr.call(GprInfo, 'info', model_name='model1')
    assert info.models[0].dataset_size == 30 and 'reloaded from' in info.models[0].message


def test_a_corrupt_file_is_reported_until_reset(graph: GraphHarness, tmp_path: Path) -> None:
    data_dir = tmp_path / 'models'
    data_dir.mkdir()
    (data_dir / 'model2.gpr.npz').write_bytes(b'PK\x03\x04 this is not a model')
    gpr = Gpr(graph, data_dir)
    refused = gpr.predict('model2', np.zeros((1, D)))
    assert not refused.success and 'not a readable model file' in refused.message and 'Reset' in refused.message
    status = gpr.probe.latest(GprStatus, f'{gpr.namespace}/gpr/model2/status')
    assert not status.ready and 'not a readable model file' in status.message
    x, y = problem(12)
    assert not gpr.train('model2', [f's{i}' for i in range(12)], x, y).success
    assert gpr.train('model1', [f's{i}' for i in range(12)], x, y).success  # the other model is fine
    reset = gpr.call(GprReset, 'reset', model_name='model2')
    assert reset.success and 'unusable' in reset.message
    assert list(data_dir.glob('model2.gpr.npz.unusable-*'))
    assert gpr.train('model2', [f's{i}' for i in range(12)], x, y).success
