"""A run's records as its bag holds them: one reader for the campaign's report and for redecide.

The orchestrator publishes a HoleRecord per hole (``orchestrator/hole_records``), and the
simulator a HoleTruth per cut (``sim/hole_truth``, evaluation only).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cell_bag.reader import BagReader


def latest_per_hole(records: list[Any]) -> list[Any]:
    """HoleRecords, one per hole: a resumed hole may have been published twice, and the last one wins."""
    return list({(r.panel, r.hole): r for r in records}.values())


def read_step_times(bag_dirs: list[Path], namespace: str = '/cell') -> dict[str, tuple[int, float]]:
    """The orchestrator's wall time per step over a run's bags, in recorded order: step -> (calls,
    seconds), from the ``step <name>`` values of its ``/diagnostics``.

    Each reading is a running total since its orchestrator started; a total that falls is a new
    orchestrator (a restart, a resumed run), whose totals add to those before. One orchestrator may
    span two bags (a recorder restarted mid-run): its last reading counts once.
    """
    name = f'{namespace}/orchestrator'
    done: dict[str, tuple[int, float]] = {}
    current: dict[str, tuple[int, float]] = {}
    for bag_dir in bag_dirs:
        for array in BagReader(bag_dir).decoded(['/diagnostics'])['/diagnostics']:
            for status in array.status:
                if status.name != name:
                    continue
                reading = {v.key.removeprefix('step '): (int(v.value.split()[0]), float(v.value.split()[1]))
                           for v in status.values if v.key.startswith('step ')}
                if sum(c for c, _ in reading.values()) < sum(c for c, _ in current.values()):
                    done = _added(done, current)
                current = reading
    return _added(done, current)


def _added(a: dict[str, tuple[int, float]], b: dict[str, tuple[int, float]]) -> dict[str, tuple[int, float]]:
    zero = (0, 0.0)
    return {step: (a.get(step, zero)[0] + b.get(step, zero)[0], a.get(step, zero)[1] + b.get(step, zero)[1])
            for step in {*a, *b}}


def read_run_bag(bag_dir: Path, namespace: str = '/cell') -> tuple[list[Any], list[Any]]:
    """(HoleRecords, HoleTruths) of a run's bag, in recorded order."""
    records, truths = f'{namespace}/orchestrator/hole_records', f'{namespace}/sim/hole_truth'
    found = BagReader(bag_dir).decoded([records, truths])
    return latest_per_hole(found[records]), found[truths]
