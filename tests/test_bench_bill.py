"""bench bill: the goals by number of persons, the rates a bill paid for, the verdict, the table;
and one short real bill of face_to_face through the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from shared_attention.bench.bill import (
    PSS_GOAL_MB,
    format_row,
    misses,
    product_goal_pct,
    rates,
    scenario_row,
)


def _bill(product: float = 40.0, launcher: float = 2.0, head_ctrl: float = 2.0, pss: float = 700.0) -> dict:
    return {
        "window_s": 10.0,
        "product_cpu_pct": product,
        "product_pss_mb": pss,
        "spares_cpu_pct": 0.0,
        "merge_cpu_pct": 0.0,
        "cpu_pct": {"launcher": launcher, "head_ctrl": head_ctrl, "geo": 20.0, "sim": 40.0},
        "wakeups_per_s": {"launcher": 50.0, "head_ctrl": 100.0, "geo": 300.0, "sim": 900.0},
        "pss_mb": {"launcher": 100.0, "head_ctrl": 100.0, "geo": 200.0, "sim": 250.0},
        "spares": {"geo": {"cpu_pct": 0.0, "wakeups_per_s": 0.0, "pss_mb": 90.0}},
        "msgs_per_s": {
            "mocap_client": {"in/markers": 119.5, "out/head_pose": 239.0},
            "geo": {"in/head_pose": 239.0, "out/attention": 60.0},
            "viman": {"in/stereo": 15.0, "out/objects": 15.0},
        },
        "cpu_us_per_msg": {"geo": {"head_pose": 837.0}},
        "threads": {"geo": {"main": [20.0, 300.0]}, "sim": {"main": [40.0, 900.0]}},
    }


def test_the_product_goal_follows_the_persons():
    assert [product_goal_pct(n) for n in (1, 2, 3)] == [50.0, 62.0, 75.0]
    assert product_goal_pct(4) == pytest.approx(87.5)  # the step from one to three persons, on


def test_rates_divide_geo_decisions_by_the_persons():
    r = rates(_bill(), persons=2)
    assert r == {"mocap_frames_s": 119.5, "geo_decisions_s": 30.0, "viman_images_s": 15.0, "viman_assessed_s": 15.0}
    assert rates({"msgs_per_s": {}}, 1)["mocap_frames_s"] is None


def test_without_zenoh_markers_the_mocap_rate_is_its_head_poses_per_person():
    b = _bill()
    b["msgs_per_s"]["mocap_client"] = {"in/markers": 0.0, "out/head_pose": 357.0}  # --natnet, three persons
    assert rates(b, persons=3)["mocap_frames_s"] == 119.0


def test_a_row_leaves_sim_out_and_meets_its_goal_only_when_every_figure_does():
    row = scenario_row("two_people", 2, _bill())
    assert row["meets_goal"] and row["misses"] == [], row["misses"]
    assert "sim" not in row["cpu_pct"] and row["outside_product"]["sim"]["cpu_pct"] == 40.0
    assert "sim" not in row["threads"]
    assert row["launcher_cpu_pct"] == 2.0 and row["geo_decisions_s"] == 30.0
    assert {"scenario", "product_cpu_pct", "cpu_pct", "wakeups_per_s", "pss_mb", "goal", "meets_goal"} <= set(row)
    json.dumps(row)  # a JSON row

    bad = scenario_row("two_people", 2, _bill(product=70.0, launcher=9.0, pss=PSS_GOAL_MB + 1))
    assert not bad["meets_goal"]
    said = "; ".join(bad["misses"])
    assert "product 70.0 % > 62 %" in said and "launcher 9.0 % > 3 %" in said and "PSS" in said
    assert "head_ctrl" not in said


def test_a_rate_that_drops_is_a_miss():
    b = _bill()
    b["msgs_per_s"]["geo"]["out/attention"] = 20.0  # 20 decisions a second for one person
    row = scenario_row("face_to_face", 1, b)
    assert misses(row) == ["geo_decisions_s 20.0 < 30"]


def test_the_table_names_each_process_its_spare_and_the_verdict():
    text = format_row(scenario_row("face_to_face", 1, _bill(head_ctrl=5.0)))
    assert "geo (fork server)" in text and "the product" in text and "head_pose 837" in text
    assert "sim, outside the product: 40.0 %" in text
    assert text.splitlines()[-1] == "  MISSES: head_ctrl 5.0 % > 3 %"


def test_bad_input_is_one_line_and_exit_2():
    from shared_attention.bench.bill import main

    with pytest.raises(SystemExit) as e:
        main(["--scenarios", "no_such_scene"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["--duration", "0"])
    assert e.value.code == 2


@pytest.mark.slow
@pytest.mark.system
@pytest.mark.timeout(180)
def test_a_short_bill_of_face_to_face(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "shared_attention.cli", "bench", "bill", "--scenarios", "face_to_face"]
        + ["--settle", "5", "--duration", "3", "--out", str(tmp_path), "--json", "-"],
        capture_output=True,
        text=True,
        timeout=170,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    rows = json.loads(p.stdout)  # stdout holds the JSON only, the table went to stderr
    assert [r["scenario"] for r in rows] == ["face_to_face"]
    row = rows[0]
    comps = {"launcher", "mocap_client", "viman", "geo", "attention_behaviour", "head_ctrl"}
    assert set(row["cpu_pct"]) == comps, row["cpu_pct"]
    assert all(0.0 <= v < 200.0 for v in row["cpu_pct"].values()), row["cpu_pct"]
    assert row["product_cpu_pct"] >= sum(row["cpu_pct"].values()) - 0.5
    assert all(row["wakeups_per_s"][c] > 0 for c in comps), row["wakeups_per_s"]
    # a forked component's pages are shared with the fork server and its siblings: tens of MB each
    assert all(15.0 < row["pss_mb"][c] < 1000.0 for c in comps), row["pss_mb"]
    assert row["product_pss_mb"] > sum(row["pss_mb"].values()) - 1.0  # the spares add to it
    assert row["rates"]["mocap_frames_s"] > 60.0 and row["cpu_us_per_msg"]["mocap_client"]["markers"] > 0
    assert isinstance(row["meets_goal"], bool) and row["goal"].startswith("product <= 50 %")
    assert "the product" in p.stderr


def test_three_persons_are_paid_for_geos_shared_rate():
    b = _bill()
    b["msgs_per_s"]["geo"]["out/attention"] = 3 * 19.7  # GEO's 60 Hz shared by three persons
    row = scenario_row("three_people", 3, b)
    assert not any(m.startswith("geo_decisions_s") for m in row["misses"])
    assert "geo_decisions >= 20/s" in row["goal"]
    b["msgs_per_s"]["geo"]["out/attention"] = 3 * 15.0
    assert "geo_decisions_s 15.0 < 20" in scenario_row("three_people", 3, b)["misses"]
