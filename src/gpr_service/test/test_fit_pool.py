"""A cold fit's calibration folds in worker processes: the same fit as in the node's own process,
a worker that dies costs only time, and a worker never outlives its node."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from gpr_service.fit_pool import make_fit_pool, warm_up
from gpr_service.model import GprConfig, GprModel

CONFIG = GprConfig(min_feature_subset=5, max_feature_subset=10, noise_floor_mm=0.001,
                   variance_scale_prior_rows=0.0)


def problem(n: int = 40, d: int = 20) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(4)
    x = rng.normal(size=(n, d))
    return x, 2.0 + 0.1 * np.sin(x[:, 3]) + 0.05 * x[:, 7] + 0.005 * rng.normal(size=n)


def fit_with(pool: ProcessPoolExecutor | None) -> GprModel:
    x, y = problem()
    model = GprModel('m', CONFIG)
    model.pool = pool
    model.train([f's{i}' for i in range(len(y))], x, y, [f'f{i}' for i in range(x.shape[1])])
    return model


@pytest.fixture(scope='module')
def pool() -> ProcessPoolExecutor:
    made = make_fit_pool(1, threads=1)
    assert made is not None
    yield made
    made.shutdown(cancel_futures=True)


def same_fit(a: GprModel, b: GprModel) -> None:
    assert a.state.cv_count == b.state.cv_count == len(a.y)
    assert a.state.cv_squares == b.state.cv_squares  # bit for bit
    assert a.state.variance_scale == b.state.variance_scale
    x, _ = problem()
    for got, want in zip(a.fitted.predict(x[:7] + 0.3), b.fitted.predict(x[:7] + 0.3), strict=True):
        assert np.array_equal(got, want)


def test_folds_in_a_worker_give_the_fit_of_the_nodes_own_process(pool: ProcessPoolExecutor) -> None:
    assert make_fit_pool(0, threads=1) is None
    warm_up(pool)
    alone = fit_with(None)
    assert alone.last_report is not None and alone.last_report.cold and alone.state.cv_count
    same_fit(fit_with(pool), alone)


def test_a_worker_that_dies_costs_only_time(pool: ProcessPoolExecutor) -> None:
    broken = make_fit_pool(1, threads=1)
    assert broken is not None
    worker = broken.submit(os.getpid).result(timeout=60)
    os.kill(worker, signal.SIGKILL)
    time.sleep(0.5)
    same_fit(fit_with(broken), fit_with(None))  # a broken pool: every fold here
    broken.shutdown()
    same_fit(fit_with(broken), fit_with(None))  # one shut down: likewise


def test_a_worker_ends_when_its_node_is_killed(tmp_path) -> None:  # type: ignore[no-untyped-def]
    script = tmp_path / 'node.py'
    script.write_text(textwrap.dedent('''
        import os, sys, time
        from gpr_service.fit_pool import make_fit_pool
        if __name__ == '__main__':
            pool = make_fit_pool(1, threads=1)
            print(pool.submit(os.getpid).result(timeout=60), flush=True)
            time.sleep(600)
    '''))
    node = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(node.stdout.readline())
    finally:
        node.kill()
        node.wait(10)
        node.stdout.close()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and os.path.exists(f'/proc/{worker}'):
        with open(f'/proc/{worker}/stat') as stat:
            if stat.read().rsplit(')', 1)[1].split()[0] == 'Z':  # ended, not yet reaped
                break
        time.sleep(0.1)
    else:
        if os.path.exists(f'/proc/{worker}'):
            os.kill(worker, signal.SIGKILL)
            pytest.fail(f'the worker {worker} outlived its node by 10 s')
