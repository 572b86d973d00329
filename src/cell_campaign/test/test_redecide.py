"""Redecide on the recorded 7-panel campaign in bags/: the run's own decisions at its parameters, a
higher theta never inspecting more, the random policy's budget, and the cut-2 shift."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import re
from pathlib import Path

import pytest

from cell_bag.writer import BagWriter
from cell_campaign.redecide import (
    Outcome,
    RecordedCampaign,
    RedecideError,
    ReplayPort,
    Setting,
    load_campaign,
    redecide_main,
    replay,
    replay_check,
    sweep,
    versus_random,
    versus_random_text,
    write_plots,
    write_table,
)

CAMPAIGN_BAG = Path(__file__).resolve().parents[3] / 'bags' / 'campaign_seed0_paper'
HOLES = 80  # 43 of initial phase, then 37 decided by each model: enough to see decisions differ


# The bag was recorded on another machine, and torch's BLAS kernels differ with the CPU: a GP fit's
# optimiser carries a last-bit difference some way (an AMD EPYC replays one prediction 1.4e-9 mm off
# the recorded one; earlier machines passed at 1e-9). A micrometre would be 1e-3.
PREDICTION_ROUNDING_MM = 1e-7


@pytest.fixture(scope='module')
def campaign() -> RecordedCampaign:
    return load_campaign(CAMPAIGN_BAG, holes=HOLES)


def test_the_bag_is_a_whole_paper_protocol_campaign() -> None:
    whole = load_campaign(CAMPAIGN_BAG)
    assert len(whole.holes) == 308 and whole.has_truth
    assert (whole.config.theta1_mm, whole.config.theta2_mm, whole.config.initial_dataset_size) == (0.06, 0.06, 43)
    assert (whole.config.d1_mm, whole.config.d2_mm, whole.config.delta_mm) == (2.0, 2.74, 0.2)
    assert whole.config.protocol == 'paper'  # as its records show it
    measured = sum(math.isfinite(c.measured_mm) for h in whole.holes for c in h.cuts.values())
    assert measured >= 0.99 * 616  # every cut measured, but for an evaluation capture that failed


def test_at_the_recorded_parameters_the_replay_makes_the_runs_decisions(campaign: RecordedCampaign) -> None:
    outcome = replay(campaign, Setting())
    assert replay_check(campaign, outcome) == []
    for result in outcome.results:
        recorded = campaign.hole(result.panel, result.hole).record
        for cut, was in zip(result.cuts, recorded.cuts, strict=True):
            assert cut.inspected == was.inspected and cut.predicted == was.predicted
            if cut.predicted:  # the same model: the same prediction, to rounding
                assert cut.predicted_depth_mm == pytest.approx(was.predicted_depth_mm, abs=PREDICTION_ROUNDING_MM)
                assert cut.predicted_std_f_mm == pytest.approx(was.predicted_std_f_mm, abs=PREDICTION_ROUNDING_MM)
    assert outcome.inspections == {1: sum(h.record.cuts[0].inspected for h in campaign.holes),
                                   2: sum(h.record.cuts[1].inspected for h in campaign.holes)}


def test_a_higher_theta_never_requests_more_inspections(campaign: RecordedCampaign) -> None:
    counts = []
    for theta in (0.04, 0.05, 0.06, 0.08):
        outcome = replay(campaign, Setting(theta1_mm=theta, theta2_mm=theta))
        counts.append((outcome.inspections[1], outcome.inspections[2]))
    for lower, higher in itertools.pairwise(counts):
        assert higher[0] <= lower[0] and higher[1] <= lower[1], counts
    assert counts[0][0] > counts[-1][0]  # the range of thetas does change the decisions


def test_the_random_policy_spends_the_active_policys_budget(campaign: RecordedCampaign) -> None:
    active = replay(campaign, Setting(theta1_mm=0.05, theta2_mm=0.05))
    budget = (active.later_inspections[1], active.later_inspections[2])
    assert budget[0] > 0
    random = replay(campaign, dataclasses.replace(active.setting, policy='random', budget=budget, seed=3))
    assert random.inspections == active.inspections
    assert random.later_inspections == active.later_inspections
    assert later_inspected(random, 1) != later_inspected(active, 1)  # other holes, drawn at random
    assert len(random.errors_noninspected[1]) == len(active.errors_noninspected[1])


def later_inspected(outcome: Outcome, model: int) -> set[tuple[int, int]]:
    return {(r.panel, r.hole) for r in outcome.results for c in r.cuts
            if c.cut == model and c.inspected and c.predicted}


def test_cut_two_moves_with_its_target(campaign: RecordedCampaign) -> None:
    from gpr_service.model import GprConfig  # noqa: PLC0415

    hole = campaign.holes[0]
    port = ReplayPort(campaign, GprConfig())
    recorded = hole.cuts[2]
    port.cut('x', hole.panel, hole.hole, 2, recorded.target_mm + 0.1)
    rid = recorded.record.record_id
    assert port.inspect(rid).depth_mm == pytest.approx(recorded.measured_mm + 0.1)
    assert port.reached_mm(hole.panel, hole.hole, 2) == pytest.approx(recorded.truth_mm + 0.1)
    assert port.features(rid) is recorded.features
    # A third cut the run never made reaches its target plus cut 2's recorded error.
    port.cut('x', hole.panel, hole.hole, 3, 2.9)
    assert port.reached_mm(hole.panel, hole.hole, 3) == pytest.approx(2.9 + recorded.truth_mm - recorded.target_mm)


def test_the_command_and_its_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert redecide_main([str(CAMPAIGN_BAG), '--holes', '50', '--theta', '0.05']) == 0
    out = capsys.readouterr().out
    assert 'the same decisions as the run' in out
    row = json.loads(out.strip().splitlines()[-1])
    assert row['holes'] == 50 and row['theta1_mm'] == 0.05 and row['inspections_model1'] >= 43
    write_table(tmp_path / 'table.csv', [row])
    assert (tmp_path / 'table.csv').read_text().splitlines()[0].startswith('label,policy,theta1_mm')
    assert write_plots(tmp_path, [row, {**row, 'policy': 'random'}])[0].stat().st_size > 10_000


def test_the_active_policy_is_set_beside_every_random_draw_at_its_budget() -> None:
    def row(policy: str, theta: float, m1: float | None, m2: float, seed: int | str = '') -> dict[str, object]:
        return {'policy': policy, 'theta1_mm': theta, 'theta2_mm': theta, 'initial_dataset_size': 43,
                'min_feature_subset': 20, 'model_target': '', 'random_seed': seed, 'inspections_model1': 70,
                'inspections_model2': 120, 'max_abs_error_noninspected_mm_model1': m1,
                'max_abs_error_noninspected_mm_model2': m2}

    rows = [row('active', 0.06, 0.15, 0.17), row('active', 0.05, 0.1, 0.1), row('active', 0.07, 0.1, 0.1),
            *(row('random', 0.06, m1, m2, seed) for seed, (m1, m2) in
              enumerate([(0.13, 0.14), (0.16, 0.15), (0.20, 0.19), (None, 0.16)], start=1)),
            row('random', 0.05, 0.2, 0.2, 1)]
    rows[2]['initial_dataset_size'] = 20  # no draws beside it: not compared
    table = versus_random(rows)
    assert [entry['theta1_mm'] for entry in table] == [0.05, 0.06]
    at_paper = table[1]
    assert at_paper['draws'] == 4
    assert (at_paper['active_mm_model1'], at_paper['random_median_mm_model1'], at_paper['random_min_mm_model1'],
            at_paper['random_max_mm_model1'], at_paper['active_beats_model1']) == (0.15, 0.16, 0.13, 0.2, 2)
    assert (at_paper['random_median_mm_model2'], at_paper['active_beats_model2']) == (pytest.approx(0.155), 1)
    text = versus_random_text(rows)
    assert '0.06/0.06' in text and '0.160 (0.130-0.200)' in text and ' 2/4' in text


def test_bad_bags_and_settings_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          campaign: RecordedCampaign) -> None:
    with BagWriter(tmp_path / 'empty'):
        pass
    with pytest.raises(RedecideError, match='not a campaign bag'):
        load_campaign(tmp_path / 'empty')
    with pytest.raises(RedecideError, match='metadata'):
        load_campaign(tmp_path)
    with pytest.raises(RedecideError, match='theta1_mm'):
        replay(campaign, Setting(theta1_mm=-1.0))
    with pytest.raises(RedecideError, match='policy'):
        replay(campaign, Setting(policy='greedy'))
    with pytest.raises(RedecideError, match='exceeds'):
        replay(campaign, Setting(policy='random', budget=(1000, 0)))
    assert redecide_main([str(tmp_path / 'empty')]) == 2
    assert 'not a campaign bag' in capsys.readouterr().err


@pytest.mark.parametrize(('options', 'message'), [
    (['--holes', '-5'], r'argument --holes: expected a whole number >= 0, got .-5.'),
    (['--holes', 'all'], r'argument --holes: expected a whole number, got .all.'),
    (['--sweep', '--jobs', '-2'], r'argument --jobs: expected a whole number >= 0, got .-2.'),
], ids=['holes -5', 'holes all', 'jobs -2'])
def test_negative_counts_of_holes_and_jobs_are_refused_before_the_bag_is_read(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str], message: str) -> None:
    with pytest.raises(SystemExit) as exit_:
        redecide_main([str(tmp_path / 'no_bag'), *options])
    assert exit_.value.code == 2
    assert re.search(message, capsys.readouterr().err.splitlines()[-1])
    assert list(tmp_path.iterdir()) == []


def test_the_functions_refuse_negative_counts_too() -> None:
    with pytest.raises(RedecideError, match='holes must be >= 0'):
        load_campaign(CAMPAIGN_BAG, holes=-5)
    with pytest.raises(RedecideError, match='jobs must be >= 0'):
        sweep(CAMPAIGN_BAG, jobs=-2)


def test_a_sweep_of_a_bad_bag_leaves_no_output_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert redecide_main([str(tmp_path / 'no_bag'), '--sweep']) == 2
    assert redecide_main([str(tmp_path / 'no_bag'), '--sweep', '-o', str(tmp_path / 'out')]) == 2
    assert 'not a bag' in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # neither redecide/ beside the bag nor -o's folder


# -- bad options: refused with exit 2 and one line, before the bag is read where they need no bag

WHOLE_HOLES = 3  # of the interrupted campaign's bag below, before the hole it was stopped in


@pytest.mark.parametrize(('options', 'message'), [
    (['--policy', 'random', '--seed', '-1'], '--seed must be >= 0, got -1'),
    (['--theta', 'nan'], '--theta must be finite and >= 0, got nan'),
    (['--theta', '-1'], '--theta must be finite and >= 0, got -1'),
    (['--theta', 'inf'], '--theta must be finite and >= 0, got inf'),
    (['--theta1', 'inf'], '--theta1 must be finite and >= 0, got inf'),
    (['--theta2', '-0.5'], '--theta2 must be finite and >= 0, got -0.5'),
    (['--initial-dataset-size', '0'], '--initial-dataset-size must be >= 10'),
    (['--initial-dataset-size', '5'], '--initial-dataset-size must be >= 10'),
    (['--min-feature-subset', '0'], '--min-feature-subset must be >= 1, got 0'),
    (['-o', '{out}'], '-o/--output is the folder of the sweep\'s table and plots: give it with --sweep'),
    (['--jobs', '2'], '--jobs is the sweep\'s processes: give it with --sweep'),
    (['--sweep', '--theta', '0.05', '--policy', 'random'], '--theta, --policy would be ignored'),
], ids=['seed -1', 'theta nan', 'theta -1', 'theta inf', 'theta1 inf', 'theta2 -0.5', 'initial 0', 'initial 5',
        'subset 0', 'output without sweep', 'jobs without sweep', 'a setting with the sweep'])
def test_bad_options_are_named_before_the_bag_is_read(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str], message: str) -> None:
    # No bag there: an option checked only after reading (and replaying) it would get "not a bag".
    arguments = [a.format(out=tmp_path / 'out') for a in options]
    assert redecide_main([str(tmp_path / 'no_bag'), *arguments]) == 2
    err = capsys.readouterr().err
    assert err.startswith('cell: error: ') and err.count('\n') == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.fixture(scope='module')
def interrupted_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A campaign stopped (Ctrl-C) in cut 2 of its fourth hole: the campaign bag's first holes,
    and the fourth's record as the orchestrator publishes it then (cut 1 only, verdict aborted)."""
    from rclpy.serialization import deserialize_message, serialize_message  # noqa: PLC0415

    from cell_bag.reader import BagReader  # noqa: PLC0415
    from cell_bag.typesys import get_message  # noqa: PLC0415
    from orchestrator.procedure import Verdict  # noqa: PLC0415

    reader = BagReader(CAMPAIGN_BAG)
    topics = {name: info for name, info in reader.topics.items()
              if name.endswith(('/orchestrator/hole_records', '/feature_extractor/features', '/sim/hole_truth'))}
    types = {name: get_message(info.type) for name, info in topics.items()}
    records = 0
    kept = []
    for message in reader.messages(set(topics)):
        decoded = deserialize_message(message.data, types[message.topic])
        if message.topic.endswith('/hole_records'):
            records += 1
            if records > WHOLE_HOLES + 1:
                break
            if records == WHOLE_HOLES + 1:
                decoded.cuts, decoded.verdict = decoded.cuts[:1], int(Verdict.ABORTED)
        kept.append((message, serialize_message(decoded)))
    path = tmp_path_factory.mktemp('interrupted') / 'bag'
    with BagWriter(path) as writer:
        for info in topics.values():
            writer.add_topic(info)
        for message, data in kept:
            writer.write(message.topic, data, message.log_time_ns)
    return path


