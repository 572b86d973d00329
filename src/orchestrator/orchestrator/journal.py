"""The campaign journal: one JSON object per line, flushed to disk before the step it announces.

A restarted orchestrator reads it back to continue a campaign where it stopped: the holes that
are finished keep their records, and the hole in progress resumes after its last completed step.
Before each cut the journal holds ``cut_start``; after it ``cut_done``; once the cut's error is
decided ``cut_decided`` with the cut's outcome; after the hole ``hole_done`` with its record. A
``cut_start`` without ``cut_done`` means the orchestrator died while the tool may have been in the
hole: that cut is never repeated (the hole goes to manual inspection).

>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / 'journal.jsonl'
>>> journal = Journal(path)
>>> journal.append({'event': 'campaign', 'campaign_id': 'c1'})
>>> journal.append({'event': 'cut_start', 'panel': 1, 'hole': 1, 'cut': 1})
>>> [entry['event'] for entry in Journal(path).read()]
['campaign', 'cut_start']
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from orchestrator.errors import JournalError


class Journal:
    """An append-only JSON-lines file, every entry on disk (fsync) before ``append`` returns."""

    def __init__(self, path: str | os.PathLike[str] | None) -> None:
        self.path = Path(path) if path else None

    def append(self, entry: dict[str, Any]) -> None:
        if self.path is None:
            return
        line = json.dumps(entry, sort_keys=True, allow_nan=False)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open('a', encoding='utf-8') as stream:
                stream.write(line + '\n')
                stream.flush()
                os.fsync(stream.fileno())
        except OSError as error:
            raise JournalError(f'cannot write the journal {self.path}: {error.strerror}') from error

    def read(self) -> list[dict[str, Any]]:
        """Every complete entry; a last line cut short by a crash is ignored, any other bad line is an error."""
        if self.path is None or not self.path.exists():
            return []
        try:
            lines = self.path.read_text(encoding='utf-8').splitlines()
        except OSError as error:
            raise JournalError(f'cannot read the journal {self.path}: {error.strerror}') from error
        entries = []
        for number, line in enumerate(lines, start=1):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                if number == len(lines):
                    break  # the write that a crash interrupted
                raise JournalError(f'{self.path}, line {number}: not a JSON journal entry') from None
            if not isinstance(entry, dict) or 'event' not in entry:
                raise JournalError(f'{self.path}, line {number}: an entry without "event"')
            entries.append(entry)
        return entries

    def start_new(self, entry: dict[str, Any]) -> None:
        """Begin a new campaign: the previous journal is kept beside as ``*.previous``."""
        if self.path is not None and self.path.exists():
            self.path.replace(self.path.with_name(self.path.name + '.previous'))
        self.append(entry)
