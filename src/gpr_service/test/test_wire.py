"""The gpr node's reading of a request's row-major feature list (the .srv layout)."""

from __future__ import annotations

import numpy as np
import pytest

from gpr_service.gpr_node import rows_from_wire
from gpr_service.model import GprError


def test_the_flat_list_becomes_rows_of_num_features() -> None:
    rows = rows_from_wire([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 3)
    np.testing.assert_array_equal(rows, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])


@pytest.mark.parametrize(('flat', 'num_features', 'reason'), [
    ([1.0, 2.0], 0, 'num_features is 0'),
    ([], 3, 'no feature rows'),
    ([0.0] * 45, 30, '45 feature values are not a whole number of rows of 30'),
])
def test_a_list_that_is_not_whole_rows_is_refused(flat: list[float], num_features: int, reason: str) -> None:
    with pytest.raises(GprError, match=reason):
        rows_from_wire(flat, num_features)
