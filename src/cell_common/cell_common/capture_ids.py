"""The ids of a cut and of its captures: ``<campaign>_p<panel>_h<hole>_c<cut>[_eval][_r<k>]``.

A cut's record id (its acquisition record's and training sample's) names the campaign, the
panel, the hole and the cut. A capture names the cut it images: the cut's record id for the inspection
the procedure asked for, ``_eval`` appended for an evaluation measurement
(one the model did not ask for, taken only to score it), and ``_r<k>`` for
the k-th retake after an invalid measurement. The orchestrator makes these
names and the camera reads them back to know which cut's truth to image:
one convention of two packages, kept here. ``cell redecide`` reads the
places back from the ids a bag holds (:func:`cut_place`).
"""

from __future__ import annotations

import re

EVALUATION_SUFFIX = '_eval'
_PLACE = re.compile(r'^(?P<record>.*_p(?P<panel>\d+)_h(?P<hole>\d+)_c(?P<cut>\d+))(?:_eval)?(?:_r\d+)?$')


def record_id(campaign_id: str, panel: int, hole: int, cut: int) -> str:
    """The record id of a cut.

    >>> record_id('c1', 2, 13, 1)
    'c1_p02_h13_c1'
    """
    return f'{campaign_id}_p{panel:02d}_h{hole:02d}_c{cut}'


def cut_place(capture: str) -> tuple[str, int, int, int] | None:
    """(record id, panel, hole, cut) of a record or capture id; None for any other string.

    >>> cut_place('c1_p02_h13_c1'), cut_place(capture_id('c1_p02_h13_c2', attempt=1, evaluation=True))
    (('c1_p02_h13_c1', 2, 13, 1), ('c1_p02_h13_c2', 2, 13, 2))
    >>> cut_place('c1_p02_h13'), cut_place('c1_p02_h13_c1_r'), cut_place('c1_p02_h13_c1_r1_eval')
    (None, None, None)
    """
    match = _PLACE.match(capture)
    if match is None:
        return None
    return match['record'], int(match['panel']), int(match['hole']), int(match['cut'])


def capture_id(record_id: str, *, attempt: int = 0, evaluation: bool = False) -> str:
    """The id of a cut's capture.

    >>> capture_id('c1_p01_h05_c2'), capture_id('c1_p01_h05_c2', attempt=2)
    ('c1_p01_h05_c2', 'c1_p01_h05_c2_r2')
    >>> capture_id('c1_p01_h05_c2', evaluation=True)
    'c1_p01_h05_c2_eval'
    """
    if attempt < 0:
        raise ValueError(f'attempt must be >= 0, got {attempt}')
    return record_id + (EVALUATION_SUFFIX if evaluation else '') + (f'_r{attempt}' if attempt else '')


def is_for_cut(capture: str, record_id: str) -> bool:
    """Whether a capture's id names that cut (any capture :func:`capture_id` makes for it).

    >>> [is_for_cut(capture_id('c1_p01_h05_c2', attempt=a, evaluation=e), 'c1_p01_h05_c2')
    ...  for a in (0, 1) for e in (False, True)]
    [True, True, True, True]
    >>> is_for_cut('c1_p01_h05_c2', 'c1_p01_h05_c1'), is_for_cut('c1_p01_h05_c2_r1', 'c1_p01_h05_c1')
    (False, False)
    >>> is_for_cut('c1_p01_h05_c2_evaluated', 'c1_p01_h05_c2'), is_for_cut('c1_p01_h05_c2_r', 'c1_p01_h05_c2')
    (False, False)
    """
    if not capture.startswith(record_id):
        return False
    rest = capture[len(record_id):].removeprefix(EVALUATION_SUFFIX)
    if not rest:
        return True
    retake = rest.removeprefix('_r')
    return retake != rest and retake.isdigit()
