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


def read_step_times(bag_dir: Path, namespace: str = '/cell') -> dict[str, tuple[int, float]]:
    """The orchestrator's last account of its wall time per step in a run's bag: step -> (calls,
    seconds), from the ``step <name>`` values of its ``/diagnostics`` (since its last start)."""
    name = f'{namespace}/orchestrator'
    steps: dict[str, tuple[int, float]] = {}
    for array in BagReader(bag_dir).decoded(['/diagnostics'])['/diagnostics']:
        for status in array.status:
            if status.name == name:
                steps = {v.key.removeprefix('step '): (int(v.value.split()[0]), float(v.value.split()[1]))
                         for v in status.values if v.key.startswith('step ')}
    return steps


def read_run_bag(bag_dir: Path, namespace: str = '/cell') -> tuple[list[Any], list[Any]]:
    """(HoleRecords, HoleTruths) of a run's bag, in recorded order."""
    records, truths = f'{namespace}/orchestrator/hole_records', f'{namespace}/sim/hole_truth'
    found = BagReader(bag_dir).decoded([records, truths])
    return latest_per_hole(found[records]), found[truths]
