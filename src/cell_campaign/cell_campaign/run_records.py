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


def read_run_bag(bag_dir: Path, namespace: str = '/cell') -> tuple[list[Any], list[Any]]:
    """(HoleRecords, HoleTruths) of a run's bag, in recorded order."""
    records, truths = f'{namespace}/orchestrator/hole_records', f'{namespace}/sim/hole_truth'
    found = BagReader(bag_dir).decoded([records, truths])
    return latest_per_hole(found[records]), found[truths]
