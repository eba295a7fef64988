"""``shared-attention soak``: the repeated scenario, the memory slope, and a short real session
checked against the recording budget and a loose memory bound (evaluation/soak.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from shared_attention.evaluation.soak import (
    DISK_GOAL_MB_S,
    MemoryTrace,
    failures,
    machine_shares,
    repeated_scenario,
    run_soak,
    slope_mb_per_h,
)


def test_the_timeline_repeats_until_the_duration(tmp_path: Path):
    path = repeated_scenario("face_to_face", tmp_path, 100.0)
    world = yaml.safe_load(path.read_text())["world"]
    at = [e["at_s"] for e in world["timeline"]]
    assert world["duration_s"] == 100.0
    assert at == sorted(at) and at[:3] == [2.0, 9.0, 16.0] and at[3:6] == [26.0, 33.0, 40.0] and max(at) < 100.0
    assert [e["look_at"] for e in world["timeline"][:4]] == ["toolbox", "small_box", "cup", "toolbox"]


def test_slope_and_restarts_start_a_new_trace():
    t = [0.0, 1800.0, 3600.0]
    assert slope_mb_per_h(t, [100.0, 103.0, 106.0]) == pytest.approx(6.0)
    assert slope_mb_per_h(t[:2], [1.0, 2.0]) is None
    tr = MemoryTrace()
    for i, mb in enumerate([100.0, 300.0, 301.0]):
        tr.add(1, i * 100.0, mb)
    tr.add(2, 400.0, 90.0)  # a restarted process
    assert tr.t_s == [400.0] and tr.first_mb == 100.0
    s = tr.summary(warmup_s=0.0)
    assert s["pid"] == 2 and s["slope_mb_h"] is None


def test_the_machine_account_says_what_took_the_cores_outside_the_session():
    before = {"user": 100.0, "nice": 10.0, "system": 20.0, "idle": 500.0, "iowait": 1.0, "irq": 0.0, "softirq": 1.0}
    before["steal"] = 5.0
    after = {**before, "user": 160.0, "nice": 30.0, "system": 40.0, "iowait": 3.0, "steal": 15.0}
    m = machine_shares(before, after, wall_s=100.0, ours_pct=80.0)
    # busy 60 + 20 + 20 s over 100 s: one core; 80 % of it was the session's
    assert m == {"busy": 100.0, "iowait": 2.0, "steal": 10.0, "others": 20.0}
    assert machine_shares(before, after, wall_s=100.0, ours_pct=130.0)["others"] == 0.0
    assert machine_shares({}, after, wall_s=100.0, ours_pct=0.0) == {}


def test_failures_name_what_missed_its_goal():
    report = {
        "components": {"geo": {"slope_mb_h": 12.0}, "sim": {"slope_mb_h": 1.0}},
        "disk_mb_s": 0.7,
        "restarts": 1,
        "windows": [{"window": 0, "latency_p95_ms": 20.0}, {"window": 1, "latency_p95_ms": 25.0}],
    }
    f = failures(report)
    assert any(x.startswith("geo: memory grows") for x in f) and not any(x.startswith("sim") for x in f)
    report["windows"][1]["machine_pct"] = {"busy": 160.0, "others": 0.0, "steal": 17.0, "iowait": 0.0}
    assert any(x.endswith("(the hypervisor took 17 % of a core)") for x in failures(report))
    assert any("disk rate" in x for x in f) and any("window 1" in x for x in f) and "1 restarts" in f


#: the real soak's length: two windows of 10 s
SOAK_S = 20.0


@pytest.mark.slow
@pytest.mark.system
@pytest.mark.timeout(90)
def test_a_short_soak_keeps_the_recording_budget_and_a_bounded_memory(tmp_path: Path):
    r = run_soak(
        "face_to_face",
        duration_s=SOAK_S,
        window_s=SOAK_S / 2,
        warmup_s=6.0,
        sample_every_s=2.0,
        out=tmp_path,
        startup_timeout_s=60.0,
    )
    assert r["reaped"] and not r["interrupted"] and r["restarts"] == 0, r
    assert r["disk_bytes"] > 100_000, r  # it recorded
    assert r["disk_mb_s"] <= DISK_GOAL_MB_S, r
    assert len(r["windows"]) == 2 and all(w["phases"] > 0 for w in r["windows"]), r["windows"]
    assert set(r["components"]) == {"sim", "mocap_client", "viman", "geo", "attention_behaviour", "head_ctrl"}
    # each window's processor share per component, and the marker frame -> head pose part of the latency
    for w in r["windows"]:
        assert {*r["components"], "launcher"} <= set(w["cpu_pct"]) <= {*r["components"], "launcher", "merge"}, w
        m = w["machine_pct"]
        assert m["busy"] >= sum(w["cpu_pct"].values()) * 0.9 and m["others"] >= 0.0, w  # ticks round
        assert set(w["threads_pct"]) == {*r["components"], "launcher"} and w["threads_pct"]["geo"], w
        assert 0.0 < w["cpu_pct"]["geo"] < 200.0 and 0.0 < w["cpu_pct"]["sim"] < 200.0, w
        assert 0.0 < w["head_pose_latency_p95_ms"] <= w["latency_p95_ms"], w
        b = w["bill"]  # the launch's bill: every component, the spares apart, sim outside the product
        assert b["cpu_pct"]["geo"] > 0.0 and b["wakeups_per_s"]["geo"] > 0.0 and b["spares"], b
        assert b["product_pss_mb"] > sum(v for n, v in b["pss_mb"].items() if n != "sim"), b
    head = r["components"]["head_ctrl"]
    assert head["samples"] >= 5 and head["slope_mb_h"] is not None
    # 14 s of samples: noise of a few MB reads as hundreds of MB/h; a leak of the old kind (images
    # kept, histories without bound) reads as thousands
    assert head["slope_mb_h"] < 1000.0, head
    # the viewer's camera images: JPEG at 2 Hz per camera, each with its tag detections
    files = [Path(f) for f in r["recording"]["files"]]
    jpeg = sum(_rows(f, "/viman/left:", "EncodedImage") for f in files)
    tags = sum(_rows(f, "/viman/left/tags:", "LineStrips2D") for f in files)
    assert 0.8 * 2 * SOAK_S <= jpeg <= 2 * (SOAK_S + 15) and tags == jpeg, (jpeg, tags)  # the run, plus start-up
    assert sum(_rows(f, "/viman/left:", ":Image:") for f in files) == 0  # no raw images


def _rows(path: Path, entity: str, kind: str) -> int:
    import rerun as rr

    table = rr.chunk.RrdReader(str(path)).stream().collect().reader(index="log_time").to_arrow_table()
    cols = [c for c in table.column_names if c.startswith(entity) and kind in c]
    return max((table.num_rows - table.column(c).null_count for c in cols), default=0)
