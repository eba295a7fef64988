"""bench mocap: the table and its JSON rows carry each figure's goal and whether it is met."""

from __future__ import annotations

import json

from shared_attention.bench import mocap


def test_mocap_bench_json_rows_carry_the_goals(capsys):
    assert mocap.main(["--duration", "0.5", "--json", "-"]) == 0
    rows = json.loads(capsys.readouterr().out)
    cases = [r for r in rows if "fps" in r]
    assert len(cases) == 9 and rows[-1]["filter_lag_ms"]["1.0"] > 0
    for r in cases:
        assert r["goal"] == (">= 5000" if r["noise_mm"] == 0.5 else ">= 1000")
        assert r["meets_goal"] == (r["fps"] >= (5000 if r["noise_mm"] == 0.5 else 1000))
    assert mocap.main(["--persons", "2", "--markers", "60", "--duration", "0.5", "--json", "-"]) == 0
    (multi,) = json.loads(capsys.readouterr().out)
    assert multi["persons"] == 2 and multi["goal"] == ">= 1000" and multi["wrong"] == 0


def test_mocap_bench_table_prints_the_goal_column(capsys):
    assert mocap.main(["--persons", "2", "--markers", "40", "--duration", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "goal" in out.splitlines()[1] and ">= 1000" in out.splitlines()[2]
