"""A model's file: a restarted model answers exactly as before; bad files are refused clearly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gpr_service import store
from gpr_service.model import GprConfig, GprModel, Prediction


def trained(name: str = 'model1') -> GprModel:
    rng = np.random.default_rng(5)
    x = rng.normal(size=(25, 12))
    y = 2.0 + 0.1 * np.sin(x[:, 2]) + 0.003 * rng.normal(size=25)
    model = GprModel(name, GprConfig(min_feature_subset=4, max_feature_subset=6))
    model.train([f's{i}' for i in range(20)], x[:20], y[:20], [f'c{i}' for i in range(12)])
    model.train([f's{i}' for i in range(20, 25)], x[20:], y[20:], defer_fit=True)
    return model


def test_a_reloaded_model_answers_exactly_as_before(tmp_path: Path) -> None:
    model = trained()
    path = store.save(model, tmp_path)
    assert path == tmp_path / 'model1.gpr.npz'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['model1.gpr.npz']  # no temporary left
    again = store.load(path, 'model1')
    rows = np.random.default_rng(6).normal(size=(9, 12))
    assert_same(model.predict(rows), again.predict(rows))
    assert (again.version, again.size, again.ids, again.feature_names) == \
        (model.version, model.size, model.ids, model.feature_names)
    assert again.fitted is not None and again.fitted.dataset_size == 20  # the deferred rows are not in the fit
    assert again.last_report == model.last_report and again.config == model.config
    # It goes on learning where it stopped: the same next fit as the model that was never stopped.
    reports = [m.train(['s99'], rows[0], [2.0]) for m in (model, again)]
    assert reports[0] is not None and reports[1] is not None
    assert reports[0].selected == reports[1].selected and reports[0].cold == reports[1].cold
    assert reports[0].log_marginal_likelihood == reports[1].log_marginal_likelihood
    assert_same(model.predict(rows), again.predict(rows))


def assert_same(a: Prediction, b: Prediction) -> None:
    for was, now in ((a.mean, b.mean), (a.std_f, b.std_f), (a.std_y, b.std_y)):
        np.testing.assert_array_equal(was, now)
    assert (a.dataset_size, a.version) == (b.dataset_size, b.version)


def test_an_untrained_model_round_trips(tmp_path: Path) -> None:
    model = GprModel('model2')
    model.train(['a'], np.zeros(3), [2.0], ['x', 'y', 'z'], defer_fit=True)
    again = store.load(store.save(model, tmp_path))
    assert again.fitted is None and again.ids == ['a'] and again.feature_names == ['x', 'y', 'z']


@pytest.mark.parametrize('damage, reason', [
    (lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), 'not a readable model file'),
    (lambda p: p.write_bytes(b'hello'), 'not a readable model file'),
    (lambda p: np.savez(p.open('wb'), x=np.zeros(3)), 'no "meta" entry'),
    (lambda p: np.savez(p.open('wb'), meta=np.array(json.dumps({'format': 'other'}))), 'not a cell_gpr_model file'),
    (lambda p: np.savez(p.open('wb'), meta=np.array(json.dumps({'format': 'cell_gpr_model', 'format_version': 9}))),
     'format version 9'),
    (lambda p: np.savez(p.open('wb'), meta=np.array(json.dumps({'format': 'cell_gpr_model', 'format_version': 1,
                                                                 'name': 'model1'}))), 'inconsistent model file'),
])
def test_a_bad_file_is_refused_with_its_reason(tmp_path: Path, damage: object, reason: str) -> None:
    path = store.save(trained(), tmp_path)
    damage(path)  # type: ignore[operator]
    with pytest.raises(store.ModelFileError, match=reason) as error:
        store.load(path, 'model1')
    assert str(path) in str(error.value)


def test_another_models_file_is_refused(tmp_path: Path) -> None:
    path = store.save(trained('model2'), tmp_path)
    with pytest.raises(store.ModelFileError, match="holds model 'model2', not 'model1'"):
        store.load(path, 'model1')


def test_set_aside_keeps_the_file(tmp_path: Path) -> None:
    path = store.save(trained(), tmp_path)
    moved = store.set_aside(path, '20261214T000000')
    assert not path.exists() and moved.exists() and moved.name == 'model1.gpr.npz.unusable-20261214T000000'


def test_a_reloaded_model_keeps_its_fit_schedule(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    x = rng.normal(size=(30, 12))
    y = 2.0 + 0.1 * np.sin(x[:, 2]) + 0.003 * rng.normal(size=30)
    model = GprModel('model1', GprConfig(min_feature_subset=4, max_feature_subset=6, selection_every=5,
                                         hyper_every=3, cold_refit_growth=10.0))
    model.train([f's{i}' for i in range(20)], x[:20], y[:20], [f'c{i}' for i in range(12)])
    model.train(['s20'], x[20], y[20:21])
    again = store.load(store.save(model, tmp_path), 'model1')
    kinds = [[m.train([f's{i}'], x[i], y[i:i + 1]).kind for i in range(21, 26)] for m in (model, again)]  # type: ignore[union-attr]
    assert kinds[0] == kinds[1] == ['posterior', 'working', 'posterior', 'warm', 'posterior']
    rows = rng.normal(size=(4, 12))
    assert_same(model.predict(rows), again.predict(rows))
