"""The runtime benchmark runs end to end with tiny counts and prints its table (no timing checks)."""

from __future__ import annotations

import json

import pytest
from shared_attention.bench.runtime import main


@pytest.mark.system
def test_runtime_bench_prints_a_table_and_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert (
        main(
            [
                "--count",
                "5",
                "--large-count",
                "3",
                "--burst",
                "20",
                "--large-burst",
                "5",
                "--large-bytes",
                "20000",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    for needle in ("port round trip", "service round trip", "port burst", "ours median", "raw median", "ratio"):
        assert needle in text
    rows = json.loads(out.read_text())
    cases = {(r["case"], r["payload"]) for r in rows}
    assert cases == {
        (c, p) for c in ("port round trip", "port burst", "service round trip") for p in ("small", "large")
    }
    for r in rows:
        if r["case"] == "port burst":
            assert r["ours_received"] > 0 and r["raw_received"] > 0 and r["ours_msgs_s"] > 0
        else:
            assert r["lost"] == 0 and 0 < r["ours_median_ms"] <= r["ours_p99_ms"]
            assert 0 < r["raw_median_ms"] <= r["raw_p99_ms"]
        assert r["ratio"] is not None and r["ratio"] > 0
    assert next(r for r in rows if r["payload"] == "large")["payload_bytes"] > 20000


def test_runtime_bench_refuses_bad_counts(capsys):
    with pytest.raises(SystemExit):
        main(["--count", "0"])
    assert "--count must be >= 1" in capsys.readouterr().err
