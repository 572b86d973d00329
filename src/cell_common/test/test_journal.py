"""The journal after a crash: a cut-short last line is ignored on reading and cut off before the next
append, so that it never becomes a corrupt line in the middle."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cell_common.journal import Journal, JournalError


def test_a_line_cut_short_is_ignored_then_cut_off_by_the_next_append(tmp_path: Path) -> None:
    path = tmp_path / 'journal.jsonl'
    path.write_text(json.dumps({'event': 'campaign'}) + '\n{"event": "cut_st')
    journal = Journal(path)
    assert [e['event'] for e in journal.read()] == ['campaign'] and journal.cut_short == '{"event": "cut_st'
    journal.append({'event': 'cut_start'})
    assert [e['event'] for e in journal.read()] == ['campaign', 'cut_start'] and journal.cut_short == ''


def test_a_whole_last_entry_without_its_newline_is_kept(tmp_path: Path) -> None:
    path = tmp_path / 'journal.jsonl'
    path.write_text(json.dumps({'event': 'campaign'}))
    journal = Journal(path)
    journal.append({'event': 'hole_done'})
    assert [e['event'] for e in journal.read()] == ['campaign', 'hole_done']


def test_a_bad_line_in_the_middle_is_an_error_naming_it(tmp_path: Path) -> None:
    path = tmp_path / 'journal.jsonl'
    path.write_text('{"event": "a"}\nnot json\n{"event": "b"}\n')
    with pytest.raises(JournalError, match='line 2: not a JSON journal entry'):
        Journal(path).read()
