"""An append-only journal: one JSON object per line, on disk (fsync) before ``append`` returns.

What survives a process's death: the orchestrator's campaign journal (``orchestrator.journal``)
and the simulated drive's record of the holes it cut (``cell_sim.world_journal``). A last line
cut short by the crash is ignored on reading.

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

from cell_common.errors import CellError


class JournalError(CellError):
    """A journal cannot be written or read back."""


class Journal:
    """An append-only JSON-lines file, every entry on disk (fsync) before ``append`` returns."""

    error: type[Exception] = JournalError  # what a failure raises (a subclass may name its own)

    def __init__(self, path: str | os.PathLike[str] | None) -> None:
        self.path = Path(path) if path else None
        self.cut_short = ''  # the last line a crash cut short, as the last read found it
        self._at_line_end = False  # the file is known to end with a whole line

    def append(self, entry: dict[str, Any]) -> None:
        if self.path is None:
            return
        line = json.dumps(entry, sort_keys=True, allow_nan=False)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._drop_cut_short_line()
            with self.path.open('a', encoding='utf-8') as stream:
                stream.write(line + '\n')
                stream.flush()
                os.fsync(stream.fileno())
        except OSError as error:
            raise self.error(f'cannot write the journal {self.path}: {error.strerror}') from error

    def _drop_cut_short_line(self) -> None:
        """End the file at a line boundary before this journal's first append: a last line without
        its newline (a write a crash interrupted) is cut off, or closed if it is a whole entry.
        Appended to, it would become a corrupt line in the middle of the journal. Later appends
        are this object's own, each ended by its newline: they need no look."""
        assert self.path is not None
        if self._at_line_end or not self.path.exists() or self.path.stat().st_size == 0:
            self._at_line_end = True
            return
        with self.path.open('rb+') as stream:
            stream.seek(-1, os.SEEK_END)
            if stream.read(1) != b'\n':
                stream.seek(0)
                data = stream.read()
                start = data.rfind(b'\n') + 1
                try:
                    json.loads(data[start:])
                except ValueError:
                    stream.truncate(start)
                else:
                    stream.write(b'\n')
        self._at_line_end = True

    def read(self) -> list[dict[str, Any]]:
        """Every complete entry; a last line cut short by a crash is ignored, any other bad line is an error."""
        if self.path is None or not self.path.exists():
            return []
        try:
            lines = self.path.read_text(encoding='utf-8').splitlines()
        except OSError as error:
            raise self.error(f'cannot read the journal {self.path}: {error.strerror}') from error
        entries = []
        self.cut_short = ''
        for number, line in enumerate(lines, start=1):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                if number == len(lines):
                    self.cut_short = line  # the write that a crash interrupted
                    break
                raise self.error(f'{self.path}, line {number}: not a JSON journal entry') from None
            if not isinstance(entry, dict) or 'event' not in entry:
                raise self.error(f'{self.path}, line {number}: an entry without "event"')
            entries.append(entry)
        return entries
