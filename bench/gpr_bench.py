"""Benchmark of the GPR models. Prints its figures; the last line is one JSON object.

Data: the simulated cell's first cuts (cell_campaign.process_study: the process model, the DAQ's
signal synthesis and the feature extractor, no ROS): the 370 features of each cut and its label as
Model 1 learns it, the camera's depth (the gauge's reading) less the commanded target. The training
stream is 300 usable holes of the campaign of seed 0, in order; the 200 held out are the first
usable holes of seed 1's campaign (another scenario seed: other panel offsets and random draws).

- ours (gpr_service.model, one thread as the node runs): the dataset grown one labelled row at a
  time from 43 to 300, a Train after each (table 2, lines 12-13), twice: with the fast schedule
  (``FAST``, GprConfig's defaults: features re-selected every 25 rows, the working model's
  hyperparameters every 4, the posterior of every row in between) and with the baseline
  (``BASELINE``: everything at every row, as table 2 reads) -> time of the warm refits (p50, p95,
  max), of the cold fits and of one cold fit of all 300 rows; held-out RMSE, NLPD
  (with std_y) and +-2 std_y coverage at 300 rows, of both; in-process predict time of one row;
- the ROS service: a ``gpr`` node in its own ROS domain, trained with the same 300 rows, then
  200 Predict calls of one row each -> round trip time;
- scikit-learn's GaussianProcessRegressor (ConstantKernel x RBF with one lengthscale per feature + WhiteKernel,
  normalize_y, L-BFGS-B, no restarts, one thread) on the same z-scored rows, fitted at a few sizes
  (``--sklearn-sizes``, default 43, 100, 200: on one thread a fit at 100 rows takes 40 s, at 300
  rows some 20 minutes) in a second process while ours
  grows, on the other core. Both models' held-out figures are printed at every one of those sizes.

JSON: refit_ms_p50, refit_ms_p95, refit_ms_max (warm refits), cold_fits, cold_fit_s_max, cold_fit_s_at_300 (the fast
schedule, while scikit-learn runs on the other core; the same with a baseline_ prefix for the baseline, and
baseline_heldout_*), cold_fit_s_at_300_alone and cold_fit_s_at_300_one_worker (the other core free: in one
process, and with the calibration folds in a worker process as the node runs them), predict_ms_p50,
predict_rtt_ms_p50, predict_rtt_ms_p95, heldout_rmse, heldout_rmse_constant (the training labels'
mean, a model that learns nothing), heldout_nlpd, heldout_coverage_2sigma, sklearn_fit_ms_p50,
sklearn_heldout_rmse, sklearn_heldout_nlpd (at the largest sklearn size) with ours at that size
(heldout_rmse_at_sklearn_size, heldout_nlpd_at_sklearn_size), sklearn_sizes,
speedup_vs_sklearn (sklearn fit p50 / our refit p50).

Run: tools/in_workspace.sh python bench/gpr_bench.py [--sklearn-sizes 43,100,200] [--no-ros]
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import tempfile
import time
import warnings
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np
from cell_msgs.srv import GprPredict, GprTrain
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from tqdm import tqdm

from cell_bringup.config import make_node_spec
from cell_bringup.graph import GraphProbe
from cell_bringup.process import NodeProcess
from cell_bringup.testing import reserve_domain_id
from cell_campaign.process_study import simulate_campaign
from cell_sim.scenario import load_scenario
from gpr_service.fit_pool import make_fit_pool, warm_up
from gpr_service.model import GprConfig, GprModel, Prediction, limit_threads
from orchestrator.features import feature_names

ROWS, HELD_OUT, INITIAL = 300, 200, 43
FEATURES = len(feature_names())


def make_data() -> tuple[np.ndarray, np.ndarray]:
    """(features, label) of ROWS + HELD_OUT first cuts of the simulated cell, see the module docstring."""
    rows = []
    for seed in (0, 1):
        scenario = load_scenario(overrides={'seed': seed})
        holes = [h for h in simulate_campaign(scenario, seed=seed) if h.usable]
        rows.append(([h.cuts[0].features for h in holes],
                     [h.cuts[0].gauge_depth_mm - h.cuts[0].outcome.target_mm for h in holes]))
    x = np.array(rows[0][0][:ROWS] + rows[1][0][:HELD_OUT])
    y = np.array(rows[0][1][:ROWS] + rows[1][1][:HELD_OUT])
    return x, y


def nlpd(y: np.ndarray, mean: np.ndarray, std: np.ndarray) -> float:
    return float(np.mean(0.5 * np.log(2 * math.pi * std**2) + (y - mean) ** 2 / (2 * std**2)))


def sklearn_fits(x: np.ndarray, y: np.ndarray, x_test: np.ndarray, sizes: list[int]) -> list[dict[str, float]]:
    """Fit scikit-learn's GPR at each size on the first rows (one thread); time and held-out figures."""
    warnings.filterwarnings('ignore', category=ConvergenceWarning)  # lengthscales at their bounds: expected
    limit_threads(1)
    results = []
    for size in sizes:
        mean, std = x[:size].mean(0), np.where(x[:size].std(0) > 0, x[:size].std(0), 1.0)
        kernel = ConstantKernel(1.0) * RBF(np.full(x.shape[1], math.sqrt(x.shape[1]))) + WhiteKernel(0.1)
        began = time.perf_counter()
        model = GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=0, random_state=0)
        model.fit((x[:size] - mean) / std, y[:size])
        seconds = time.perf_counter() - began
        predicted, sigma = model.predict((x_test - mean) / std, return_std=True)
        results.append({'size': size, 'fit_ms': seconds * 1e3, 'predicted': predicted.tolist(), 'std': sigma.tolist()})
    return results


