"""gpr: Gaussian-process models of the two cuts, served to the graph.

Interfaces (relative to the node's namespace):

- services ``~/predict`` (cell_msgs/GprPredict), ``~/train`` (GprTrain), ``~/info`` (GprInfo)
  and ``~/reset`` (GprReset), each naming its model;
- ``~/<model>/status`` (cell_msgs/GprStatus, latched, republished on every change) for every
  model of ``model_names``.

Behaviour a client can rely on:

- Every failure is answered with ``success = false`` and a message, never an exception out of
  the node. A refused request changes nothing; a Train whose rows were good but whose fit failed
  keeps the rows (the message says so) and the previous fit keeps answering.
- Concurrency: a multi-threaded executor serves all services; each model has its own lock for
  Train and Reset, so training one model never blocks the other. **Predict never waits for a
  refit**: it is answered from the last fitted model, and the response's ``model_version`` and
  ``dataset_size`` say which fit answered. Only while a model's *first* fit runs does Predict
  wait, at most ``predict_wait_s``, then it refuses. A Train waits at most ``train_wait_s`` for
  another Train of the same model.
- ``std_f`` (latent function) is the one for the inspection decision, ``std_y`` includes the
  observation noise (see gpr_service.model).
- Nothing lost: after every Train that changed a model its file in ``data_dir`` is rewritten
  atomically (gpr_service.store); on start every model is reloaded and answers exactly as before.
  A model whose file is unusable answers every request with the file's error until a Reset, which
  moves the file aside (``*.unusable-<time>``) rather than deleting it. Reset also moves the
  model's good file aside (``*.reset-<time>``).
- A cold fit's calibration folds run in ``calibration_processes`` worker processes beside the
  node (gpr_service.fit_pool), started at the first Train; the answers are the same with 0.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
from cell_msgs.msg import GprStatus
from cell_msgs.srv import GprInfo, GprPredict, GprReset, GprTrain
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from cell_common.node_main import run_node, threaded_executor
from cell_common.parameters import descriptor
from cell_common.qos import LATCHED_QOS

from . import store
from .fit_pool import make_fit_pool, warm_up
from .model import PRIOR_REFERENCE_ROWS, GprConfig, GprError, GprModel, limit_threads

# Model parameters: (name, default, description, range). Defaults are GprConfig's.
DEFAULTS = GprConfig()
MODEL_PARAMETERS: list[tuple[str, str, tuple[float, float]]] = [
    ('min_feature_subset', 'Fewest features the ARD selection keeps (the paper: 20).', (1, 10000)),
    ('max_feature_subset', 'Most features the working model uses (the subset grows up to it).', (1, 10000)),
    ('relevance_mass', 'Share of the total ARD relevance (1/l^2) the newly selected features hold.', (0.01, 1.0)),
    ('min_fit_samples', 'Fewest labelled rows a fit needs; fewer are refused unless defer_fit.', (2, 100000)),
    ('noise_floor_mm', 'Lowest noise std of a model, mm (the gauge\'s stated accuracy as a std).', (1e-6, 1.0)),
    ('noise_prior_mm', 'Median of the prior on the noise std, mm.', (1e-6, 1.0)),
    ('calibration_folds', 'Folds of the cross-validation calibrating the predictive variance at each cold fit '
     '(0: none).', (0, 100)),
    ('warm_maxiter', 'L-BFGS-B iterations of a warm refit of the all-feature ARD model.', (1, 100000)),
    ('working_warm_maxiter', 'L-BFGS-B iterations of a warm refit of the working model.', (1, 100000)),
    ('cold_maxiter', 'L-BFGS-B iterations of a cold fit (each stage, each start).', (1, 100000)),
    ('restarts', 'Starts of a cold fit (the best is kept).', (1, 100)),
    ('cold_refit_growth', 'Fit cold again when the dataset has grown by this fraction since the last cold fit.',
     (0.01, 100.0)),
    ('selection_every', 'Rows between feature selections (stage A) on warm refits.', (1, 100000)),
    ('hyper_every', 'Rows between fits of the working model\'s hyperparameters; the rows between get the '
     'posterior under the kept ones.', (1, 100000)),
    ('selection_ftol', 'Relative reduction of the objective at which the selection\'s optimiser stops.', (1e-15, 0.5)),
    ('seed', 'Seed of the cold fits\' jittered starts.', (0, 2**31 - 1)),
    ('max_dataset_rows', 'Most rows a model\'s dataset may hold; a Train beyond is refused.', (2, 1000000)),
    ('max_predict_rows', 'Most rows one Predict may ask.', (1, 10000000)),
    ('max_abs_target_mm', 'Largest |target| a Train may label, mm.', (1e-3, 1e6)),
    ('variance_scale_prior', 'Variance scale the cell\'s history found (an earlier campaign\'s labels).',
     (1e-6, 1e6)),
    ('variance_scale_prior_rows', 'Weight of that prior, in squared z-scores (0: the cross-validation alone).',
     (0.0, 1e6)),
    ('variance_scale_prior_exponent', 'How that prior falls with a cold fit\'s rows: the scale at n rows is '
     f'variance_scale_prior * (n / {PRIOR_REFERENCE_ROWS}) ** -exponent (0: the same at every size).', (-10.0, 10.0)),
    ('noise_trend', 'Prior std of the weights of a noise variance log-linear in the working features '
     '(0: the same noise everywhere).', (0.0, 100.0)),
    ('hyper_draws', 'Hyperparameter draws (Laplace) each prediction averages over (0: the fitted ones alone).',
     (0, 64)),
]


def default_data_dir() -> Path:
    """``$ROS_HOME/cell_gpr`` (ROS_HOME defaults to ~/.ros, as for ROS logs)."""
    return Path(os.environ.get('ROS_HOME') or Path.home() / '.ros') / 'cell_gpr'


def rows_from_wire(flat: Any, num_features: int) -> np.ndarray:
    """A request's features (row-major, ``num_features`` per row) as an (n, d) array, or GprError."""
    values = np.asarray(flat, dtype=float).reshape(-1)
    if num_features <= 0:
        raise GprError('num_features is 0')
    if values.size == 0:
        raise GprError('no feature rows in the request')
    if values.size % num_features:
        raise GprError(f'{values.size} feature values are not a whole number of rows of {num_features}')
    return values.reshape(-1, num_features)


