"""The ids a capture carries: the cut's record id, or a retake's ``<record id>_r<k>``.

The orchestrator names its retakes so (a capture repeated after an invalid
measurement) and the camera reads the name back to know which cut's truth to
image: one convention of two packages, kept here.
"""

from __future__ import annotations


def retake_id(record_id: str, attempt: int) -> str:
    """The id of a cut's capture: its record id at the first attempt, a retake's after.

    >>> retake_id('c1_p01_h05_c2', 0), retake_id('c1_p01_h05_c2', 2)
    ('c1_p01_h05_c2', 'c1_p01_h05_c2_r2')
    """
    if attempt < 0:
        raise ValueError(f'attempt must be >= 0, got {attempt}')
    return record_id if attempt == 0 else f'{record_id}_r{attempt}'


def is_for_cut(capture: str, record_id: str) -> bool:
    """Whether a capture's id names that cut (its first capture or a retake).

    >>> is_for_cut('c1_p01_h05_c2', 'c1_p01_h05_c2'), is_for_cut('c1_p01_h05_c2_r1', 'c1_p01_h05_c2')
    (True, True)
    >>> is_for_cut('c1_p01_h05_c2', 'c1_p01_h05_c1'), is_for_cut('c1_p01_h05_c2_r1', 'c1_p01_h05_c1')
    (False, False)
    """
    if capture == record_id:
        return True
    retake = capture.removeprefix(record_id + '_r')
    return retake != capture and retake.isdigit()
