"""A cold fit's calibration folds in worker processes: the same fit as in the node's own process,
a worker that dies costs only time, and a worker never outlives its node."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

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


class Counting(Executor):
    """A pool that keeps the futures of what it was given."""

    def __init__(self, pool: Executor) -> None:
        self.pool, self.futures = pool, []  # type: ignore[var-annotated]

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        future = self.pool.submit(fn, *args, **kwargs)
        self.futures.append(future)
        return future


def fit_with(pool: Executor | None) -> GprModel:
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
    pool.submit(os.getpid).result(timeout=60)  # the worker is up
    alone = fit_with(None)
    assert alone.last_report is not None and alone.last_report.cold and alone.state.cv_count
    counting = Counting(pool)
    same_fit(fit_with(counting), alone)
    assert len(counting.futures) == CONFIG.calibration_folds
    # The pool hands its worker a fold and the next one at once: those two at least ran there.
    assert sum(f.done() and not f.cancelled() for f in counting.futures) >= 2


def test_a_worker_that_dies_costs_only_time() -> None:
    told: list[str] = []
    broken = make_fit_pool(1, threads=1, on_restart=told.append)
    assert broken is not None
    worker = broken.submit(os.getpid).result(timeout=60)
    os.kill(worker, signal.SIGKILL)
    time.sleep(0.5)
    same_fit(fit_with(broken), fit_with(None))  # a broken pool: started again, the same fit
    assert broken.restarts == 1 and len(told) == 1 and 'a fit worker died' in told[0]
    assert broken.submit(os.getpid).result(timeout=60) != worker
    broken.shutdown()
    same_fit(fit_with(broken), fit_with(None))  # one shut down: every fold here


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
        try:
            with open(f'/proc/{worker}/stat') as stat:
                if stat.read().rsplit(')', 1)[1].split()[0] == 'Z':  # ended, not yet reaped
                    break
        except FileNotFoundError:  # reaped meanwhile
            break
        time.sleep(0.1)
    else:
        if os.path.exists(f'/proc/{worker}'):
            os.kill(worker, signal.SIGKILL)
            pytest.fail(f'the worker {worker} outlived its node by 10 s')
