"""A drive restarted from its journal goes on in the same world (no ROS)."""

from __future__ import annotations

from typing import Any

from cell_sim.process_model import CellWorld, ProcessModel
from cell_sim.scenario import load_scenario
from cell_sim.world_journal import interruption_fraction, restore, started_record_ids


def journaled_cut(world: CellWorld, entries: list[dict[str, Any]], panel: int, hole: int, target: float,
                  *, finished: bool = True) -> float:
    """A cut as the spindle_drive node journals it; returns the depth it reached."""
    state = world.state(panel, hole)
    entries.append({'event': 'cut_start', 'panel': panel, 'hole': hole, 'cut': state.cuts + 1,
                    'target_mm': target, 'engage_depth_mm': state.depth_mm,
                    'tool_cuts_before': world.tool_cuts, 'record_id': f'p{panel}h{hole}c{state.cuts + 1}'})
    outcome = world.cut(panel, hole, target)
    if finished:
        entries.append({'event': 'cut_done', 'panel': panel, 'hole': hole, 'cut': outcome.cut,
                        'depth_mm': outcome.depth_mm, 'truth': {'depth_mm': outcome.depth_mm}})
    return outcome.depth_mm


def test_a_restored_world_cuts_on_as_the_one_that_died() -> None:
    scenario = load_scenario(None, overrides={'seed': 3})
    alive, entries = CellWorld(ProcessModel(scenario)), []
    for hole in (1, 2, 3):
        journaled_cut(alive, entries, 1, hole, 2.0)
    journaled_cut(alive, entries, 1, 1, 2.7)  # cut 2 of hole 1
    restored = CellWorld(ProcessModel(scenario))
    interrupted, truths = restore(restored, entries)
    assert interrupted == [] and set(truths) == {(1, 1), (1, 2), (1, 3)}
    assert restored.holes == alive.holes and restored.tool_cuts == alive.tool_cuts == 4
    # The next cut (cut 2 of hole 2) is the one the live world would have made, draw for draw.
    assert restored.cut(1, 2, 2.7) == alive.cut(1, 2, 2.7)


def test_a_cut_the_drive_died_in_is_reported_once_with_its_engage_depth() -> None:
    scenario = load_scenario(None, overrides={'seed': 3})
    world, entries = CellWorld(ProcessModel(scenario)), []
    first = journaled_cut(world, entries, 2, 5, 2.0)
    journaled_cut(world, entries, 2, 5, 2.7, finished=False)
    restored = CellWorld(ProcessModel(scenario))
    interrupted, truths = restore(restored, entries)
    assert len(interrupted) == 1
    cut = interrupted[0]
    assert (cut.panel, cut.hole, cut.cut, cut.target_mm, cut.tool_cuts_before) == (2, 5, 2, 2.7, 1)
    assert cut.engage_depth_mm == first and truths[(2, 5)]['depth_mm'] == first
    assert restored.state(2, 5).cuts == 2 and restored.tool_cuts == 2
    fraction = interruption_fraction(scenario.seed, cut)
    assert 0.0 <= fraction < 1.0 and fraction == interruption_fraction(scenario.seed, cut)


def test_a_restarted_drive_knows_every_cut_started_before_it_finished_or_not() -> None:
    world, entries = CellWorld(ProcessModel(load_scenario())), []
    journaled_cut(world, entries, 1, 1, 2.0)
    journaled_cut(world, entries, 1, 2, 2.0, finished=False)  # the drive died in it
    entries.append({'event': 'cut_start', 'panel': 1, 'hole': 3, 'cut': 1, 'target_mm': 2.0, 'engage_depth_mm': 0.0,
                    'tool_cuts_before': 2, 'record_id': ''})  # a goal without an id (a test's)
    assert started_record_ids(entries) == {'p1h1c1', 'p1h2c1'}
