"""The regression guard's rule (bench/guard.py): a ratio may exceed its goal by the slack, no more."""

from __future__ import annotations

from shared_attention.bench.guard import best_of, over


def test_a_ratio_within_the_slack_passes_and_one_beyond_it_fails() -> None:
    rows = [("geo", 1.69, 1.3), ("runtime small", 2.59, 2.0), ("runtime large", 2.61, 2.0), ("none", None, 2.0)]
    assert over(rows, 0.3) == ["runtime large: 2.61x > 2x + 30%"]
    assert over(rows, 0.0) == [
        "geo: 1.69x > 1.3x + 0%",
        "runtime small: 2.59x > 2x + 0%",
        "runtime large: 2.61x > 2x + 0%",
    ]


def test_a_ratio_over_its_limit_is_measured_again_and_fails_only_when_every_try_is_over() -> None:
    tries = iter(
        [
            [("geo", 1.75, 1.3), ("runtime", 2.1, 2.0)],  # geo over 1.69 in the first try only
            [("geo", 1.50, 1.3), ("runtime", 2.7, 2.0)],
            [("geo", 1.80, 1.3), ("runtime", 2.65, 2.0)],  # runtime over 2.6 in the last two
        ]
    )
    calls = []

    def measure():
        calls.append(1)
        return next(tries)

    best = best_of(measure, 0.3, 3, report=lambda line: None)
    assert len(calls) == 2  # the second try brought every row within its limit: no third
    assert dict((n, r) for n, r, _ in best) == {"geo": 1.50, "runtime": 2.1}
    assert over(best, 0.3) == []


def test_a_regression_in_every_try_fails() -> None:
    best = best_of(lambda: [("geo", 1.9, 1.3), ("none", None, 2.0)], 0.3, 3, report=lambda line: None)
    assert over(best, 0.3) == ["geo: 1.90x > 1.3x + 30%"]


def test_an_advisory_row_is_measured_but_never_measured_again_for_itself() -> None:
    calls = []

    def measure():
        calls.append(1)
        return [("geo", 1.9, 1.3), ("runtime", 2.1, 2.0)]

    best = best_of(measure, 0.3, 3, report=lambda line: None, enforced=lambda name: not name.startswith("geo"))
    assert len(calls) == 1  # geo over its limit, but advisory: no second try for it
    assert over(best, 0.3) == ["geo: 1.90x > 1.3x + 30%"]


def test_check_keeps_geo_advisory_without_being_told(monkeypatch, capsys) -> None:
    from shared_attention.bench import guard

    monkeypatch.setattr(guard, "measure", lambda: [("geo 320x240 10 objects", 1.9, 1.3), ("runtime small", 2.1, 2.0)])
    assert guard.main(["--tries", "1"]) == 0
    err = capsys.readouterr().err
    assert "ADVISORY (not failed) geo 320x240 10 objects" in err and "REGRESSION" not in err
    monkeypatch.setattr(guard, "measure", lambda: [("geo 320x240 10 objects", 1.2, 1.3), ("runtime small", 2.9, 2.0)])
    assert guard.main(["--tries", "1"]) == 1
    assert "REGRESSION runtime small" in capsys.readouterr().err