def ros_round_trip(x: np.ndarray, y: np.ndarray, calls: int = 200) -> list[float]:
    """Round trip times (s) of one-row Predict calls to a real gpr node trained on (x, y)."""
    names = [f'f{i:03d}' for i in range(x.shape[1])]
    with tempfile.TemporaryDirectory(prefix='gpr-bench-') as work, reserve_domain_id() as domain, \
            GraphProbe(domain_id=domain, name='gpr_bench') as probe:
        spec = make_node_spec({'package': 'gpr_service', 'executable': 'gpr',
                               'parameters': [{'data_dir': str(Path(work) / 'models')}]}, namespace='/bench')
        process = NodeProcess(spec, parameter_dir=Path(work))
        process.start()
        try:
            probe.wait_for_nodes({spec.full_name}, 30.0)
            trained = probe.call(GprTrain, '/bench/gpr/train', GprTrain.Request(
                model_name='model1', sample_ids=[f's{i}' for i in range(len(y))], num_features=x.shape[1],
                features=x.ravel().tolist(), targets=y.tolist(), feature_names=names), timeout_s=600.0)
            if not trained.success:
                raise RuntimeError(trained.message)
            times = []
            for row in tqdm(x[:calls], desc='predict round trips', unit='call', leave=False):
                request = GprPredict.Request(model_name='model1', num_features=x.shape[1], features=row.tolist())
                began = time.perf_counter()
                answer = probe.call(GprPredict, '/bench/gpr/predict', request)
                times.append(time.perf_counter() - began)
                if not answer.success:
                    raise RuntimeError(answer.message)
            return times[1:]  # the first pays the client's discovery settle
        finally:
            process.stop()


