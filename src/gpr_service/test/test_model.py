"""The GP model library: the objective and predictions against independent computations, feature
recovery, warm starts, numerical safety and every bad request."""

from __future__ import annotations

import math

import gpytorch
import numpy as np
import pytest
import torch
from linear_operator.utils.warnings import NumericalWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from gpr_service.model import (
    DTYPE,
    PRIOR_REFERENCE_ROWS,
    FittedGp,
    GprConfig,
    GprError,
    GprModel,
    Hyper,
    laplace_draws,
    make_modules,
    negative_objective,
    set_hyper,
)


def names(d: int) -> list[str]:
    return [f'f{i:03d}' for i in range(d)]


def sparse_problem(n: int, d: int, relevant: tuple[int, ...], seed: int = 0,
                   noise: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Independent features; the depth depends smoothly on ``relevant`` ones only."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, d))
    weights = np.linspace(1.0, 0.6, len(relevant))
    y = 2.0 + 0.1 * np.sum(weights * np.sin(x[:, list(relevant)]), axis=1) + noise * rng.normal(size=n)
    return x, y


class ExactGp(gpytorch.models.ExactGP):
    """GPyTorch's own exact GP with a zero mean and the given modules (the reference)."""

    def __init__(self, x: torch.Tensor, y: torch.Tensor, kernel: gpytorch.kernels.Kernel,
                 likelihood: gpytorch.likelihoods.GaussianLikelihood) -> None:
        super().__init__(x, y, likelihood)
        self.mean_module = gpytorch.means.ZeroMean()
        self.covar_module = kernel

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def random_hyper(d: int, rng: np.random.Generator) -> Hyper:
    return Hyper(np.exp(rng.normal(0.5, 0.5, d)), 1.7, 0.05)


def test_objective_and_gradient_equal_gpytorchs_exact_mll() -> None:
    rng = np.random.default_rng(1)
    x, y = torch.as_tensor(rng.normal(size=(30, 6))), torch.as_tensor(rng.normal(size=30))
    kernel, likelihood = make_modules(6, 1e-4)
    set_hyper(kernel, likelihood, random_hyper(6, rng))
    value = negative_objective(kernel, likelihood, x, y, backward=True)
    ours = [p.grad.clone() for p in (kernel.base_kernel.raw_lengthscale, kernel.raw_outputscale,
                                     likelihood.noise_covar.raw_noise)]
    for parameter in list(kernel.parameters()) + list(likelihood.parameters()):
        parameter.grad = None
    reference = ExactGp(x, y, kernel, likelihood)
    reference.train()
    with gpytorch.settings.max_cholesky_size(10_000):
        mll = gpytorch.mlls.ExactMarginalLogLikelihood(likelihood, reference)(reference(x), y)
    (-mll).backward()
    assert value == pytest.approx(-mll.item(), rel=1e-10)
    theirs = [kernel.base_kernel.raw_lengthscale.grad, kernel.raw_outputscale.grad,
              likelihood.noise_covar.raw_noise.grad]
    for a, b in zip(ours, theirs, strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-8, atol=1e-12)


def fitted_at(hyper: Hyper, x: np.ndarray, y: np.ndarray) -> FittedGp:
    """A working model at fixed hyperparameters, on raw (not z-scored) inputs."""
    d = x.shape[1]
    return FittedGp(features=np.arange(d), x_mean=np.zeros(d), x_std=np.ones(d), y_mean=float(y.mean()),
                    y_std=float(y.std()), hyper=hyper, x_train=x, y_train=y, noise_floor=1e-6, version=1)


def test_predictions_equal_eq13_in_numpy_and_scikit_learn_and_gpytorch() -> None:
    rng = np.random.default_rng(2)
    x, y = sparse_problem(40, 5, (0, 2), seed=2, noise=0.02)
    hyper = random_hyper(5, rng)
    fitted = fitted_at(hyper, x, y)
    x_new = rng.normal(size=(7, 5)) * 1.5
    mean, std_f, std_y = fitted.predict(x_new)

    # Eq. 13 in numpy on standardised targets.
    z = (y - y.mean()) / y.std()

    def k(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        sq = (((a[:, None, :] - b[None, :, :]) / hyper.lengthscale) ** 2).sum(-1)
        return hyper.outputscale * np.exp(-0.5 * sq)
    inverse = np.linalg.inv(k(x, x) + hyper.noise * np.eye(len(x)))
    f_mean = k(x_new, x) @ inverse @ z
    f_cov = k(x_new, x_new) - k(x_new, x) @ inverse @ k(x, x_new)
    np.testing.assert_allclose(mean, f_mean * y.std() + y.mean(), rtol=1e-10)
    np.testing.assert_allclose(std_f, np.sqrt(np.diag(f_cov)) * y.std(), rtol=1e-8)
    np.testing.assert_allclose(std_y, np.sqrt(np.diag(f_cov) + hyper.noise) * y.std(), rtol=1e-8)

    # scikit-learn, same kernel, no optimisation; its std includes the white noise (our std_y).
    kernel = ConstantKernel(hyper.outputscale, 'fixed') * RBF(hyper.lengthscale, 'fixed') \
        + WhiteKernel(hyper.noise, 'fixed')
    sk = GaussianProcessRegressor(kernel, alpha=0.0, optimizer=None, normalize_y=True).fit(x, y)
    sk_mean, sk_std = sk.predict(x_new, return_std=True)
    np.testing.assert_allclose(mean, sk_mean, rtol=1e-9)
    np.testing.assert_allclose(std_y, sk_std, rtol=1e-7)

    # GPyTorch's exact prediction (no LOVE).
    kernel_t, likelihood = make_modules(5, 1e-6)
    set_hyper(kernel_t, likelihood, hyper)
    reference = ExactGp(torch.as_tensor(x), torch.as_tensor(z), kernel_t, likelihood)
    reference.eval()
    with torch.no_grad(), gpytorch.settings.max_cholesky_size(10_000), gpytorch.settings.fast_pred_var(False):
        latent = reference(torch.as_tensor(x_new, dtype=DTYPE))
        np.testing.assert_allclose(mean, latent.mean.numpy() * y.std() + y.mean(), rtol=1e-9)
        np.testing.assert_allclose(std_f, latent.variance.sqrt().numpy() * y.std(), rtol=1e-6)


def fitted_model(n: int = 60, d: int = 30, relevant: tuple[int, ...] = (3, 11, 17), **config: object) -> GprModel:
    x, y = sparse_problem(n, d, relevant)
    # The synthetic gauge is 0.005 mm good: its floor, not the cell's. Three relevant features among
    # ten selected: a sparse problem, where the working model needs a lengthscale per feature. The
    # cell's history (the variance-scale prior) is not this problem's: the cross-validation alone.
    model = GprModel('m', GprConfig(**{'min_feature_subset': 5, 'max_feature_subset': 10, 'noise_floor_mm': 0.001,
                                        'working_kernel': 'ard', 'variance_scale_prior_rows': 0.0,
                                        **config}))  # type: ignore[arg-type]
    model.train([f's{i}' for i in range(n)], x, y, names(d))
    return model


def test_a_noise_trend_follows_noise_that_grows_with_an_input_and_keeps_the_mean() -> None:
    rng = np.random.default_rng(7)
    x = rng.normal(size=(200, 3))
    # The noise's std grows four-fold along feature 1 (exp(0.7 x1)); feature 0 carries the depth.
    y = 2.0 + 0.1 * np.sin(x[:, 0]) + 0.02 * np.exp(0.7 * x[:, 1]) * rng.normal(size=200)
    hyper = Hyper(np.array([1.0, 50.0, 50.0]), 1.0, 0.3)
    plain = fitted_at(hyper, x, y)
    trended = FittedGp(features=np.arange(3), x_mean=np.zeros(3), x_std=np.ones(3), y_mean=float(y.mean()),
                       y_std=float(y.std()), hyper=hyper, x_train=x, y_train=y, noise_floor=1e-6, version=1,
                       noise_trend=0.5)
    assert plain.noise_trend is None and trended.noise_trend is not None
    weights = trended.noise_trend.weights
    # The variance's log grows by 1.4 per unit of x1; the prior and the mean's own error shrink it.
    assert 0.7 < weights[1] < 1.6 and abs(weights[0]) < 0.35 and abs(weights[2]) < 0.35
    probe = np.array([[0.0, -2.0, 0.0], [0.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    mean_plain, std_f_plain, std_y_plain = plain.predict(probe)
    mean, std_f, std_y = trended.predict(probe)
    np.testing.assert_array_equal(mean, mean_plain)  # only the noise's shape changes
    np.testing.assert_array_equal(std_f, std_f_plain)
    assert std_y[0] < std_y_plain[0] and std_y[2] > std_y_plain[2] and std_y[2] > 3 * std_y[0]
    # The factor's mean over the training rows is 1 (but where its bound clips it): the calibration
    # sets the level.
    assert np.mean(trended.noise_trend.factor(x)) == pytest.approx(1.0, rel=1e-2)
    # Far outside the data the factor is bounded.
    assert trended.noise_trend.factor(np.array([[0.0, 1e6, 0.0]]))[0] <= 20.0
    with pytest.raises(GprError, match='noise_trend must be finite and >= 0'):
        GprConfig(noise_trend=-1.0)


def test_a_model_with_a_noise_trend_predicts_the_same_after_saving() -> None:
    x, y = sparse_problem(60, 8, (0, 3), seed=4, noise=0.02)
    model = GprModel('m1', GprConfig(min_feature_subset=3, max_feature_subset=3, calibration_folds=0,
                                     noise_trend=0.3))
    model.train([f's{i}' for i in range(60)], x, y, names(8))
    again = GprModel.from_state(*model.to_state())
    assert model.fitted is not None and model.fitted.noise_trend is not None
    for a, b in zip(model.predict(x[:5]).std_y, again.predict(x[:5]).std_y, strict=True):
        assert a == pytest.approx(b, rel=1e-12)


def test_laplace_draws_come_in_pairs_around_the_fit_and_agree_more_with_more_rows() -> None:
    probe = np.linspace(-2.0, 2.0, 9)[:, None] * np.array([[1.0, 0.0]])
    spreads = {}
    for n in (20, 400):
        x, y = sparse_problem(n, 2, (0,), seed=3, noise=0.02)
        config = GprConfig(min_feature_subset=2, calibration_folds=0)
        model = GprModel('m', config)
        model.train([f's{i}' for i in range(n)], x, y, names(2))
        fitted = model.fitted
        assert fitted is not None
        xs, ys = torch.as_tensor((x - x.mean(0)) / x.std(0)), torch.as_tensor((y - y.mean()) / y.std())
        draws = laplace_draws(xs, ys, fitted.hyper, fitted.noise_floor, -4.0, count=8, seed=(0,))
        assert len(draws) == 8
        logs = np.array([np.log(draw.lengthscale[0]) for draw in draws])
        # antithetic pairs: their log lengthscales average to the fitted one
        assert np.mean(logs) == pytest.approx(math.log(fitted.hyper.lengthscale[0]), abs=1e-9)
        assert np.std(logs) > 0.0
        means = [FittedGp(features=np.arange(2), x_mean=x.mean(0), x_std=x.std(0), y_mean=float(y.mean()),
                          y_std=float(y.std()), hyper=draw, x_train=x, y_train=y, noise_floor=fitted.noise_floor,
                          version=1).predict(probe)[0] for draw in draws]
        spreads[n] = float(np.mean(np.std(means, axis=0)))
    # Along the lengthscale-outputscale ridge the draws differ, but their predictions agree the more
    # rows they are conditioned on.
    assert spreads[400] < 0.5 * spreads[20]


def test_hyper_draws_widen_the_latent_std_and_predict_the_same_after_saving() -> None:
    x, y = sparse_problem(40, 6, (0, 2), seed=5, noise=0.02)
    config = GprConfig(min_feature_subset=6, calibration_folds=0)
    plain, drawn = GprModel('a', config), GprModel('b', GprConfig(**{**config.__dict__, 'hyper_draws': 8}))
    for model in (plain, drawn):
        model.train([f's{i}' for i in range(40)], x, y, names(6))
    probe, _ = sparse_problem(30, 6, (0, 2), seed=6)
    a, b = plain.predict(probe), drawn.predict(probe)
    # The same fitted hyperparameters; the mixture adds the spread of the draws' means.
    assert plain.fitted is not None and drawn.fitted is not None
    np.testing.assert_array_equal(plain.fitted.hyper.lengthscale, drawn.fitted.hyper.lengthscale)
    assert np.median(b.std_f / a.std_f) > 1.05
    assert np.all(np.isfinite(b.std_y)) and np.all(b.std_y >= b.std_f)
    assert np.max(np.abs(a.mean - b.mean)) < 0.02
    again = GprModel.from_state(*drawn.to_state())
    np.testing.assert_allclose(again.predict(probe).std_y, b.std_y, rtol=1e-12)
    with pytest.raises(GprError, match='hyper_draws'):
        GprConfig(hyper_draws=-1)


def test_the_isotropic_working_model_has_one_lengthscale_and_still_predicts() -> None:
    model = fitted_model(working_kernel='se')
    assert model.fitted is not None and model.fitted.hyper.lengthscale.size == 1
    x, y = sparse_problem(200, 30, (3, 11, 17), seed=9)
    answer = model.predict(x)
    mean, std_y = answer.mean, answer.std_y
    assert float(np.sqrt(np.mean((mean - y) ** 2))) < 0.5 * y.std()
    # Cross-validated calibration: held-out z-scores roughly unit.
    assert 0.3 < float(np.mean(((mean - y) / std_y) ** 2)) < 3.0
    assert model.last_report is not None and model.last_report.variance_scale > 0


def test_the_relevant_features_are_recovered_and_the_model_predicts_held_out_rows() -> None:
    model = fitted_model()
    report = model.last_report
    assert report is not None and report.cold and report.version == 1
    assert set(report.newly_selected[:3]) == {3, 11, 17}, report.newly_selected
    assert {3, 11, 17} <= set(report.selected) and 5 <= len(report.selected) <= 10
    x, y = sparse_problem(200, 30, (3, 11, 17), seed=9)
    answer = model.predict(x)
    mean, std_f, std_y = answer.mean, answer.std_f, answer.std_y
    rmse = float(np.sqrt(np.mean((mean - y) ** 2)))
    assert rmse < 0.25 * y.std(), (rmse, y.std())
    assert np.all(std_y > std_f) and np.all(std_f >= 0)
    assert report.noise_std_mm >= model.config.noise_floor_mm * (1 - 1e-9)
    z = (mean - y) / std_y
    assert 0.3 < float(np.mean(z ** 2)) < 3.0  # roughly calibrated


def test_a_grown_dataset_refits_warm_and_the_subset_only_grows() -> None:
    model = fitted_model()
    first = model.last_report
    assert first is not None
    x, y = sparse_problem(61, 30, (3, 11, 17))
    report = model.train(['s60'], x[60], y[60:], names(30))
    assert report is not None and not report.cold and report.version == 2
    assert set(first.selected) <= set(report.selected) or len(report.selected) == 10
    assert model.fitted is not None and model.fitted.version == 2 and model.fitted.dataset_size == 61
    # Cold again once the dataset has grown by cold_refit_growth since the last cold fit.
    rows, targets = sparse_problem(80, 30, (3, 11, 17))
    report = model.train([f's{i}' for i in range(61, 76)], rows[61:76], targets[61:76])
    assert report is not None and report.cold


def test_prequential_calibration_pools_each_new_row_scored_before_it_was_learnt() -> None:
    model = fitted_model(prequential_calibration=True)
    state = model.state
    assert state.cv_count == 60 and state.prequential_count == 0
    assert model.fitted is not None
    assert model.fitted.variance_scale == pytest.approx(state.cv_squares / state.cv_count)
    x, y = sparse_problem(64, 30, (3, 11, 17), seed=5)
    expected_squares = state.cv_squares
    for i in range(60, 64):
        before = model.predict(x[i])
        target = y[i] + 4.0 * float(before.std_y[0])  # a cut the model was far too sure of
        unit = ((target - before.mean[0]) / before.std_y[0]) ** 2 * model.fitted.variance_scale
        expected_squares += unit
        model.train([f'n{i}'], x[i], [target], names(30))
    assert state.prequential_count == 4
    assert model.fitted.variance_scale == pytest.approx(expected_squares / 64, rel=1e-9)
    assert model.fitted.variance_scale > state.cv_squares / state.cv_count  # surprises widen the std
    # The sums survive a save and load, so a restarted service calibrates as before.
    restored = GprModel.from_state(*model.to_state())
    assert (restored.state.cv_squares, restored.state.cv_count, restored.state.prequential_squares,
            restored.state.prequential_count) == (state.cv_squares, 60, state.prequential_squares, 4)
    # Without the option the new rows leave the cross-validated scale alone.
    plain = fitted_model()
    plain.train(['n60'], x[60], [y[60] + 1.0], names(30))
    assert plain.state.prequential_count == 0
    assert plain.fitted is not None and plain.fitted.variance_scale == pytest.approx(
        plain.state.cv_squares / plain.state.cv_count)


def test_the_variance_scale_prior_counts_as_so_many_rows_beside_the_cross_validation() -> None:
    alone = fitted_model()
    cv_scale = alone.state.cv_squares / alone.state.cv_count
    assert alone.fitted is not None and alone.fitted.variance_scale == pytest.approx(cv_scale)
    # The same rows with a history of scale 9 worth 60 rows: halfway between, in squared z-scores.
    with_prior = fitted_model(variance_scale_prior=9.0, variance_scale_prior_rows=60.0)
    assert with_prior.state.cv_squares == pytest.approx(alone.state.cv_squares)  # the same cross-validation
    assert with_prior.fitted is not None
    assert with_prior.fitted.variance_scale == pytest.approx((alone.state.cv_squares + 60 * 9.0) / 120)
    before, after = alone.predict(np.zeros(30)), with_prior.predict(np.zeros(30))
    assert float(after.std_y[0]) == pytest.approx(
        float(before.std_y[0]) * math.sqrt(with_prior.fitted.variance_scale / cv_scale), rel=1e-9)
    with pytest.raises(ValueError, match='variance_scale_prior'):
        GprConfig(variance_scale_prior=0.0)


def test_the_variance_scale_prior_falls_with_the_cold_fits_size_by_its_exponent() -> None:
    config = GprConfig(variance_scale_prior=9.0, variance_scale_prior_exponent=0.5)
    assert config.variance_scale_prior_at(PRIOR_REFERENCE_ROWS) == pytest.approx(9.0)
    assert config.variance_scale_prior_at(4 * PRIOR_REFERENCE_ROWS) == pytest.approx(4.5)
    alone = fitted_model()  # 60 rows
    falling = fitted_model(variance_scale_prior=9.0, variance_scale_prior_rows=60.0, variance_scale_prior_exponent=0.5)
    assert falling.fitted is not None
    assert falling.fitted.variance_scale == pytest.approx(
        (alone.state.cv_squares + 60 * 9.0 * (60 / PRIOR_REFERENCE_ROWS) ** -0.5) / 120)
    # A warm refit keeps the prior of the last cold fit's size (the cross-validation's rows).
    scale = falling.fitted.variance_scale
    x, y = sparse_problem(61, 30, (3, 11, 17))
    report = falling.train(['s60'], x[60], y[60:], names(30))
    assert report is not None and not report.cold and report.variance_scale == pytest.approx(scale)
    with pytest.raises(ValueError, match='variance_scale_prior_exponent'):
        GprConfig(variance_scale_prior_exponent=math.inf)


def test_a_repeated_train_is_answered_without_change_and_a_conflicting_one_refused() -> None:
    model = fitted_model()
    x, y = sparse_problem(61, 30, (3, 11, 17))
    first = model.train(['s60'], x[60], y[60:], names(30))
    state = model.to_state()
    again = model.train(['s60'], x[60], y[60:], names(30))  # the client lost the first answer
    assert again == first and model.size == 61 and model.version == first.version  # type: ignore[union-attr]
    np.testing.assert_array_equal(model.to_state()[1]['y'], state[1]['y'])
    assert model.train(['s60'], x[60], y[60:].reshape(-1, 1), names(30)) == first  # targets as a column
    with pytest.raises(GprError, match="duplicate sample id 's60'"):
        model.train(['s60'], x[60], y[60:] + 0.01, names(30))  # the same id with another label
    with pytest.raises(GprError, match='duplicate sample id'):
        model.train(['s60', 'new'], x[59:61], y[59:61], names(30))
    x, y = sparse_problem(63, 30, (3, 11, 17))
    model.train(['s61', 's62'], x[61:], y[61:], names(30))
    with pytest.raises(GprError, match=r'targets of shape \(1, 2\)'):  # held rows, but a matrix of targets
        model.train(['s61', 's62'], x[61:], y[61:].reshape(1, 2), names(30))


def test_defer_fit_collects_rows_and_predictions_stay_with_the_last_fit() -> None:
    model = fitted_model()
    before = model.predict(np.zeros(30))
    x, y = sparse_problem(70, 30, (3, 11, 17), seed=4)
    assert model.train([f'd{i}' for i in range(10)], x[:10], y[:10], defer_fit=True) is None
    assert model.size == 70
    after = model.predict(np.zeros(30))
    assert after.version == 1 and after.dataset_size == 60
    for was, now in ((before.mean, after.mean), (before.std_f, after.std_f), (before.std_y, after.std_y)):
        np.testing.assert_array_equal(was, now)


def test_numerically_hard_data_still_fits_and_never_predicts_nan() -> None:
    model = GprModel('m', GprConfig(min_feature_subset=2, max_feature_subset=4, noise_floor_mm=1e-6))
    x = np.ones((12, 6))  # every row the same: a singular kernel matrix without the noise
    y = np.full(12, 2.0) + 1e-9 * np.arange(12)
    model.train([f's{i}' for i in range(12)], x, y, names(6))
    answer = model.predict(np.array([[1.0] * 6, [1e300] * 6, [-1e300] * 6]))
    mean, std_f, std_y = answer.mean, answer.std_f, answer.std_y
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(std_f)) and np.all(np.isfinite(std_y))
    # Duplicate rows with (almost) no noise: the Cholesky fails and is retried with jitter.
    rows = np.repeat(np.random.default_rng(3).normal(size=(5, 3)), 4, axis=0)
    targets = np.repeat(np.linspace(1.8, 2.2, 5), 4)
    with pytest.warns(NumericalWarning, match='added jitter'):
        hard = FittedGp(features=np.arange(3), x_mean=np.zeros(3), x_std=np.ones(3), y_mean=2.0, y_std=0.15,
                        hyper=Hyper(np.full(3, 0.5), 1.0, 1e-18), x_train=rows, y_train=targets,
                        noise_floor=1e-20, version=1)
    mean, std_f, std_y = hard.predict(rows[:3] + 0.01)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(std_f)) and np.all(np.isfinite(std_y))


def test_bad_requests_are_refused_with_a_reason_and_change_nothing() -> None:
    model = fitted_model()
    d = 30
    good = np.zeros(d)
    refused = {
        'wrong feature count': lambda: model.predict(np.zeros(29)),
        'non-finite': lambda: model.predict(np.r_[good[:-1], np.nan]),
        'non-finite ': lambda: model.predict(np.r_[good[:-1], np.inf]),
        'no feature rows': lambda: model.predict(np.zeros((0, d))),
        '2-D array': lambda: model.predict(np.zeros((1, 1, d))),
        'feature names differ': lambda: model.predict(good, names(d)[::-1]),
        'duplicate sample id': lambda: model.train(['s3'], good, [2.0]),
        'duplicate sample id ': lambda: model.train(['a', 'a'], np.vstack([good, good]), [2.0, 2.1]),
        'targets for': lambda: model.train(['a', 'b'], np.vstack([good, good]), [2.0]),
        'feature rows but': lambda: model.train(['a'], np.vstack([good, good]), [2.0]),
        'non-finite target': lambda: model.train(['a'], good, [math.nan]),
        'targets of shape': lambda: model.train(['a', 'b', 'c', 'd'], np.vstack([good] * 4), [[2.0, 2.1], [2.2, 2.3]]),
        'targets are not numbers': lambda: model.train(['a'], good, ['deep']),
        'no sample ids': lambda: model.train([], np.zeros((0, d)), []),
        'an empty sample id': lambda: model.train([''], good, [2.0]),
        'feature names for': lambda: model.train(['a'], good, [2.0], names(d - 1)),
        'beyond [+]-1e[+]100': lambda: model.train(['a'], np.r_[good[:-1], 1e300], [2.0]),
        'rows of numbers of one length': lambda: model.predict([list(good), list(good[:3])]),
        'rows of numbers of one length ': lambda: model.predict([['a'] * d]),
    }
    version, size = model.version, model.size
    for expected, request in refused.items():
        with pytest.raises(GprError, match=expected.strip()):
            request()
        assert (model.version, model.size) == (version, size)


def test_targets_may_come_as_a_column() -> None:
    model = fitted_model()
    rows = np.zeros((2, 30)) + 0.1
    model.train(['c1', 'c2'], rows, [[2.0], [2.1]], defer_fit=True)
    assert model.y[-2:].tolist() == [2.0, 2.1]


def test_a_fresh_model_explains_what_it_needs() -> None:
    model = GprModel('m1')
    with pytest.raises(GprError, match="'m1' has not been fitted yet"):
        model.predict(np.zeros(3))
    with pytest.raises(GprError, match='feature_names are required'):
        model.train(['a'], np.zeros(3), [2.0], defer_fit=True)
    with pytest.raises(GprError, match='too few samples to fit: 3 < min_fit_samples 10'):
        model.train(['a', 'b', 'c'], np.zeros((3, 3)), [2.0, 2.1, 2.2], names(3))
    with pytest.raises(GprError, match='non-finite feature values'):  # what is wrong with the rows, first
        model.train(['a', 'b', 'c'], np.full((3, 3), np.nan), [2.0, 2.1, 2.2], names(3))
    assert model.size == 0


def test_replace_starts_a_new_dataset_with_its_own_names() -> None:
    model = fitted_model()
    x, y = sparse_problem(20, 4, (0,))
    report = model.train([f'r{i}' for i in range(20)], x, y, names(4), replace=True)
    assert report is not None and report.cold and model.size == 20 and model.num_features == 4
    assert report.version == 2  # versions never repeat
    assert report.selected == [0, 1, 2, 3]


def test_config_is_checked() -> None:
    with pytest.raises(GprError, match='max_feature_subset'):
        GprConfig(min_feature_subset=30, max_feature_subset=20)


def test_requests_beyond_the_bounds_are_refused_and_change_nothing() -> None:
    model = GprModel('m', GprConfig(min_feature_subset=2, max_feature_subset=3, max_dataset_rows=30,
                                    max_predict_rows=5, max_abs_target_mm=50.0))
    x, y = sparse_problem(20, 4, (0,))
    model.train([f's{i}' for i in range(20)], x, y, names(4))
    with pytest.raises(GprError, match='make the dataset 31 rows, beyond max_dataset_rows 30'):
        model.train([f'n{i}' for i in range(11)], *sparse_problem(11, 4, (0,), seed=1))
    with pytest.raises(GprError, match="target -60 mm of sample 'n1' is beyond max_abs_target_mm 50"):
        model.train(['n0', 'n1'], x[:2], np.array([2.0, -60.0]))
    with pytest.raises(GprError, match='6 rows in one Predict, beyond max_predict_rows 5'):
        model.predict(x[:6])
    assert model.size == 20 and model.predict(x[:5]).mean.shape == (5,)
    with pytest.raises(GprError, match='max_dataset_rows must be >= min_fit_samples'):
        GprConfig(max_dataset_rows=5)


def test_the_fit_schedule_selects_and_refits_hyperparameters_every_k_rows() -> None:
    config = GprConfig(min_feature_subset=2, max_feature_subset=3, selection_every=4, hyper_every=2, restarts=1,
                       cold_refit_growth=10.0)
    model = GprModel('m', config)
    x, y = sparse_problem(30, 6, (1, 4))
    model.train([f's{i}' for i in range(20)], x[:20], y[:20], names(6))
    assert model.last_report is not None and model.last_report.kind == 'cold'
    kinds = []
    for i in range(20, 28):
        before = model.state.hyper_working
        report = model.train([f's{i}'], x[i], y[i:i + 1])
        assert report is not None
        kinds.append(report.kind)
        if report.kind == 'posterior':  # the kept hyperparameters, the posterior of every row
            assert model.state.hyper_working is before and model.fitted is not None
            assert model.fitted.dataset_size == i + 1
    assert kinds == ['posterior', 'working', 'posterior', 'warm', 'posterior', 'working', 'posterior', 'warm']
    # The posterior-only fit is the exact GP of every row under the kept hyperparameters.
    fitted = model.fitted
    assert fitted is not None and model.state.x_mean is not None and model.state.x_std is not None
    again = FittedGp(features=fitted.features, x_mean=model.state.x_mean, x_std=model.state.x_std,
                     y_mean=fitted.y_mean, y_std=fitted.y_std, hyper=fitted.hyper, x_train=model.x,
                     y_train=model.y, noise_floor=fitted.noise_floor, version=0,
                     variance_scale=fitted.variance_scale)
    assert np.allclose(again.predict(x[28:])[0], fitted.predict(x[28:])[0], rtol=0, atol=1e-12)
    with pytest.raises(GprError, match='selection_every and hyper_every must be >= 1'):
        GprConfig(hyper_every=0)
