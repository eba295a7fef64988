"""A multi-part element's silhouette mask: the running sum of its parts' row spans is the union
that comparing every pixel with every span gives."""

import numpy as np
from shared_attention.modules.geo.perspective import _spans_union


def _dense(lo, hi, c0, c1):
    cols = np.arange(c0, c1)
    return ((cols >= lo[:, :, None]) & (cols <= hi[:, :, None])).any(axis=0)


def test_union_of_random_spans_matches_the_pixelwise_union():
    rng = np.random.default_rng(7)
    for _ in range(300):
        parts, rows = int(rng.integers(1, 8)), int(rng.integers(1, 40))
        lo = rng.integers(0, 80, (parts, rows))
        hi = lo + rng.integers(-15, 50, (parts, rows))  # hi < lo: an empty row of that part
        ok = hi >= lo
        if not ok.any():
            continue
        c0, c1 = int(lo[ok].min()), int(hi[ok].max()) + 1
        got = _spans_union(lo, hi, ok, c0, c1)
        assert got.dtype == bool
        np.testing.assert_array_equal(got, _dense(lo, hi, c0, c1))


def test_touching_and_nested_spans():
    lo = np.array([[2, 0], [5, 1]])
    hi = np.array([[4, 6], [7, 3]])  # row 0: 2..4 and 5..7 touch; row 1: 1..3 inside 0..6
    ok = hi >= lo
    got = _spans_union(lo, hi, ok, 0, 8)
    np.testing.assert_array_equal(got[0], [False, False, True, True, True, True, True, True])
    np.testing.assert_array_equal(got[1], [True] * 7 + [False])
