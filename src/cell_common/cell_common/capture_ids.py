"""The ids a capture carries: ``<record id>[_eval][_r<k>]``.

A capture names the cut it images: the cut's record id for the inspection
the procedure asked for, ``_eval`` appended for an evaluation measurement
(one the model did not ask for, taken only to score it), and ``_r<k>`` for
the k-th retake after an invalid measurement. The orchestrator makes these
names and the camera reads them back to know which cut's truth to image:
one convention of two packages, kept here.
"""

from __future__ import annotations

EVALUATION_SUFFIX = '_eval'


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
