"""The drive's record of the holes it has cut, so that a restarted drive goes on in the same world.

The panel keeps its holes when the drive's controller dies, and the simulator must too: with
``world_file`` set, the ``spindle_drive`` node journals every cut (``cell_common.journal``)
and a restarted node rebuilds its ``CellWorld`` from the file before it accepts a goal:

- ``cut_start`` {panel, hole, cut, target_mm, engage_depth_mm, tool_cuts_before, record_id},
  on disk before the tool moves;
- ``cut_done`` {panel, hole, cut, depth_mm, truth}, once the cut (or its abort) is over; ``truth``
  holds the HoleTruth published for it, so the restarted node can latch every hole's truth again.

A ``cut_start`` without its ``cut_done`` is a cut the drive died in. The tool stopped where it was
then: the depth lies between where the cut engaged and where it would have ended, at a moment of
the stroke that nothing in the cell records (:func:`interruption_fraction`, drawn from the seed).
The camera measures that depth like any other; the cell must not learn the cut's signals.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from cell_sim.process_model import CellWorld

# The random stream of an interrupted cut's moment (beside process_model's streams 0-6).
INTERRUPTION_STREAM = 7


@dataclasses.dataclass(frozen=True)
class InterruptedCut:
    """A cut whose ``cut_start`` has no ``cut_done``."""

    panel: int
    hole: int
    cut: int
    target_mm: float
    engage_depth_mm: float
    tool_cuts_before: int
    record_id: str


def restore(world: CellWorld, entries: list[dict[str, Any]]
            ) -> tuple[list[InterruptedCut], dict[tuple[int, int], dict[str, Any]]]:
    """Replay the journal into ``world``; return the interrupted cuts and each hole's last truth."""
    started: dict[tuple[int, int, int], InterruptedCut] = {}
    truths: dict[tuple[int, int], dict[str, Any]] = {}
    for entry in entries:
        key = (int(entry['panel']), int(entry['hole']), int(entry['cut']))
        state = world.state(key[0], key[1])
        if entry['event'] == 'cut_start':
            started[key] = InterruptedCut(*key, float(entry['target_mm']), float(entry['engage_depth_mm']),
                                          int(entry['tool_cuts_before']), str(entry['record_id']))
            state.cuts = key[2]
            state.depth_mm = float(entry['engage_depth_mm'])
            world.tool_cuts = int(entry['tool_cuts_before']) + 1
        elif entry['event'] == 'cut_done':
            started.pop(key, None)
            state.depth_mm = float(entry['depth_mm'])
            truths[key[:2]] = dict(entry['truth'])
    return list(started.values()), truths


def started_record_ids(entries: list[dict[str, Any]]) -> set[str]:
    """The record ids of every cut the journal says was started, finished or not: never cut again."""
    return {str(e['record_id']) for e in entries if e.get('event') == 'cut_start' and e.get('record_id')}


def interruption_fraction(seed: int, cut: InterruptedCut) -> float:
    """Where in its stroke (0: its start, 1: its end) an interrupted cut stopped."""
    return float(np.random.default_rng([seed, cut.panel, cut.hole, cut.cut, INTERRUPTION_STREAM]).uniform())