def arrays(prediction: Prediction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return prediction.mean, prediction.std_f, prediction.std_y


# The fit schedule (GprConfig's defaults) measured against the baseline: selection, hyperparameters
# and posterior at every row, stage A's optimiser to scipy's default tolerance.
FAST: dict[str, Any] = {'selection_every': 25, 'hyper_every': 4, 'selection_ftol': 1e-5}
BASELINE: dict[str, Any] = {'selection_every': 1, 'hyper_every': 1, 'selection_ftol': 2.2e-9}


def grow(config: GprConfig, x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, sizes: list[int], *,
         label: str) -> tuple[GprModel, list[tuple[int, float, bool]], dict[int, tuple[np.ndarray, ...]]]:
    """Our model grown row by row from 43 to 300, a Train (refit) per row."""
    model = GprModel('model1', config)
    names = [f'f{i:03d}' for i in range(FEATURES)]
    model.train([f's{i}' for i in range(INITIAL)], x_train[:INITIAL], y_train[:INITIAL], names)
    refits: list[tuple[int, float, bool]] = []
    ours_at: dict[int, tuple[np.ndarray, ...]] = {}
    if INITIAL in sizes:
        ours_at[INITIAL] = arrays(model.predict(x_test))
    for i in tqdm(range(INITIAL, ROWS), desc=f'{label}: grow 43 -> 300, a Train per row', unit='row'):
        report = model.train([f's{i}'], x_train[i], y_train[i:i + 1])
        assert report is not None
        refits.append((i + 1, report.fit_time_s, report.cold))
        if i + 1 in sizes:
            ours_at[i + 1] = arrays(model.predict(x_test))
    return model, refits, ours_at


def refit_figures(refits: list[tuple[int, float, bool]]) -> dict[str, float]:
    warm = np.array([t for _, t, cold in refits if not cold]) * 1e3
    cold = np.array([t for _, t, c in refits if c] or [math.nan])
    return {'refit_ms_p50': float(np.percentile(warm, 50)), 'refit_ms_p95': float(np.percentile(warm, 95)),
            'refit_ms_max': float(warm.max()), 'cold_fits': int(sum(c for *_, c in refits)),
            'cold_fit_s_max': float(cold.max())}


def cold_fit(config: GprConfig, x_train: np.ndarray, y_train: np.ndarray,
             pool: Executor | None = None) -> tuple[float, GprModel]:
    """Seconds of one cold fit of all the training rows (its cross-validation included), and the model."""
    model = GprModel('model1', config)
    model.pool = pool
    began = time.perf_counter()
    model.train([f's{i}' for i in range(len(y_train))], x_train, y_train, [f'f{i:03d}' for i in range(FEATURES)])
    return time.perf_counter() - began, model


def cold_fit_with_a_worker(x_train: np.ndarray, y_train: np.ndarray) -> tuple[float, float]:
    """Seconds of a cold fit with the other core free: in one process, and with its calibration
    folds in a worker process (the node's ``calibration_processes: 1``); the two fits must agree."""
    fit_pool = make_fit_pool(1, threads=1)
    assert fit_pool is not None
    warm_up(fit_pool)
    alone_s, alone = cold_fit(GprConfig(**FAST), x_train, y_train)
    worker_s, with_worker = cold_fit(GprConfig(**FAST), x_train, y_train, fit_pool)
    fit_pool.shutdown()
    assert with_worker.state.cv_squares == alone.state.cv_squares, 'a worker changed the calibration'
    return alone_s, worker_s


def heldout_figures(model: GprModel, x_test: np.ndarray, y_test: np.ndarray) -> dict[str, float]:
    mean, _, std_y = arrays(model.predict(x_test))
    return {'heldout_rmse': float(np.sqrt(np.mean((mean - y_test) ** 2))), 'heldout_nlpd': nlpd(y_test, mean, std_y),
            'heldout_coverage_2sigma': float(np.mean(np.abs(mean - y_test) <= 2 * std_y))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--sklearn-sizes', default='43,100,200',
                        help='dataset sizes at which scikit-learn is fitted (comma separated; 300 adds some 20 min)')
    parser.add_argument('--no-ros', action='store_true', help='skip the round trips through a gpr node')
    args = parser.parse_args()
    sizes = sorted(int(s) for s in args.sklearn_sizes.split(','))
    if not sizes or sizes[0] < INITIAL or sizes[-1] > ROWS:
        parser.error(f'--sklearn-sizes must lie within {INITIAL}..{ROWS}')
    limit_threads(1)
    x, y = make_data()
    x_train, y_train, x_test, y_test = x[:ROWS], y[:ROWS], x[ROWS:], y[ROWS:]

    # scikit-learn fits in a second process, on the other core, while both schedules grow.
    with multiprocessing.get_context('spawn').Pool(1) as pool:
        sklearn_job = pool.apply_async(sklearn_fits, (x_train, y_train, x_test, sizes))
        model, refits, ours_at = grow(GprConfig(**FAST), x_train, y_train, x_test, sizes, label='fast schedule')
        base_model, base_refits, _ = grow(GprConfig(**BASELINE), x_train, y_train, x_test, sizes, label='baseline')
        cold_s = {'fast': cold_fit(GprConfig(**FAST), x_train, y_train)[0],
                  'baseline': cold_fit(GprConfig(**BASELINE), x_train, y_train)[0]}
        print('waiting for scikit-learn ...', flush=True)
        sklearn: list[dict[str, Any]] = sklearn_job.get()
    alone_s, worker_s = cold_fit_with_a_worker(x_train, y_train)
    fast, base = refit_figures(refits), refit_figures(base_refits)
    fast['cold_fit_s_at_300'], base['cold_fit_s_at_300'] = cold_s['fast'], cold_s['baseline']
    fast['cold_fit_s_at_300_alone'], fast['cold_fit_s_at_300_one_worker'] = alone_s, worker_s
    fast_heldout, base_heldout = heldout_figures(model, x_test, y_test), heldout_figures(base_model, x_test, y_test)

    predict_times = []
    for row in x_test[:200]:
        began = time.perf_counter()
        model.predict(row)
        predict_times.append(time.perf_counter() - began)
    rtt = [] if args.no_ros else ros_round_trip(x_train, y_train)

    print(f'\nTrain of one new row, 44..300 rows, {FEATURES} features; warm (not cold) refits, and cold fits:')
    print(f'{"schedule":>9} {"warm p50":>9} {"p95":>6} {"max":>6} {"cold":>5} {"cold max":>9} {"cold@300":>9} '
          f'{"rmse":>7} {"nlpd":>7} {"cover":>6}')
    for label, timing, held in (('fast', fast, fast_heldout), ('baseline', base, base_heldout)):
        print(f'{label:>9} {timing["refit_ms_p50"]:7.1f}ms {timing["refit_ms_p95"]:4.0f}ms '
              f'{timing["refit_ms_max"]:4.0f}ms {timing["cold_fits"]:5d} {timing["cold_fit_s_max"]:8.2f}s '
              f'{timing["cold_fit_s_at_300"]:8.2f}s '
              f'{held["heldout_rmse"]:7.4f} '
              f'{held["heldout_nlpd"]:7.3f} {held["heldout_coverage_2sigma"]:6.3f}')
    print(f'cold fit of 300 rows, the other core free: {alone_s:.2f} s in one process, {worker_s:.2f} s with its '
          f'calibration folds in one worker process (ratio {worker_s / alone_s:.2f}; the same fit)')
    print(f'fast schedule: {FAST}; ratios to the baseline: warm p50 '
          f'{fast["refit_ms_p50"] / base["refit_ms_p50"]:.3f}, held-out rmse '
          f'{fast_heldout["heldout_rmse"] / base_heldout["heldout_rmse"]:.3f}, nlpd difference '
          f'{fast_heldout["heldout_nlpd"] - base_heldout["heldout_nlpd"]:+.3f}')
    for lo, hi in ((44, 100), (101, 200), (201, 300)):
        chunk = [t * 1e3 for n, t, c in base_refits if lo <= n <= hi and not c]
        print(f'  baseline warm refits at {lo}-{hi} rows: p50 {np.median(chunk):.0f} ms')
    print(f'selected features: {len(model.state.selected)}; noise std {model.fitted.noise_std_mm:.4f} mm'
          if model.fitted else '')
    print(f'{"rows":>5} {"ours rmse":>10} {"ours nlpd":>10} {"sk fit s":>9} {"sk rmse":>8} {"sk nlpd":>8}')
    for result in sklearn:
        size = result['size']
        ours = ours_at.get(size)
        ours_text = (f'{np.sqrt(np.mean((ours[0] - y_test) ** 2)):10.4f} {nlpd(y_test, ours[0], ours[2]):10.3f}'
                     if ours is not None else f'{"-":>10} {"-":>10}')
        sk_mean, sk_std = np.array(result['predicted']), np.array(result['std'])
        print(f'{size:5d} {ours_text} {result["fit_ms"] / 1e3:9.1f} {np.sqrt(np.mean((sk_mean - y_test) ** 2)):8.4f} '
              f'{nlpd(y_test, sk_mean, sk_std):8.3f}')
    last = sklearn[-1]
    sk_mean, sk_std = np.array(last['predicted']), np.array(last['std'])
    sklearn_fit_p50 = float(np.median([r['fit_ms'] for r in sklearn]))
    figures: dict[str, Any] = {
        **fast, **{f'baseline_{key}': value for key, value in base.items()},
        'fast_schedule': FAST,
        'predict_ms_p50': float(np.median(predict_times) * 1e3),
        'predict_rtt_ms_p50': float(np.median(rtt) * 1e3) if rtt else None,
        'predict_rtt_ms_p95': float(np.percentile(rtt, 95) * 1e3) if rtt else None,
        **fast_heldout, **{f'baseline_{key}': value for key, value in base_heldout.items()},
        # What a model that learns nothing from the features would do: the training labels' mean.
        'heldout_rmse_constant': float(np.sqrt(np.mean((y_train.mean() - y_test) ** 2))),
        'sklearn_fit_ms_p50': sklearn_fit_p50,
        'sklearn_heldout_rmse': float(np.sqrt(np.mean((sk_mean - y_test) ** 2))),
        'sklearn_heldout_nlpd': nlpd(y_test, sk_mean, sk_std),
        'heldout_rmse_at_sklearn_size': float(np.sqrt(np.mean((ours_at[last['size']][0] - y_test) ** 2))),
        'heldout_nlpd_at_sklearn_size': nlpd(y_test, ours_at[last['size']][0], ours_at[last['size']][2]),
        'sklearn_sizes': sizes,
        'speedup_vs_sklearn': sklearn_fit_p50 / fast['refit_ms_p50'],
        'rows': ROWS, 'features': FEATURES, 'heldout_rows': HELD_OUT,
    }
    print(f'held out at {ROWS} rows: ours rmse {figures["heldout_rmse"]:.4f} (the training mean '
          f'{figures["heldout_rmse_constant"]:.4f}) nlpd {figures["heldout_nlpd"]:.3f} coverage +-2 std_y '
          f'{figures["heldout_coverage_2sigma"]:.3f}, '
          f'scikit-learn at {last["size"]} rows rmse {figures["sklearn_heldout_rmse"]:.4f} '
          f'nlpd {figures["sklearn_heldout_nlpd"]:.3f}')
    print(f'predict in process p50 {figures["predict_ms_p50"]:.2f} ms; through the service p50 '
          f'{figures["predict_rtt_ms_p50"]} ms; speed-up of a refit over a scikit-learn fit '
          f'{figures["speedup_vs_sklearn"]:.0f}x')
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
