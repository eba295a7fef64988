"""The regression guard's rule (bench/guard.py): a ratio may exceed its goal by the slack, no more."""

from __future__ import annotations

from bench.guard import over


def test_a_ratio_within_the_slack_passes_and_one_beyond_it_fails() -> None:
    rows = [("geo", 1.69, 1.3), ("runtime small", 2.59, 2.0), ("runtime large", 2.61, 2.0), ("none", None, 2.0)]
    assert over(rows, 0.3) == ["runtime large: 2.61x > 2x + 30%"]
    assert over(rows, 0.0) == [
        "geo: 1.69x > 1.3x + 0%",
        "runtime small: 2.59x > 2x + 0%",
        "runtime large: 2.61x > 2x + 0%",
    ]