def test_an_interrupted_campaigns_bag_is_refused_with_the_holes_that_replay(
        interrupted_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(RedecideError, match=r'is not a whole hole \(cuts \[1\], verdict aborted\); '
                                            rf'--holes {WHOLE_HOLES} replays the {WHOLE_HOLES} whole holes before it'):
        load_campaign(interrupted_bag)
    assert redecide_main([str(interrupted_bag)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('cell: error: ') and err.count('\n') == 1 and f'--holes {WHOLE_HOLES} replays' in err, err
    assert len(load_campaign(interrupted_bag, holes=WHOLE_HOLES).holes) == WHOLE_HOLES  # as the message says


def test_a_feature_subset_larger_than_the_records_features_is_refused(
        interrupted_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The bag's cuts have 370 features; the GP would fit all of them, for minutes, before a check.
    assert redecide_main([str(interrupted_bag), '--holes', str(WHOLE_HOLES), '--min-feature-subset', '371']) == 2
    err = capsys.readouterr().err
    assert err.startswith('cell: error: ') and err.count('\n') == 1, err
    assert "(--min-feature-subset) must be at most the 370 features of the bag's records, got 371" in err
    campaign = load_campaign(interrupted_bag, holes=WHOLE_HOLES)
    assert campaign.feature_count == 370
    with pytest.raises(RedecideError, match=r'subset \(--min-feature-subset\) must be at most the 370 features'):
        replay(campaign, Setting(min_feature_subset=371))


@pytest.mark.parametrize(('setting', 'message'), [
    (Setting(theta2_mm=math.inf), 'theta2_mm must be finite and >= 0, got inf'),
    (Setting(policy='random', seed=-1), 'seed must be >= 0, got -1'),
], ids=['theta2 inf', 'seed -1'])
def test_the_replay_refuses_an_infinite_theta_and_a_negative_seed(
        interrupted_bag: Path, setting: Setting, message: str) -> None:
    with pytest.raises(RedecideError, match=message):
        replay(load_campaign(interrupted_bag, holes=WHOLE_HOLES), setting)
