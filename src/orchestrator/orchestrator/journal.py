"""The campaign journal (a ``cell_common.journal.Journal``) and what its entries mean.

A restarted orchestrator reads it back to continue a campaign where it stopped: the holes that
are finished keep their records, and the hole in progress resumes after its last completed step.
Before each cut the journal holds ``cut_start``; after it ``cut_done``; once the cut's error is
decided ``cut_decided`` with the cut's outcome (and, for a cut learnt, its ``train`` row: model,
sample id, features, label, whether to fit; written before the row goes to the gpr, so that a
resumed campaign sends each model's last row again, which a gpr holding it ignores); after the
hole ``hole_done`` with its record. A
``cut_start`` without ``cut_done`` means the orchestrator died while the tool may have been in the
hole: that cut is never repeated; the camera measures it and its signals are not learnt.
"""

from __future__ import annotations

from typing import Any

from cell_common import journal
from orchestrator.errors import JournalError


class Journal(journal.Journal):
    """The campaign's journal; its failures raise ``orchestrator.errors.JournalError``."""

    error = JournalError

    def start_new(self, entry: dict[str, Any]) -> None:
        """Begin a new campaign: the previous journal is kept beside as ``*.previous``."""
        if self.path is not None and self.path.exists():
            self.path.replace(self.path.with_name(self.path.name + '.previous'))
        self.append(entry)