class Hosted:
    """One model as the node holds it: the model, its lock, its fitting flag and file problem."""

    def __init__(self, model: GprModel) -> None:
        self.model = model
        self.lock = threading.Lock()
        self.fit_done = threading.Condition()  # notified when a fit ends
        self.fitting = False
        self.broken: str | None = None  # the error of an unusable model file
        self.message = 'not trained'
        self.last_fit_stamp: Any = None  # builtin_interfaces/Time of the last fit by this node


class Gpr(Node):
    """Hosts the named GPR models."""

    def __init__(self) -> None:
        super().__init__('gpr')
        self.declare_parameter(
            'model_names', ['model1', 'model2'],
            descriptor('Names of the models this node hosts.', read_only=True))
        self.declare_parameter('data_dir', '', descriptor(
            'Directory of the models\' files (empty: $ROS_HOME/cell_gpr, ROS_HOME defaulting to ~/.ros).',
            read_only=True))
        for name, description, bounds in MODEL_PARAMETERS:
            default = getattr(DEFAULTS, name)
            self.declare_parameter(name, default, descriptor(description, bounds, integer=isinstance(default, int),
                                                             read_only=True))
        self.declare_parameter('working_kernel', DEFAULTS.working_kernel, descriptor(
            "Kernel of the working model: 'ard' (a lengthscale per feature) or 'se' (one, the paper's).",
            read_only=True))
        self.declare_parameter('prequential_calibration', DEFAULTS.prequential_calibration, descriptor(
            'Pool each new label\'s z-score against the fit that predicted it with the cross-validated ones.',
            read_only=True))
        self.declare_parameter('predict_wait_s', 5.0, descriptor(
            'How long a Predict waits for a model\'s first fit in progress, s.', (0.0, 600.0)))
        self.declare_parameter('train_wait_s', 60.0, descriptor(
            'How long a Train waits for another Train of the same model, s.', (0.0, 3600.0)))
        self.declare_parameter('threads', 1, descriptor(
            'Threads of torch and the BLAS libraries (1: two models fit side by side on two cores).', (1, 64),
            read_only=True))
        self.declare_parameter('calibration_processes', 1, descriptor(
            'Worker processes that fit a cold fit\'s calibration folds beside the node (0: none, all in the '
            'node; results are the same either way).', (0, 16), read_only=True))
        threads = int(self.get_parameter('threads').value)
        limit_threads(threads)
        self._pool = make_fit_pool(int(self.get_parameter('calibration_processes').value), threads,
                                   self.get_logger().warning)
        self._pool_started = False

        config_values = {field.name: self.get_parameter(field.name).value for field in fields(GprConfig)
                         if self.has_parameter(field.name)}
        try:
            self.config = GprConfig(**config_values)
        except GprError as error:
            raise SystemExit(f'gpr: bad parameters: {error}') from error
        configured = self.get_parameter('data_dir').value
        self.data_dir = Path(configured).expanduser() if configured else default_data_dir()

        self._models: dict[str, Hosted] = {}
        self._status_publishers = {}
        for name in self.get_parameter('model_names').value:
            self._models[name] = self._load(name)
            self._status_publishers[name] = self.create_publisher(GprStatus, f'~/{name}/status', LATCHED_QOS)
            self._publish_status(name)
        group = ReentrantCallbackGroup()
        self.create_service(GprPredict, '~/predict', self._on_predict, callback_group=group)
        self.create_service(GprTrain, '~/train', self._on_train, callback_group=group)
        self.create_service(GprInfo, '~/info', self._on_info, callback_group=group)
        self.create_service(GprReset, '~/reset', self._on_reset, callback_group=group)
        self.get_logger().info(f'models {sorted(self._models)} in {self.data_dir}')

    # ----- models and their files

    def _load(self, name: str) -> Hosted:
        path = store.model_path(self.data_dir, name)
        if not path.exists():
            return Hosted(self._new_model(name))
        try:
            model = store.load(path, name)
        except store.ModelFileError as error:
            hosted = Hosted(self._new_model(name))
            hosted.broken = f'{error}; Reset the model to start afresh (the file is then moved aside)'
            hosted.message = hosted.broken
            self.get_logger().error(f'model {name!r}: {hosted.broken}')
            return hosted
        if model.config != self.config:
            self.get_logger().warning(f'model {name!r} was fitted with other parameters ({model.config}); '
                                      f'it keeps them until Reset')
        model.pool = self._pool
        hosted = Hosted(model)
        hosted.message = f'reloaded from {path}: {model.size} rows, version {model.version}'
        self.get_logger().info(f'model {name!r}: {hosted.message}')
        return hosted

    def _new_model(self, name: str) -> GprModel:
        model = GprModel(name, self.config)
        model.pool = self._pool
        return model

    def destroy_node(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()

    def _hosted(self, name: str) -> Hosted:
        hosted = self._models.get(name)
        if hosted is None:
            raise GprError(f'unknown model {name!r} (this node hosts {sorted(self._models)})')
        if hosted.broken:
            raise GprError(hosted.broken)
        return hosted

    def _status(self, name: str) -> GprStatus:
        hosted = self._models[name]
        model, fitted = hosted.model, hosted.model.fitted
        status = GprStatus(model_name=name, ready=fitted is not None, fitting=hosted.fitting,
                           dataset_size=model.size, num_features=model.num_features, message=hosted.message)
        status.header.stamp = self.get_clock().now().to_msg()
        if fitted is not None:
            status.model_version = fitted.version
            status.selected_features = [model.feature_names[i] for i in fitted.features]
            status.log_marginal_likelihood = fitted.log_marginal_likelihood
            status.noise_std = fitted.noise_std_mm
        report = model.last_report
        if report is not None:
            status.fit_time_s = report.fit_time_s
        if hosted.last_fit_stamp is not None:
            status.last_fit_stamp = hosted.last_fit_stamp
        return status

    def _publish_status(self, name: str) -> None:
        self._status_publishers[name].publish(self._status(name))

    # ----- services

    def _on_predict(self, request: GprPredict.Request, response: GprPredict.Response) -> GprPredict.Response:
        try:
            hosted = self._hosted(request.model_name)
            if hosted.model.fitted is None and hosted.fitting:
                with hosted.fit_done:
                    hosted.fit_done.wait_for(lambda: hosted.model.fitted is not None or not hosted.fitting,
                                           timeout=float(self.get_parameter('predict_wait_s').value))
            prediction = hosted.model.predict(rows_from_wire(request.features, request.num_features),
                                              list(request.feature_names))
        except GprError as error:
            response.success, response.message = False, str(error)
            return response
        response.success = True
        response.mean, response.std_f = prediction.mean.tolist(), prediction.std_f.tolist()
        response.std_y = prediction.std_y.tolist()
        response.dataset_size, response.model_version = prediction.dataset_size, prediction.version
        return response

    def _on_train(self, request: GprTrain.Request, response: GprTrain.Response) -> GprTrain.Response:
        response.success = False
        try:
            hosted = self._hosted(request.model_name)
        except GprError as error:
            response.message = str(error)
            return response
        if not hosted.lock.acquire(timeout=float(self.get_parameter('train_wait_s').value)):
            response.message = f'model {request.model_name!r} is busy with another Train; try again'
            return response
        try:
            return self._train(request.model_name, hosted, request, response)
        finally:
            hosted.lock.release()

    def _train(self, name: str, hosted: Hosted, request: GprTrain.Request,
               response: GprTrain.Response) -> GprTrain.Response:
        model = hosted.model
        if self._pool is not None and not self._pool_started:  # its workers ready by the first cold fit
            warm_up(self._pool)
            self._pool_started = True
        before = (model.size, model.version)
        if not request.defer_fit:
            hosted.fitting = True
            self._publish_status(name)
        error: GprError | None = None
        report = None
        try:
            report = model.train(list(request.sample_ids), rows_from_wire(request.features, request.num_features),
                                 request.targets, list(request.feature_names), replace=request.replace,
                                 defer_fit=request.defer_fit)
        except GprError as failure:
            error = failure
        finally:
            with hosted.fit_done:
                hosted.fitting = False
                hosted.fit_done.notify_all()
        changed = (model.size, model.version) != before or (request.replace and error is None)
        saved = ''
        if changed:
            try:
                store.save(model, self.data_dir)
            except OSError as failure:
                saved = f'; NOT SAVED to {self.data_dir}: {failure}'
                self.get_logger().error(f'model {name!r}: could not be saved: {failure}')
        if error is not None:
            response.message = str(error) + saved
            if changed:
                hosted.message = response.message
                self._publish_status(name)
            return response
        response.success = not saved
        response.dataset_size = model.size
        if report is None:
            hosted.message = f'{len(request.sample_ids)} rows added without a fit (dataset {model.size})'
        else:
            hosted.last_fit_stamp = self.get_clock().now().to_msg()
            response.selected_features = [model.feature_names[i] for i in report.selected]
            response.fit_time_s = report.fit_time_s
            response.log_marginal_likelihood = report.log_marginal_likelihood
            kind = report.kind or ('cold' if report.cold else 'warm')
            what = {'working': 'warm fit of the working model (selection kept)',
                    'posterior': 'posterior update (hyperparameters kept)'}.get(kind, f'{kind} fit')
            hosted.message = (f'{what} of {report.dataset_size} rows in '
                              f'{report.fit_time_s:.2f} s, {len(report.selected)} features '
                              f'(overlap with the previous subset {report.selection_overlap:.2f})')
        response.model_version = model.fitted.version if model.fitted else 0
        response.message = hosted.message + saved
        self._publish_status(name)
        return response

    def _on_info(self, request: GprInfo.Request, response: GprInfo.Response) -> GprInfo.Response:
        if request.model_name and request.model_name not in self._models:
            response.success = False
            response.message = f'unknown model {request.model_name!r} (this node hosts {sorted(self._models)})'
            return response
        names = [request.model_name] if request.model_name else list(self._models)
        response.models = [self._status(name) for name in names]
        response.success = True
        return response

    def _on_reset(self, request: GprReset.Request, response: GprReset.Response) -> GprReset.Response:
        response.success = False
        hosted = self._models.get(request.model_name)
        if hosted is None:
            response.message = f'unknown model {request.model_name!r} (this node hosts {sorted(self._models)})'
            return response
        if not hosted.lock.acquire(timeout=float(self.get_parameter('train_wait_s').value)):
            response.message = f'model {request.model_name!r} is busy with a Train; try again'
            return response
        try:
            path = store.model_path(self.data_dir, request.model_name)
            moved = ''
            if path.exists():
                stamp = time.strftime('%Y%m%dT%H%M%S')
                kept = store.set_aside(path, stamp) if hosted.broken else path.rename(
                    path.with_name(f'{path.name}.reset-{stamp}'))
                moved = f'; its file was moved to {kept}'
            hosted.model = self._new_model(request.model_name)
            hosted.broken = None
            hosted.message = 'reset' + moved
        except OSError as error:
            response.message = f'could not move the model file aside: {error}'
            return response
        finally:
            hosted.lock.release()
        self._publish_status(request.model_name)
        response.success, response.message = True, hosted.message
        return response


def main(args: list[str] | None = None) -> None:
    # Its models are on disk after every Train; its fit worker ends with it (gpr_service.fit_pool).
    run_node(Gpr, args, lambda: threaded_executor(num_threads=4), exit_at_once=True)
