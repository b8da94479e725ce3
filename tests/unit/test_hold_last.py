"""sahrs.data.hold_last: the zero-order hold over missing samples, one for the whole package."""

import numpy as np
import pytest

from sahrs.data import hold_last


def test_each_gap_takes_the_last_sample_and_leading_ones_stay_missing():
    x = np.array([np.nan, 1.0, np.nan, np.nan, 4.0, np.nan])
    np.testing.assert_array_equal(hold_last(x), [np.nan, 1.0, 1.0, 1.0, 4.0, 4.0])
    np.testing.assert_array_equal(hold_last(x, leading="first"), [1.0, 1.0, 1.0, 1.0, 4.0, 4.0])
    assert np.isnan(x[0]) and np.isnan(x[2])  # the input is not changed


def test_a_row_with_a_missing_value_is_a_missing_sample():
    x = np.array([[1.0, 2.0, 3.0], [np.nan, 5.0, 6.0], [7.0, 8.0, 9.0]])
    np.testing.assert_array_equal(hold_last(x), [[1, 2, 3], [1, 2, 3], [7, 8, 9]])


def test_no_sample_at_all_is_returned_as_it_is():
    out = hold_last([np.nan, np.nan])
    assert out.shape == (2,) and np.isnan(out).all()
    with pytest.raises(ValueError, match="leading"):
        hold_last([1.0], leading="last")
