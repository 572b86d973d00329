"""Exact GP regression of a cut's depth from its features (paper appendix A.1, section 3.3).

No rclpy here: the ``gpr`` node is a thin adapter around :class:`GprModel`.

A fit has the two stages of the paper's table 2 (lines 12-13):

A. **Selection.** An ARD squared-exponential GP (eq. 12) on all ``d`` features is fitted by
   maximum marginal likelihood. Relevance of feature i is ``1 / l_i**2``. The newly selected
   features are the most relevant ones holding ``relevance_mass`` of the total relevance, at
   least ``min_feature_subset`` and at most ``max_feature_subset`` of them. The feature subset
   (FS) *grows*: it is the previous FS plus the newly selected ones ("the current FS is updated to
   include the newly selected features"); only above ``max_feature_subset`` are the least
   relevant dropped.
B. **Working model.** A GP on the FS only, fitted the same way; its posterior answers the
   predictions. ``working_kernel='ard'`` (default): a lengthscale per feature; ``'se'``: one
   lengthscale, the paper's "GPR-SE" of line 13. The FS holds at least 20 features of which a
   few carry the depth (hole position, the contact stroke, the specific energy), and one
   lengthscale weighs the rest as much. On the simulated cell (seeds 0-4, fitted on panel 1)
   both beat panel 1's mean on panels 2-4 (Model 1: ARD 0.059, SE 0.061, the mean 0.070 mm rms);
   over whole campaigns their decisions fare about alike (bench/active_learning_bench.py).
C. **Calibration** (at every cold fit): a ``calibration_folds``-fold cross-validation of stages A
   and B together scales the predictive variance so that held-out z-scores are unit. Features
   selected on the noise of a few rows fit those rows and no others (on the simulated cell:
   training rmse 0.016 mm, held out 0.053 mm), which neither the marginal likelihood nor an
   in-sample leave-one-out sees. The cross-validated z-scores are pooled with a prior from the
   cell's history (``variance_scale_prior``, worth ``variance_scale_prior_rows`` of them): 43 rows
   fix the scale only to a factor of about 1.4, the scale a process needs varies by less. The
   scale needed falls as a fit has more panels behind it (about as rows ** -0.22 over seeds 20-39,
   bench/calibration_bench.py ``--trained-panels``); ``variance_scale_prior_exponent`` lets the
   prior fall so (an option: held-out figures at 300 rows better, the campaign checks worse). With
   ``prequential_calibration`` (an option, not the default)
   every row a Train adds is first scored against the fit that predicted it, and those z-scores
   are pooled too (a requested label tests the scale: the procedure asks by the std, not by the
   error). Measured (bench/active_learning_bench.py, seeds 0-4): the cross-validation alone fails
   20 of the 60 campaign checks, with the prior 11, with the prior and prequential scores 12.
   The folds are independent fits: with a ``pool`` (gpr_service.fit_pool) they run in worker
   processes while stage A and B fit the whole dataset here, with the same result.

Predictions carry two standard deviations: ``std_f`` of the latent function (eq. 13, the part
that more labels can reduce) and ``std_y = sqrt(std_f**2 + noise)`` of a new observation. The
procedure compares std_y with theta by default (what a measurement is likely to differ from the
prediction by); both are scaled by the calibration. With ``noise_trend`` (an option) the noise in
std_y varies over the working features, log-linearly (:class:`NoiseTrend`, fitted to the rows'
leave-one-out residuals): a process whose unseen error is larger where its signals look unusual
(bench/active_learning_bench.py, seeds 0-14, scenarios with local defects: 36 and 32 failed
checks of 180 against 47 and 41 without; the default scenario, whose unseen error is the same at
every hole: 37 against 34).

With ``hyper_draws`` (an option) a prediction averages the posteriors of hyperparameters drawn
from the Laplace approximation of their posterior around the fitted ones (:func:`laplace_draws`):
its variance is the draws' mean variance plus the spread of their means, what the uncertainty of
43 rows' lengthscales adds where the input is unlike the rows. The calibration scores the same
mixture.

Numerics and conventions:

- float64 on the CPU. Inputs are z-scored with statistics fixed at the first fit of a dataset
  (so lengthscales stay comparable across refits); the target is standardised at every fit.
- Kernel, likelihood, priors and constraints are GPyTorch modules (ScaleKernel(RBFKernel) with
  ARD, GaussianLikelihood). The objective is GPyTorch's ExactMarginalLogLikelihood (log
  evidence plus log priors, over N), evaluated with one Cholesky of the dense N x N matrix
  (``kernel.forward`` + ``psd_safe_cholesky``) and its gradient in closed form; a unit test
  checks both against ``gpytorch.mlls.ExactMarginalLogLikelihood``. At N = 280 this takes 7 ms
  (d = 230) and 4 ms (d = 40) per evaluation against 10 and 7 ms through GPyTorch's lazy
  tensors, and exact predictive variances take 0.4 ms against 4 ms for ``ExactGP.__call__``
  (whose fast path, LOVE, is approximate).
- Priors (where data are few): log-normal on lengthscales (scale sqrt(3)) whose mode puts two
  typical z-scored cuts at correlation e^(-1/2) (:func:`lengthscale_prior_loc`), LogNormal(0, 1)
  on the outputscale and a log-normal on the noise variance whose median is ``noise_prior_mm``.
  The noise never falls below ``noise_floor_mm``: the labels are no better than the gauge's stated
  accuracy (the paper's +-0.05 mm).
- Optimiser: L-BFGS-B (scipy) on the log-hyperparameters within bounds. A refit starts from the
  previous hyperparameters (a warm start, ``warm_maxiter`` iterations); a cold fit from the
  default and a jittered start (best of ``restarts``) runs at the first fit, after ``replace``,
  and whenever the dataset has grown by ``cold_refit_growth`` since the last cold fit, because
  warm starts lock solutions in.
- A failed Cholesky is retried with growing jitter (GPyTorch's ``psd_safe_cholesky``); an
  evaluation that still fails counts as a very bad point for the optimiser; a fit whose final
  factorisation fails keeps the previous fit. No prediction is ever NaN: the variance is clamped
  at zero and a non-finite result raises :class:`GprError`.

One module on purpose (about 730 lines): the stages, the calibration and the persistence of a
model all read and write the same fitting state (:class:`_FitState`, the standardisation).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from concurrent.futures import BrokenExecutor, Executor, Future
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np
import threadpoolctl
import torch
from gpytorch.constraints import GreaterThan, Positive
from gpytorch.kernels import RBFKernel, ScaleKernel
from gpytorch.likelihoods import GaussianLikelihood
from gpytorch.priors import LogNormalPrior
from linear_operator.utils.cholesky import psd_safe_cholesky
from linear_operator.utils.errors import NanError, NotPSDError
from scipy.optimize import minimize

DTYPE = torch.float64
LOG_LENGTHSCALE_BOUNDS = (math.log(1e-2), math.log(1e4))
LOG_OUTPUTSCALE_BOUNDS = (math.log(1e-3), math.log(1e2))
LENGTHSCALE_PRIOR_SCALE = math.sqrt(3.0)
LOG_NOISE_BOUNDS = (math.log(1e-12), math.log(4.0))  # above the floor, standardised units
# The size of the first fits the variance-scale prior was measured on (panel 1 of earlier campaigns).
PRIOR_REFERENCE_ROWS = 43
# Training feature values beyond this are refused: z-scoring squares them (overflow near 1e154).
MAX_ABS_FEATURE = 1e100


class GprError(ValueError):
    """A request the model cannot answer; the message says why (the model is unchanged)."""


@dataclass(frozen=True)
class GprConfig:
    """Fitting parameters of one model (the node's parameters of the same names)."""

    min_feature_subset: int = 20
    max_feature_subset: int = 20
    relevance_mass: float = 0.95
    min_fit_samples: int = 10
    # The labels are no better than the gauge: its stated accuracy (the paper's +-0.05 mm, 2 std).
    noise_floor_mm: float = 0.025
    # Median of the prior on the noise std, mm: the gauge's error with the process's own of the same size.
    noise_prior_mm: float = 0.04
    # The working model's kernel: 'ard' (a lengthscale per feature) or 'se' (one, the paper's table 2 line 13).
    working_kernel: str = 'ard'
    # Folds of the cross-validation that calibrates the predictive variance at every cold fit (0: none).
    calibration_folds: int = 5
    # Also score every labelled row against the fit that predicted it before it was learnt
    # (prequential) and pool those z-scores with the cross-validated ones into the variance scale.
    prequential_calibration: bool = False
    # A prior on the variance scale from the cell's history: ``variance_scale_prior`` counted as
    # ``variance_scale_prior_rows`` squared z-scores beside the cross-validated ones (0 rows: the
    # cross-validation alone). 2.68: the median scale that panels 2-7 needed, fitted on panel 1, over
    # 20 earlier campaigns (seeds 20-39; bench/calibration_bench.py, measured labels); its log
    # scatters by 0.16 across campaigns and models, the cross-validation's own from 43 rows by 0.34.
    # 100 rows give the history about two thirds of the weight at the first fit, less as rows come.
    variance_scale_prior: float = 2.68
    variance_scale_prior_rows: float = 100.0
    # How the history's scale falls as a cold fit has more rows: the prior at n rows is
    # variance_scale_prior * (n / PRIOR_REFERENCE_ROWS) ** -variance_scale_prior_exponent (0: the
    # same at every size).
    variance_scale_prior_exponent: float = 0.0
    # A noise that varies with the input (0: the same everywhere, the paper's GP): the noise variance
    # at x is the fitted one times exp(w . x) over the working features, w fitted to the rows'
    # leave-one-out residuals with a N(0, noise_trend^2) prior on each weight (see NoiseTrend).
    noise_trend: float = 0.0
    # Average each prediction over this many hyperparameters drawn from the Laplace approximation of
    # their posterior (0: the fitted ones alone, the paper's GP): at 43 rows the working model's
    # lengthscales are known to a factor of a few, and one point estimate sets std_f for a campaign.
    hyper_draws: int = 0
    warm_maxiter: int = 12
    working_warm_maxiter: int = 30
    cold_maxiter: int = 300
    restarts: int = 2
    cold_refit_growth: float = 0.25
    # A warm refit re-selects the features (stage A, an ARD over every feature: most of a refit's
    # cost) only once this many rows came since the last selection, and fits the working model's
    # hyperparameters only every ``hyper_every`` rows; the rows between get the posterior of the
    # new data under the hyperparameters kept (an exact GP conditioned on every row). 1 and 1:
    # everything at every row, as table 2 reads (bench/gpr_bench.py's baseline: a warm refit's p50
    # 181 ms against 3.5 ms, held-out figures no better).
    selection_every: int = 25
    hyper_every: int = 4
    # Relative reduction of the objective at which stage A's optimiser stops (scipy's L-BFGS-B
    # ftol; its default 2.2e-9 spends half of a cold fit's iterations below 1e-6).
    selection_ftol: float = 1e-5
    seed: int = 0
    # Bounds of what a request may ask: an exact GP costs N^3 to fit and N x d to predict, so a
    # dataset past a few thousand rows (or one request of 10^6) is refused before it is built.
    max_dataset_rows: int = 5000
    max_predict_rows: int = 10000
    # A label is a depth (or a depth error) in mm: one beyond this is a unit or sign mistake.
    max_abs_target_mm: float = 100.0

    def variance_scale_prior_at(self, rows: int) -> float:
        """The history's variance scale for a cold fit of ``rows`` rows."""
        return self.variance_scale_prior * (max(rows, 1) / PRIOR_REFERENCE_ROWS) ** -self.variance_scale_prior_exponent

    def __post_init__(self) -> None:
        checks = [
            (self.min_feature_subset >= 1, 'min_feature_subset must be >= 1'),
            (self.max_feature_subset >= self.min_feature_subset, 'max_feature_subset must be >= min_feature_subset'),
            (0.0 < self.relevance_mass <= 1.0, 'relevance_mass must be in (0, 1]'),
            (self.min_fit_samples >= 2, 'min_fit_samples must be >= 2'),
            (self.noise_floor_mm > 0.0, 'noise_floor_mm must be > 0'),
            (min(self.warm_maxiter, self.working_warm_maxiter, self.cold_maxiter) >= 1, 'maxiter must be >= 1'),
            (self.restarts >= 1, 'restarts must be >= 1'),
            (self.cold_refit_growth > 0.0, 'cold_refit_growth must be > 0'),
            (min(self.selection_every, self.hyper_every) >= 1, 'selection_every and hyper_every must be >= 1'),
            (0.0 < self.selection_ftol < 1.0, 'selection_ftol must be in (0, 1)'),
            (self.noise_prior_mm > 0.0, 'noise_prior_mm must be > 0'),
            (self.working_kernel in ('se', 'ard'), "working_kernel must be 'se' or 'ard'"),
            (self.calibration_folds == 0 or self.calibration_folds >= 2, 'calibration_folds must be 0 or >= 2'),
            (0 < self.variance_scale_prior < math.inf and 0 <= self.variance_scale_prior_rows < math.inf,
             'variance_scale_prior must be finite and > 0, variance_scale_prior_rows finite and >= 0'),
            (math.isfinite(self.variance_scale_prior_exponent), 'variance_scale_prior_exponent must be finite'),
            (0.0 <= self.noise_trend < math.inf, 'noise_trend must be finite and >= 0'),
            (0 <= self.hyper_draws <= 64, 'hyper_draws must be in 0..64'),
            (self.max_dataset_rows >= self.min_fit_samples, 'max_dataset_rows must be >= min_fit_samples'),
            (self.max_predict_rows >= 1, 'max_predict_rows must be >= 1'),
            (self.max_abs_target_mm > 0.0, 'max_abs_target_mm must be > 0'),
        ]
        for ok, message in checks:
            if not ok:
                raise GprError(message)


@dataclass
class Hyper:
    """Hyperparameters of one ARD-SE GP on standardised data (values, not raw)."""

    lengthscale: np.ndarray
    outputscale: float
    noise: float  # standardised variance, floor included

    def to_state(self, prefix: str) -> dict[str, np.ndarray]:
        return {f'{prefix}_lengthscale': self.lengthscale, f'{prefix}_outputscale': np.array(self.outputscale),
                f'{prefix}_noise': np.array(self.noise)}

    @classmethod
    def from_state(cls, state: dict[str, np.ndarray], prefix: str) -> Hyper:
        return cls(np.asarray(state[f'{prefix}_lengthscale'], float), float(state[f'{prefix}_outputscale']),
                   float(state[f'{prefix}_noise']))


def lengthscale_prior_loc(d: int) -> float:
    """Location of the log-normal lengthscale prior for ``d`` z-scored features.

    Fitted in log space, the lengthscales settle at the prior's mode, e^(loc - scale^2), where the
    data say little. Two z-scored points lie sqrt(2 d) apart on average; the mode is put there, so
    that with no evidence a typical pair of cuts correlates at e^(-1/2). (BoTorch's location,
    sqrt(2) + ln(d) / 2, is meant for inputs in the unit cube: on z-scored features its mode made
    every pair of cuts nearly independent, a kernel of white noise that fits noise as signal.)
    """
    return math.log(math.sqrt(2.0 * d)) + LENGTHSCALE_PRIOR_SCALE**2


def make_modules(d: int, noise_floor: float, noise_prior_loc: float = -4.0, *,
                 ard: bool = True) -> tuple[ScaleKernel, GaussianLikelihood]:
    """The GPyTorch kernel and likelihood of an SE GP on ``d`` standardised features, ARD (one
    lengthscale per feature) or isotropic (one for all).

    ``noise_prior_loc``: location of the log-normal prior on the standardised noise variance.
    """
    exp = {'transform': torch.exp, 'inv_transform': torch.log}
    kernel = ScaleKernel(
        RBFKernel(ard_num_dims=d if ard else None,
                  lengthscale_prior=LogNormalPrior(lengthscale_prior_loc(d), LENGTHSCALE_PRIOR_SCALE),
                  lengthscale_constraint=Positive(**exp)),
        outputscale_prior=LogNormalPrior(0.0, 1.0), outputscale_constraint=Positive(**exp))
    likelihood = GaussianLikelihood(noise_prior=LogNormalPrior(noise_prior_loc, 1.0),
                                    noise_constraint=GreaterThan(noise_floor, **exp))
    return kernel.to(DTYPE), likelihood.to(DTYPE)


def set_hyper(kernel: ScaleKernel, likelihood: GaussianLikelihood, hyper: Hyper) -> None:
    kernel.base_kernel.lengthscale = torch.as_tensor(hyper.lengthscale, dtype=DTYPE).reshape(1, -1)
    kernel.outputscale = torch.as_tensor(hyper.outputscale, dtype=DTYPE)
    floor = likelihood.noise_covar.raw_noise_constraint.lower_bound.item()
    likelihood.noise = torch.as_tensor([max(hyper.noise, floor * (1 + 1e-9))], dtype=DTYPE)


def get_hyper(kernel: ScaleKernel, likelihood: GaussianLikelihood) -> Hyper:
    with torch.no_grad():
        return Hyper(kernel.base_kernel.lengthscale.reshape(-1).numpy().copy(), float(kernel.outputscale.item()),
                     float(likelihood.noise.item()))


def log_prior(kernel: ScaleKernel, likelihood: GaussianLikelihood) -> torch.Tensor:
    """Sum of the log densities of every prior registered on the modules (as GPyTorch's MLL adds)."""
    total = torch.zeros((), dtype=DTYPE)
    for owner in (kernel, likelihood):
        for _, module, prior, closure, _ in owner.named_priors():
            total = total + prior.log_prob(closure(module)).sum()
    return total


def negative_objective(kernel: ScaleKernel, likelihood: GaussianLikelihood, x: torch.Tensor,
                       y: torch.Tensor, backward: bool = False) -> float:
    """-(log p(y | x) + log priors) / N: GPyTorch's ExactMarginalLogLikelihood with a zero mean.

    With ``backward`` the gradients land in the modules' raw parameters. The gradient of the
    evidence term is the closed form dL/dK = (K^-1 - alpha alpha^T) / 2 (Rasmussen and Williams,
    eq. 5.9) chained through the kernel by autograd: 30 % cheaper than differentiating the Cholesky.
    """
    n = x.shape[0]
    covariance = kernel.forward(x, x) + likelihood.noise * torch.eye(n, dtype=DTYPE)
    with torch.no_grad():
        chol = psd_safe_cholesky(covariance.detach())
        alpha = torch.cholesky_solve(y.unsqueeze(-1), chol).squeeze(-1)
        evidence = 0.5 * (y @ alpha) + torch.log(torch.diagonal(chol)).sum() + 0.5 * n * math.log(2 * math.pi)
    prior = log_prior(kernel, likelihood)
    if backward:
        with torch.no_grad():
            weight = (torch.cholesky_inverse(chol) - torch.outer(alpha, alpha)) * (0.5 / n)
        covariance.backward(weight)
        (-prior / n).backward()
    return (evidence.item() - prior.item()) / n


class _Objective:
    """The negative objective of :func:`negative_objective` as a function of the raw (log)
    hyperparameters, with its gradient: what L-BFGS-B minimises and the Laplace draws differentiate."""

    def __init__(self, x: torch.Tensor, y: torch.Tensor, noise_floor: float, noise_prior_loc: float, *,
                 ard: bool) -> None:
        self.x, self.y = x, y
        self.kernel, self.likelihood = make_modules(x.shape[1], noise_floor, noise_prior_loc, ard=ard)
        self.raws = [self.kernel.base_kernel.raw_lengthscale, self.kernel.raw_outputscale,
                     self.likelihood.noise_covar.raw_noise]
        self.bounds = ([LOG_LENGTHSCALE_BOUNDS] * self.kernel.base_kernel.raw_lengthscale.numel()
                       + [LOG_OUTPUTSCALE_BOUNDS, LOG_NOISE_BOUNDS])

    def __call__(self, vector: np.ndarray) -> tuple[float, np.ndarray]:
        self._load(vector)
        for raw in self.raws:
            raw.grad = None
        try:
            loss = negative_objective(self.kernel, self.likelihood, self.x, self.y, backward=True)
        except (NotPSDError, NanError):
            return 1e10, np.zeros_like(vector)
        gradient = np.concatenate([raw.grad.reshape(-1).numpy() for raw in self.raws])
        if not (math.isfinite(loss) and np.all(np.isfinite(gradient))):
            return 1e10, np.zeros_like(vector)
        return loss, gradient

    def _load(self, vector: np.ndarray) -> None:
        with torch.no_grad():
            offset = 0
            for raw in self.raws:
                raw.copy_(torch.as_tensor(vector[offset:offset + raw.numel()], dtype=DTYPE).view_as(raw))
                offset += raw.numel()

    def vector(self, hyper: Hyper) -> np.ndarray:
        """The raw vector of ``hyper``, within the bounds."""
        set_hyper(self.kernel, self.likelihood, hyper)
        vector = np.concatenate([raw.detach().reshape(-1).numpy() for raw in self.raws])
        return np.clip(vector, [b[0] for b in self.bounds], [b[1] for b in self.bounds])

    def hyper(self, vector: np.ndarray) -> Hyper:
        self._load(np.clip(vector, [b[0] for b in self.bounds], [b[1] for b in self.bounds]))
        return get_hyper(self.kernel, self.likelihood)


def fit_hyper(x: torch.Tensor, y: torch.Tensor, starts: list[Hyper], noise_floor: float,
              maxiter: int, *, noise_prior_loc: float = -4.0, ftol: float | None = None) -> tuple[Hyper, float]:
    """Maximise the objective from each start; return the best hyperparameters and objective.

    Starts with a single lengthscale fit an isotropic kernel.
    """
    ard = starts[0].lengthscale.size > 1 or x.shape[1] == 1
    objective = _Objective(x, y, noise_floor, noise_prior_loc, ard=ard)
    best: tuple[Hyper, float] | None = None
    for start in starts:
        result = minimize(objective, objective.vector(start), jac=True, method='L-BFGS-B', bounds=objective.bounds,
                          options={'maxiter': maxiter} | ({'ftol': ftol} if ftol else {}))
        value, _ = objective(result.x)
        if math.isfinite(value) and value < 1e10 and (best is None or value < best[1]):
            best = (get_hyper(objective.kernel, objective.likelihood), value)
    if best is None:
        raise GprError('every start of the fit failed (the kernel matrix is not positive definite)')
    return best


# Step of the central differences of the objective's gradient (raw, log units) for the Laplace draws.
LAPLACE_STEP = 1e-4


def laplace_draws(x: torch.Tensor, y: torch.Tensor, hyper: Hyper, noise_floor: float, noise_prior_loc: float,
                  *, count: int, seed: Sequence[int]) -> list[Hyper]:
    """``count`` hyperparameters drawn from the Laplace approximation of their posterior at ``hyper``.

    The Hessian of the negative log posterior in the raw (log) hyperparameters comes from central
    differences of its closed-form gradient; its eigenvalues are floored at the inverse of the
    lengthscale prior's variance (the posterior no wider than the prior where the data say
    nothing, as at a bound). Draws come in antithetic pairs around ``hyper``, within the bounds.
    """
    ard = hyper.lengthscale.size > 1 or x.shape[1] == 1
    objective = _Objective(x, y, noise_floor, noise_prior_loc, ard=ard)
    centre = objective.vector(hyper)
    size = centre.size
    hessian = np.zeros((size, size))
    for i in range(size):
        step = np.zeros(size)
        step[i] = LAPLACE_STEP
        hessian[i] = (objective(centre + step)[1] - objective(centre - step)[1]) / (2 * LAPLACE_STEP)
    hessian = 0.5 * (hessian + hessian.T) * x.shape[0]  # the objective is per row
    values, vectors = np.linalg.eigh(hessian)
    values = np.maximum(values, 1.0 / LENGTHSCALE_PRIOR_SCALE**2)
    rng = np.random.default_rng(list(seed))
    draws = []
    for _ in range((count + 1) // 2):
        offset = vectors @ (rng.standard_normal(size) / np.sqrt(values))
        draws += [objective.hyper(centre + offset), objective.hyper(centre - offset)]
    return draws[:count]


class _Posterior:
    """The exact GP posterior of standardised rows under one set of hyperparameters."""

    def __init__(self, x: torch.Tensor, z: torch.Tensor, hyper: Hyper, noise_floor: float) -> None:
        self.kernel, likelihood = make_modules(x.shape[1], noise_floor, ard=hyper.lengthscale.size == x.shape[1])
        set_hyper(self.kernel, likelihood, hyper)
        self.kernel.eval()
        self.x = x
        with torch.no_grad():
            n = x.shape[0]
            covariance = self.kernel.forward(x, x) + likelihood.noise * torch.eye(n, dtype=DTYPE)
            try:
                self.chol = psd_safe_cholesky(covariance)
            except (NotPSDError, NanError) as error:
                raise GprError(f'the fitted kernel matrix cannot be factorised: {error}') from error
            self.alpha = torch.cholesky_solve(z.unsqueeze(-1), self.chol).squeeze(-1)
        self.outputscale = self.kernel.outputscale.item()
        self.noise = likelihood.noise.item()

    def predict(self, xs: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """The latent mean and variance (standardised units) at the rows ``xs``."""
        with torch.no_grad():
            cross = self.kernel.forward(xs, self.x)
            mean = cross @ self.alpha
            v = torch.linalg.solve_triangular(self.chol, cross.T, upper=False)
            var_f = (self.outputscale - (v * v).sum(0)).clamp_min(0.0)
        return mean.numpy(), var_f.numpy()


class FittedGp:
    """An immutable fitted working model: answers predictions (eq. 13) in millimetres."""

    def __init__(self, *, features: np.ndarray, x_mean: np.ndarray, x_std: np.ndarray, y_mean: float,
                 y_std: float, hyper: Hyper, x_train: np.ndarray, y_train: np.ndarray, noise_floor: float,
                 version: int, variance_scale: float = 1.0, noise_trend: float = 0.0, hyper_draws: int = 0,
                 noise_prior_loc: float = -4.0) -> None:
        self.features = np.asarray(features, np.int64)
        self.x_mean, self.x_std = x_mean[self.features], x_std[self.features]
        self.y_mean, self.y_std = y_mean, y_std
        self.hyper, self.noise_floor = hyper, noise_floor
        self.version = version
        self.dataset_size = int(x_train.shape[0])
        self.variance_scale = variance_scale
        with torch.no_grad():
            self._x = torch.as_tensor(self._standardise(x_train))
            z = torch.as_tensor((y_train - y_mean) / y_std)
        self._central = _Posterior(self._x, z, hyper, noise_floor)
        n = self._x.shape[0]
        chol, alpha = self._central.chol, self._central.alpha
        # log p(y | x) in mm units (the working model's evidence, without the priors)
        self.log_marginal_likelihood = float(
            -0.5 * (z @ alpha) - torch.log(torch.diagonal(chol)).sum()
            - 0.5 * n * math.log(2 * math.pi) - n * math.log(y_std))
        self._noise = self._central.noise
        self.noise_trend = (NoiseTrend.fit(self._x.numpy(), alpha.numpy(),
                                           torch.diagonal(torch.cholesky_inverse(chol)).numpy(),
                                           noise_trend) if noise_trend > 0.0 else None)
        # With hyper_draws the prediction averages the posteriors of hyperparameters drawn around the
        # fitted ones (GprConfig.hyper_draws); the draws are seeded by the fit, so a restored model
        # answers the same.
        self._draws = [_Posterior(self._x, z, draw, noise_floor)
                       for draw in laplace_draws(self._x, z, hyper, noise_floor, noise_prior_loc, count=hyper_draws,
                                                 seed=(version, self.dataset_size))] if hyper_draws > 0 else []

    def _standardise(self, x: np.ndarray) -> np.ndarray:
        return (x[:, self.features] - self.x_mean) / self.x_std

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mean, std of f and std of y (mm) for the rows of ``x`` (all ``d`` columns)."""
        xs = torch.as_tensor(self._standardise(np.asarray(x, float)))
        if self._draws:
            # The mixture of the draws' posteriors: its variance is their mean variance plus the
            # spread of their means (what the hyperparameters' uncertainty adds).
            parts = [posterior.predict(xs) for posterior in self._draws]
            means = np.stack([mean for mean, _ in parts])
            mean = means.mean(0)
            var_f = np.stack([var for _, var in parts]).mean(0) + means.var(0)
            noise_level = float(np.mean([posterior.noise for posterior in self._draws]))
        else:
            mean, var_f = self._central.predict(xs)
            noise_level = self._noise
        mean_mm = mean * self.y_std + self.y_mean
        scale = math.sqrt(self.variance_scale) * self.y_std
        std_f = np.sqrt(var_f) * scale
        noise = noise_level * (self.noise_trend.factor(xs.numpy()) if self.noise_trend is not None else 1.0)
        std_y = np.sqrt(var_f + noise) * scale
        if not (np.all(np.isfinite(mean_mm)) and np.all(np.isfinite(std_f)) and np.all(np.isfinite(std_y))):
            raise GprError('the prediction is not finite (features far outside the training data?)')
        return mean_mm, std_f, std_y

    @property
    def noise_std_mm(self) -> float:
        return math.sqrt(self._noise * self.variance_scale) * self.y_std


@dataclass(frozen=True)
class NoiseTrend:
    """How the noise variance grows or falls over the working features: a factor exp(w . x - c).

    Fitted to the training rows' leave-one-out residuals, which an exact GP gives in closed form:
    the i-th held-out residual over its predictive std, squared, is alpha_i^2 / [K^-1]_ii, and it is
    chi-squared with one degree of freedom times the true variance over the model's. Its log-linear
    trend is the maximum a posteriori of that (a gamma GLM with a log link) under a N(0, prior^2) prior
    on each weight. The constant c makes the factor's mean over the training rows 1: the level of
    the variance stays the calibration's (the cross-validation), only its shape over the inputs is
    this. The factor is bounded to [1/20, 20] (after c) and the inputs to +-6 std.
    """

    weights: np.ndarray
    offset: float

    BOUND: ClassVar[float] = 20.0
    REACH: ClassVar[float] = 6.0

    @classmethod
    def fit(cls, x: np.ndarray, alpha: np.ndarray, inverse_diagonal: np.ndarray, prior: float) -> NoiseTrend:
        ratio = alpha**2 / np.maximum(inverse_diagonal, 1e-300)
        z = np.clip(x, -cls.REACH, cls.REACH)
        d = z.shape[1]

        def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
            eta = theta[0] + z @ theta[1:]
            scaled = ratio * np.exp(-eta)
            # -log p of chi-squared(1) x exp(eta) (shape 1/2), and the prior on the weights
            value = 0.5 * float(np.sum(scaled + eta)) + 0.5 * float(theta[1:] @ theta[1:]) / prior**2
            residual = 0.5 * (1.0 - scaled)
            gradient = np.concatenate([[residual.sum()], z.T @ residual + theta[1:] / prior**2])
            return value, gradient

        start = np.zeros(d + 1)
        start[0] = math.log(max(float(ratio.mean()), 1e-12))
        theta = minimize(objective, start, jac=True, method='L-BFGS-B').x
        weights = theta[1:]
        offset = math.log(float(np.mean(np.exp(np.clip(z @ weights, -50.0, 50.0)))))
        return cls(weights, offset)

    def factor(self, x: np.ndarray) -> np.ndarray:
        eta = np.clip(x, -self.REACH, self.REACH) @ self.weights - self.offset
        return np.exp(np.clip(eta, -math.log(self.BOUND), math.log(self.BOUND)))


@dataclass
class FitReport:
    """What a fit did: its kind, time, selection and quality figures."""

    version: int
    cold: bool
    fit_time_s: float
    dataset_size: int
    selected: list[int]
    newly_selected: list[int]
    selection_overlap: float  # Jaccard index of this and the previous FS
    log_marginal_likelihood: float  # of the working model, in mm units
    noise_std_mm: float
    variance_scale: float = 1.0  # the cross-validated calibration of the predictive variance
    # 'cold', 'warm' (selection and hyperparameters refitted), 'working' (hyperparameters of the
    # working model only) or 'posterior' (the hyperparameters kept, the posterior of every row)
    kind: str = ''


@dataclass(frozen=True)
class Prediction:
    """What a fit predicts for n rows: mm, and the fit it came from."""

    mean: np.ndarray
    std_f: np.ndarray  # of the latent function: what more labels can reduce
    std_y: np.ndarray  # of a new measurement: std_f with the noise
    dataset_size: int
    version: int


@dataclass
class _FitState:
    x_mean: np.ndarray | None = None
    x_std: np.ndarray | None = None
    hyper_all: Hyper | None = None
    hyper_working: Hyper | None = None
    selected: list[int] = field(default_factory=list)
    cold_size: int = 0
    selection_size: int = 0  # dataset size at the last feature selection (stage A)
    hyper_size: int = 0  # ... and at the last fit of the working model's hyperparameters
    variance_scale: float = 1.0
    # Sums of squared z-scores (unit variance scale) and their counts: the last cold fit's
    # cross-validation, and the rows scored before they were learnt.
    cv_squares: float = 0.0
    cv_count: int = 0
    prequential_squares: float = 0.0
    prequential_count: int = 0


class GprModel:
    """One named model: its labelled dataset, the fitting state and the current fit.

    Not thread-safe for writers: one ``add``/``fit``/``reset`` at a time. ``fitted`` is replaced
    atomically at the end of a fit, so readers may predict from it while another thread fits.
    """

    def __init__(self, name: str, config: GprConfig | None = None) -> None:
        self.name = name
        self.config = config or GprConfig()
        # Processes a cold fit's calibration folds may run on (gpr_service.fit_pool; None: this one).
        self.pool: Executor | None = None
        self.reset()

    def reset(self) -> None:
        self.ids: list[str] = []
        self.x = np.zeros((0, 0))
        self.y = np.zeros(0)
        self.feature_names: list[str] = []
        self.version = 0
        self.fitted: FittedGp | None = None
        self.state = _FitState()
        self.last_report: FitReport | None = None

    @property
    def size(self) -> int:
        return len(self.ids)

    @property
    def num_features(self) -> int:
        return len(self.feature_names)

    # ----- requests

    def check_rows(self, x: Any, names: Sequence[str] = (), rows: int | None = None,
                   expected: list[str] | None = None) -> np.ndarray:
        """``x`` (an (n, d) array, or one row of d) as float rows, or GprError saying what is wrong.

        ``names`` are the columns' names if the caller gives them; ``expected`` are the names the
        columns must have (default: the model's, if any).
        """
        expected = self.feature_names if expected is None else expected
        try:
            values = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as error:
            raise GprError(f'feature rows must be rows of numbers of one length: {error}') from None
        if values.ndim > 2:
            raise GprError(f'feature rows must be a 2-D array, got {values.ndim} dimensions')
        x = np.atleast_2d(values)
        if x.size == 0:
            raise GprError('no feature rows in the request')
        num_features = x.shape[1]
        if rows is not None and x.shape[0] != rows:
            raise GprError(f'{x.shape[0]} feature rows but {rows} sample ids')
        if expected and num_features != len(expected):
            raise GprError(f'wrong feature count: {num_features}, model {self.name!r} has {len(expected)}')
        if names and len(names) != num_features:
            raise GprError(f'{len(names)} feature names for {num_features} features')
        if names and expected and list(names) != expected:
            column = next(i for i, (a, b) in enumerate(zip(names, expected, strict=True)) if a != b)
            raise GprError(f'feature names differ from the model\'s at column {column}: '
                           f'{names[column]!r}, expected {expected[column]!r}')
        bad = np.argwhere(~np.isfinite(x))
        if bad.size:
            row, column = bad[0]
            label = (expected or list(names) or [str(i) for i in range(num_features)])[column]
            raise GprError(f'{len(bad)} non-finite feature values (first: row {row}, feature {label!r} = '
                           f'{x[row, column]})')
        return x

    def add(self, ids: Sequence[str], x: Any, y: Any, names: Sequence[str] = (), *, replace: bool = False) -> None:
        """Append (or with ``replace``, substitute) labelled rows; refuse bad ones, changing nothing."""
        ids, names = list(ids), list(names)
        if not ids:
            raise GprError('no sample ids in the request')
        if len(ids) + (0 if replace else self.size) > self.config.max_dataset_rows:
            raise GprError(f'{len(ids)} rows would make the dataset {len(ids) + (0 if replace else self.size)} '
                           f'rows, beyond max_dataset_rows {self.config.max_dataset_rows}')
        if (replace or not self.feature_names) and not names:
            raise GprError('feature_names are required on the first Train of a model and with replace')
        if len(set(names)) != len(names):
            raise GprError('feature names are not unique')
        x = self.check_rows(x, names, rows=len(ids), expected=names if replace else None)
        # (A prediction far outside the data is answered; a training row there would break the scaling.)
        huge = np.argwhere(np.abs(x) > MAX_ABS_FEATURE)
        if huge.size:
            row, column = huge[0]
            raise GprError(f'{len(huge)} feature values beyond +-{MAX_ABS_FEATURE:g} (first: sample {ids[row]!r}, '
                           f'feature {(names or self.feature_names)[column]!r} = {x[row, column]:g})')
        y = self._check_targets(ids, y)
        if any(not i for i in ids):
            raise GprError('an empty sample id')
        seen = set() if replace else set(self.ids)
        for sample in ids:
            if sample in seen:
                raise GprError(f'duplicate sample id {sample!r}')
            seen.add(sample)
        if replace:
            self.reset_dataset(names)
        elif not self.feature_names:
            self.feature_names = names
        self.ids.extend(ids)
        self.x = x.copy() if self.x.size == 0 else np.vstack([self.x, x])
        self.y = np.concatenate([self.y, y])

    def _check_targets(self, ids: Sequence[str], y: Any) -> np.ndarray:
        try:
            y = np.asarray(y, dtype=float)
        except (TypeError, ValueError) as error:
            raise GprError(f'targets are not numbers: {error}') from error
        # One target per row: a vector, or a column as scikit-learn's y may be; a matrix is not.
        if y.ndim > 2 or (y.ndim == 2 and y.shape[1] != 1):
            raise GprError(f'targets of shape {y.shape}: expected one per sample id')
        y = y.reshape(-1)
        if y.size != len(ids):
            raise GprError(f'{y.size} targets for {len(ids)} sample ids')
        if not np.all(np.isfinite(y)):
            raise GprError(f'non-finite target for sample {ids[int(np.argmin(np.isfinite(y)))]!r}')
        if np.any(np.abs(y) > self.config.max_abs_target_mm):
            worst = int(np.argmax(np.abs(y)))
            raise GprError(f'target {y[worst]:g} mm of sample {ids[worst]!r} is beyond max_abs_target_mm '
                           f'{self.config.max_abs_target_mm:g}')
        return y

    def train(self, ids: Sequence[str], x: Any, y: Any, names: Sequence[str] = (), *, replace: bool = False,
              defer_fit: bool = False) -> FitReport | None:
        """Add labelled rows and refit (table 2, lines 12-13), or only add them with ``defer_fit``.

        A refused request (GprError before anything changed) leaves the model as it was. If the
        rows were good but the fit fails, the rows stay and the previous fit keeps answering.
        A request repeating rows the model already holds, id for id and value for value (a client
        retrying after a lost answer), changes nothing and returns the last fit's report.
        """
        if not replace and self._holds(ids, x, y):
            return None if defer_fit else self.last_report
        after = len(ids) + (0 if replace else self.size)
        if not defer_fit and after < self.config.min_fit_samples:
            self.check_rows(x, names, rows=len(ids), expected=list(names) if replace else None)  # a bad row first
            raise GprError(f'too few samples to fit: {after} < min_fit_samples {self.config.min_fit_samples} '
                           f'(send them with defer_fit to collect them first)')
        previous = None if replace else self.fitted
        self.add(ids, x, y, names, replace=replace)
        if previous is not None and self.config.prequential_calibration:
            self._score_prequentially(previous, slice(self.size - len(ids), self.size))
        if defer_fit:
            return None
        try:
            return self.fit(cold=True if replace else None)
        except GprError as error:
            raise GprError(f'the {len(ids)} rows were added (dataset {self.size}) but the fit failed: {error}; '
                           f'predictions still come from version {self.fitted.version if self.fitted else "none"}'
                           ) from error

    def _holds(self, ids: Sequence[str], x: Any, y: Any) -> bool:
        where = {sample: i for i, sample in enumerate(self.ids)}
        if not ids or any(sample not in where for sample in ids):
            return False
        rows = [where[sample] for sample in ids]
        try:  # targets read as add() reads them (a column too); a bad request is add()'s to refuse
            x, y = np.atleast_2d(np.asarray(x, dtype=float)), self._check_targets(ids, y)
        except (TypeError, ValueError, GprError):
            return False
        return (x.shape == (len(ids), self.num_features)
                and bool(np.array_equal(self.x[rows], x)) and bool(np.array_equal(self.y[rows], y)))

    def _score_prequentially(self, previous: FittedGp, added: slice) -> None:
        try:
            mean, _, std_y = previous.predict(self.x[added])
        except GprError:
            return  # rows the previous fit cannot predict say nothing about its calibration
        squares = ((self.y[added] - mean) / std_y) ** 2 * previous.variance_scale
        self.state.prequential_squares += float(squares.sum())
        self.state.prequential_count += squares.size

    def reset_dataset(self, names: list[str]) -> None:
        version = self.version
        self.reset()
        self.version = version  # versions never repeat within a model's life
        self.feature_names = names

    def predict(self, x: Any, names: Sequence[str] = ()) -> Prediction:
        """The current fit's prediction of the rows ``x`` ((n, d), or one row of d)."""
        fitted = self.fitted
        if fitted is None:
            raise GprError(f'model {self.name!r} has not been fitted yet (dataset {self.size} rows, '
                           f'a fit needs {self.config.min_fit_samples})')
        rows = self.check_rows(x, names)
        if rows.shape[0] > self.config.max_predict_rows:
            raise GprError(f'{rows.shape[0]} rows in one Predict, beyond max_predict_rows '
                           f'{self.config.max_predict_rows}')
        mean, std_f, std_y = fitted.predict(rows)
        return Prediction(mean, std_f, std_y, fitted.dataset_size, fitted.version)

    # ----- fitting

    def needs_cold_fit(self) -> bool:
        state = self.state
        return (state.hyper_all is None or state.cold_size == 0
                or self.size >= state.cold_size * (1.0 + self.config.cold_refit_growth))

    def fit(self, cold: bool | None = None) -> FitReport:
        """Both stages on the whole dataset; the new fit replaces ``fitted`` when it succeeds."""
        config = self.config
        if self.size < config.min_fit_samples:
            raise GprError(f'too few samples to fit: {self.size} < min_fit_samples {config.min_fit_samples}')
        began = time.perf_counter()
        cold = self.needs_cold_fit() if cold is None else cold
        state = self.state
        if state.x_mean is None or state.x_std is None:
            state.x_mean = self.x.mean(0)
            spread = self.x.std(0)
            state.x_std = np.where(spread > 1e-12 * np.maximum(1.0, np.abs(state.x_mean)), spread, 1.0)
        y_mean, y_std = float(self.y.mean()), float(self.y.std())
        y_std = y_std if y_std > config.noise_floor_mm else config.noise_floor_mm
        scaling = _Scaling(state.x_mean, state.x_std, y_mean, y_std, config)
        x, y = scaling.tensors(self.x, self.y)
        rng = np.random.default_rng([config.seed, self.size])
        select = cold or state.hyper_working is None or self.size - state.selection_size >= config.selection_every
        folds: _Folds | None = None
        if select or self.size - state.hyper_size >= config.hyper_every:
            kind = 'cold' if cold else 'warm' if select else 'working'
            folds = self._folds(scaling) if cold else None  # under way in the pool meanwhile
            try:
                hyper_all, newly, selected, hyper_working = _stages(x, y, state, cold=cold, scaling=scaling,
                                                                      rng=rng, restarts=config.restarts, select=select)
            except BaseException:
                if folds is not None:
                    folds.cancel()
                raise
            state.hyper_size = self.size
            if select:
                state.selection_size = self.size
        else:
            assert state.hyper_working is not None
            kind, hyper_all, newly, selected, hyper_working = ('posterior', state.hyper_all, [], state.selected,
                                                               state.hyper_working)
        if cold:
            state.cv_squares, state.cv_count = folds.result() if folds is not None else (0.0, 0)
        variance_scale = self._variance_scale(cold)
        fitted = FittedGp(features=np.array(selected), x_mean=state.x_mean, x_std=state.x_std, y_mean=y_mean,
                          y_std=y_std, hyper=hyper_working, x_train=self.x, y_train=self.y, noise_floor=scaling.floor,
                          version=self.version + 1, variance_scale=variance_scale, noise_trend=config.noise_trend,
                          hyper_draws=config.hyper_draws, noise_prior_loc=scaling.noise_loc)
        overlap = _jaccard(state.selected, selected)
        state.hyper_all, state.hyper_working, state.selected = hyper_all, hyper_working, selected
        state.variance_scale = variance_scale
        if cold:
            state.cold_size = self.size
        self.version += 1
        self.fitted = fitted
        self.last_report = FitReport(self.version, cold, time.perf_counter() - began, self.size, selected, newly,
                                     overlap, fitted.log_marginal_likelihood, fitted.noise_std_mm, variance_scale,
                                     kind)
        return self.last_report

    def _variance_scale(self, cold: bool) -> float:
        """The calibration's z-scores pooled with the history's prior for the last cold fit's size."""
        config, state = self.config, self.state
        if not state.cv_count + state.prequential_count:  # too few rows, or a model saved before the sums
            return 1.0 if cold else state.variance_scale
        prior_rows = config.variance_scale_prior_rows
        prior = config.variance_scale_prior_at(self.size if cold else state.cold_size)
        return ((state.cv_squares + state.prequential_squares + prior_rows * prior)
                / (state.cv_count + state.prequential_count + prior_rows))

    def _folds(self, scaling: _Scaling) -> _Folds | None:
        """The calibration's cross-validation, begun (None with too few rows).

        Each fold is predicted by the whole fit, selection included, made again without it: the rows
        a selection was made on cannot judge it (features chosen for the noise of those rows fit
        them and no others), and the marginal likelihood alone over-trusts such a fit.
        """
        folds = self.config.calibration_folds
        if not folds or self.size < 4 * folds:
            return None
        jobs = []
        for fold in range(folds):
            held = np.arange(self.size) % folds == fold
            jobs.append(Fold(self.x[~held], self.y[~held], self.x[held], self.y[held], scaling,
                             (self.config.seed, self.size, fold)))
        return _Folds(jobs, self.pool)

    # ----- persistence (see store.py for the file)

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(JSON-able metadata, arrays) holding everything needed to answer exactly as now."""
        meta: dict[str, Any] = {'name': self.name, 'config': asdict(self.config), 'version': self.version,
                                'feature_names': self.feature_names, 'selected': self.state.selected,
                                'cold_size': self.state.cold_size, 'variance_scale': self.state.variance_scale,
                                'selection_size': self.state.selection_size, 'hyper_size': self.state.hyper_size,
                                'calibration': [self.state.cv_squares, self.state.cv_count,
                                                self.state.prequential_squares, self.state.prequential_count]}
        arrays = {'ids': np.array(self.ids, dtype=str), 'x': self.x, 'y': self.y}
        state = self.state
        if state.x_mean is not None and state.x_std is not None:
            arrays.update(x_mean=state.x_mean, x_std=state.x_std)
        if state.hyper_all is not None:
            arrays.update(state.hyper_all.to_state('all'))
        if state.hyper_working is not None:
            arrays.update(state.hyper_working.to_state('working'))
        fitted = self.fitted
        if fitted is not None:
            meta['fitted'] = {'version': fitted.version, 'dataset_size': fitted.dataset_size,
                              'y_mean': fitted.y_mean, 'y_std': fitted.y_std, 'noise_floor': fitted.noise_floor,
                              'features': fitted.features.tolist(), 'variance_scale': fitted.variance_scale}
            arrays.update(fitted.hyper.to_state('fitted'))
        if self.last_report is not None:
            meta['last_report'] = asdict(self.last_report)
        return meta, arrays

    @classmethod
    def from_state(cls, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> GprModel:
        model = cls(str(meta['name']), GprConfig(**meta['config']))
        model.ids = [str(i) for i in arrays['ids']]
        model.x, model.y = np.asarray(arrays['x'], float), np.asarray(arrays['y'], float)
        if model.x.shape[0] != len(model.ids) or model.y.shape[0] != len(model.ids):
            raise GprError('the dataset arrays disagree in length')
        model.feature_names = list(meta['feature_names'])
        model.version = int(meta['version'])
        state = model.state
        state.selected, state.cold_size = [int(i) for i in meta['selected']], int(meta['cold_size'])
        # Files written before these sizes were kept: as if selected and fitted at the last cold fit.
        state.selection_size = int(meta.get('selection_size', state.cold_size))
        state.hyper_size = int(meta.get('hyper_size', state.cold_size))
        state.variance_scale = float(meta.get('variance_scale', 1.0))
        cv_squares, cv_count, prequential_squares, prequential_count = meta.get('calibration', [0.0, 0, 0.0, 0])
        state.cv_squares, state.cv_count = float(cv_squares), int(cv_count)
        state.prequential_squares, state.prequential_count = float(prequential_squares), int(prequential_count)
        if 'x_mean' in arrays:
            state.x_mean, state.x_std = np.asarray(arrays['x_mean'], float), np.asarray(arrays['x_std'], float)
        if 'all_lengthscale' in arrays:
            state.hyper_all = Hyper.from_state(arrays, 'all')
        if 'working_lengthscale' in arrays:
            state.hyper_working = Hyper.from_state(arrays, 'working')
        fitted = meta.get('fitted')
        if fitted is not None:
            size = int(fitted['dataset_size'])
            assert state.x_mean is not None and state.x_std is not None
            model.fitted = FittedGp(
                features=np.array(fitted['features']), x_mean=state.x_mean, x_std=state.x_std,
                y_mean=float(fitted['y_mean']), y_std=float(fitted['y_std']), hyper=Hyper.from_state(arrays, 'fitted'),
                x_train=model.x[:size], y_train=model.y[:size], noise_floor=float(fitted['noise_floor']),
                version=int(fitted['version']), variance_scale=float(fitted.get('variance_scale', 1.0)),
                noise_trend=model.config.noise_trend, hyper_draws=model.config.hyper_draws,
                noise_prior_loc=2.0 * math.log(model.config.noise_prior_mm / float(fitted['y_std'])))
        if 'last_report' in meta:
            model.last_report = FitReport(**meta['last_report'])
        return model


@dataclass(frozen=True)
class Fold:
    """One fold of the calibration: the rows it trains on and those it holds out."""

    x_train: np.ndarray
    y_train: np.ndarray
    x_held: np.ndarray
    y_held: np.ndarray
    scaling: _Scaling
    seed: tuple[int, ...]


def fold_squares(fold: Fold) -> np.ndarray:
    """Stages A and B fitted cold on a fold's training rows; the held rows' squared z-scores under
    that fit (a worker process's job, or the node's own)."""
    scaling = fold.scaling
    x, y = scaling.tensors(fold.x_train, fold.y_train)
    rng = np.random.default_rng(list(fold.seed))
    _, _, selected, hyper = _stages(x, y, _FitState(), cold=True, scaling=scaling, rng=rng, restarts=1)
    model = FittedGp(features=np.array(selected), x_mean=scaling.x_mean, x_std=scaling.x_std,
                     y_mean=scaling.y_mean, y_std=scaling.y_std, hyper=hyper, x_train=fold.x_train,
                     y_train=fold.y_train, noise_floor=scaling.floor, version=0,
                     noise_trend=scaling.config.noise_trend, hyper_draws=scaling.config.hyper_draws,
                     noise_prior_loc=scaling.noise_loc)
    mean, _, std_y = model.predict(fold.x_held)
    return np.asarray(((fold.y_held - mean) / std_y) ** 2)


class _Folds:
    """The calibration's folds, handed to a pool at once; :meth:`result` computes here each one still
    waiting in the pool (the last first; the pool hands a worker its next one ahead, which cannot be
    taken back) and waits for the rest. A broken pool costs only time; :meth:`cancel` drops what a
    failed fit leaves."""

    def __init__(self, jobs: list[Fold], pool: Executor | None) -> None:
        self._jobs = jobs
        self._futures: list[Future[np.ndarray] | None] = [None] * len(jobs)
        if pool is not None:
            try:
                self._futures = [pool.submit(fold_squares, job) for job in jobs]
            except (BrokenExecutor, RuntimeError):  # broken, or shut down with its node
                self._futures = [None] * len(jobs)

    def result(self) -> tuple[float, int]:
        """The sum of the held-out squared z-scores and their count."""
        squares: list[np.ndarray | None] = [None] * len(self._jobs)
        try:
            for index in reversed(range(len(self._jobs))):
                future = self._futures[index]
                if future is None or future.cancel():
                    squares[index] = fold_squares(self._jobs[index])
            for index, future in enumerate(self._futures):
                if squares[index] is None and future is not None:
                    try:
                        squares[index] = future.result()
                    except BrokenExecutor:  # the worker died: the fold again, here
                        squares[index] = fold_squares(self._jobs[index])
        finally:
            self.cancel()
        every = np.concatenate([s for s in squares if s is not None])
        return float(every.sum()), int(every.size)

    def cancel(self) -> None:
        """Drop the folds still waiting in the pool (a fold under way runs to its end)."""
        for future in self._futures:
            if future is not None:
                future.cancel()


@dataclass(frozen=True)
class _Scaling:
    """The standardisation of a dataset and the noise's floor and prior in its units."""

    x_mean: np.ndarray
    x_std: np.ndarray
    y_mean: float
    y_std: float
    config: GprConfig

    @property
    def floor(self) -> float:
        return (self.config.noise_floor_mm / self.y_std) ** 2

    @property
    def noise_loc(self) -> float:
        return 2.0 * math.log(self.config.noise_prior_mm / self.y_std)

    def tensors(self, x: np.ndarray, y: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.as_tensor((x - self.x_mean) / self.x_std), torch.as_tensor((y - self.y_mean) / self.y_std)


def _stages(x: torch.Tensor, y: torch.Tensor, state: _FitState, *, cold: bool, scaling: _Scaling,
            rng: np.random.Generator, restarts: int,
            select: bool = True) -> tuple[Hyper | None, list[int], list[int], Hyper]:
    """Stage A (ARD on every feature, selection grown from ``state.selected``; skipped unless
    ``select``) and stage B (the working model on the selection), from ``state``'s
    hyperparameters unless ``cold``."""
    config, floor, noise_loc = scaling.config, scaling.floor, scaling.noise_loc
    d = x.shape[1]
    if not select and not cold and state.selected:
        selected, newly, hyper_all = list(state.selected), [], state.hyper_all
    elif d <= config.min_feature_subset:
        selected, newly, hyper_all = list(range(d)), list(range(d)), None
    else:
        default = Hyper(np.full(d, math.sqrt(d)), 1.0, max(0.1, 2 * floor))
        if cold:
            starts = [default] + [Hyper(default.lengthscale * np.exp(rng.normal(0, 0.5, d)), 1.0, 0.1)
                                  for _ in range(restarts - 1)]
            if state.hyper_all is not None:
                starts.append(state.hyper_all)
            hyper_all, _ = fit_hyper(x, y, starts, floor, config.cold_maxiter, noise_prior_loc=noise_loc,
                                     ftol=config.selection_ftol)
        else:
            assert state.hyper_all is not None
            hyper_all, _ = fit_hyper(x, y, [state.hyper_all], floor, config.warm_maxiter, noise_prior_loc=noise_loc,
                                     ftol=config.selection_ftol)
        newly = select_features(hyper_all.lengthscale, config)
        selected = grow_subset(state.selected, newly, hyper_all.lengthscale, config.max_feature_subset)

    working = state.hyper_working
    noise = working.noise if working else max(0.1, 2 * floor)
    if config.working_kernel == 'se':
        isotropic = np.array([math.sqrt(len(selected))])
        starts = [Hyper(working.lengthscale[:1] if working is not None and working.lengthscale.size == 1
                        else isotropic, working.outputscale if working else 1.0, noise)]
        if cold:
            starts.append(Hyper(isotropic, 1.0, max(0.1, 2 * floor)))
    else:
        previous = dict(zip(state.selected, working.lengthscale, strict=True)) \
            if working is not None and working.lengthscale.size == len(state.selected) else {}
        source = hyper_all.lengthscale if hyper_all is not None else np.full(d, math.sqrt(d))
        starts = [Hyper(np.array([previous.get(i, source[i]) for i in selected]),
                        working.outputscale if working else 1.0, noise)]
        if cold:
            starts.append(Hyper(np.full(len(selected), math.sqrt(len(selected))), 1.0, max(0.1, 2 * floor)))
    hyper_working, _ = fit_hyper(x[:, selected], y, starts, floor,
                                 config.cold_maxiter if cold else config.working_warm_maxiter,
                                 noise_prior_loc=noise_loc)
    return hyper_all, newly, selected, hyper_working


def select_features(lengthscale: np.ndarray, config: GprConfig) -> list[int]:
    """The most relevant features (relevance 1/l^2) holding ``relevance_mass`` of the total,
    at least ``min_feature_subset``, at most ``max_feature_subset``; in order of relevance.

    >>> select_features(np.array([10.0, 1.0, 100.0, 2.0]), GprConfig(min_feature_subset=1, relevance_mass=0.9))
    [1, 3]
    """
    relevance = 1.0 / np.asarray(lengthscale, float) ** 2
    order = np.argsort(-relevance, kind='stable')
    mass = np.cumsum(relevance[order]) / relevance.sum()
    count = int(np.searchsorted(mass, config.relevance_mass - 1e-12) + 1)
    count = min(max(count, config.min_feature_subset), config.max_feature_subset, len(order))
    return [int(i) for i in order[:count]]


def grow_subset(previous: list[int], newly: list[int], lengthscale: np.ndarray, maximum: int) -> list[int]:
    """The previous subset plus the newly selected features, the least relevant dropped above
    ``maximum``; in column order.

    >>> grow_subset([0, 5], [2, 5], np.array([1.0, 9, 2, 9, 9, 3]), maximum=3)
    [0, 2, 5]
    >>> grow_subset([0, 5], [2, 5], np.array([1.0, 9, 2, 9, 9, 3]), maximum=2)
    [0, 2]
    """
    union = sorted(set(previous) | set(newly))
    if len(union) > maximum:
        union = sorted(sorted(union, key=lambda i: (lengthscale[i], i))[:maximum])
    return union


def _jaccard(a: list[int], b: list[int]) -> float:
    if not a and not b:
        return 1.0
    return len(set(a) & set(b)) / len(set(a) | set(b))


def limit_threads(count: int) -> None:
    """Limit torch's and the BLAS libraries' threads, process wide (1 lets two models fit on two
    cores; OpenBLAS threads otherwise spin on the other core during scipy's small vector work)."""
    torch.set_num_threads(max(1, count))
    threadpoolctl.threadpool_limits(max(1, count))
