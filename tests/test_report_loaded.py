"""The results page's loaded runs (the loop beside busy processes) and the short soak's slope (no
processes: the commands are stood in for)."""

from __future__ import annotations

import json

from shared_attention.evaluation import report
from shared_attention.evaluation.soak import SLOPE_MIN_S, failures, slope_judged


def _row(scenario: str, p95: float, acc: float = 1.0, passed: bool = True) -> dict:
    return {
        "scenario": scenario,
        "seed": 0,
        "phase_accuracy": acc,
        "latency_median_ms": 9.0,
        "latency_p95_ms": p95,
        "passed": passed,
        "failures": [] if passed else ["phase accuracy 0.75 < 1"],
        "goal": "median <= 25 ms, p95 <= 50 ms",
        "meets_goal": p95 <= 50.0,
    }


def test_a_loaded_run_meets_its_goal_only_passing_with_every_phase_and_the_p95():
    rows = report.loaded_eval_rows(
        [_row("face_to_face", 39.4), _row("laptop", 51.0), _row("occluded_cup", 20.0, acc=0.75, passed=False)]
    )
    assert [r["meets_goal"] for r in rows] == [True, False, False]
    assert {r["goal"] for r in rows} == {report.LOADED_GOAL} and "p95 <= 50 ms" in report.LOADED_GOAL


def test_the_loaded_jobs_run_the_loop_scenes_beside_their_load_in_the_full_report_only():
    jobs = {j.name: j for j in report.JOBS}
    quiet, busy, default = jobs["eval_quiet"], jobs["eval_busy"], jobs["eval_default_priority"]
    for j in (quiet, busy, default):
        assert j.full_only and j.full == ("face_to_face", "occluded_cup", "laptop", "hand_occlusion")
    assert quiet.load is None and busy.load == report.Load(2) and default.load == report.Load(1, at_loop=False)
    assert dict(default.env) == {"SA_LOOP_NICENESS": "0"} and not busy.env
    names = [j.name for j in report.JOBS]
    assert names.index("eval_quiet") + 1 == names.index("eval_busy")  # the same sitting, side by side
    cmd = report.job_command(default, default.argv(False, "/x/e.json"), "/x/e.json")
    assert cmd.startswith("SA_LOOP_NICENESS=0 shared-attention eval face_to_face occluded_cup")
    assert report.Load(2).words().startswith("beside 2 busy processes at the loop's niceness (")
    assert report.Load(1, at_loop=False).words().startswith("beside 1 busy process at the default niceness (")


def test_quick_skips_the_loaded_runs(tmp_path, monkeypatch):
    ran = []

    def fake_run(job, quick, save, say):
        ran.append(job.name)
        path = save / f"{job.name}.json"
        path.write_text(json.dumps([_row("face_to_face", 12.0)]))
        return report.Outcome(job.name, f"shared-attention {job.name}", rc=0, duration_s=1.0, data=[_row("x", 1.0)])

    monkeypatch.setattr(report, "run_job", fake_run)
    monkeypatch.setattr(report, "draw_plots", lambda *a: {})
    monkeypatch.setattr(report, "machine_info", lambda: {"cores": 2, "cpu": "Test CPU", "gl_renderer": "test"})
    out = tmp_path / "R.md"
    args = ["--save", str(tmp_path / "s"), "--out", str(out), "--readme", str(tmp_path / "none.md"), "--quiet"]
    assert report.main(["--quick", *args]) == 0
    assert "eval" in ran and not any(n.startswith("eval_") for n in ran)
    ran.clear()
    assert report.main(args) == 0
    assert {"eval_quiet", "eval_busy", "eval_default_priority"} <= set(ran)
    assert "## Whole loop, both cores busy" in out.read_text()


def test_a_short_soak_gives_its_slope_no_verdict():
    short = {"duration_s": 60.0, "components": {"geo": {"slope_mb_h": 40.0}}, "disk_mb_s": 0.1, "restarts": 0}
    assert not slope_judged(short) and failures({**short, "windows": []}) == []
    long = {**short, "duration_s": SLOPE_MIN_S, "windows": []}
    assert slope_judged(long) and failures(long)[0].startswith("geo: memory grows")
    rows = report.soak_rows({**short, "windows": []})
    assert rows[0]["meets_goal"] is None and "no verdict" in rows[0]["goal"]


def test_the_summary_leaves_an_unjudged_slope_out_of_the_soak_s_headline():
    soak = next(j for j in report.JOBS if j.name == "soak")
    data = {
        "duration_s": 60.0,
        "components": {"geo": {"slope_mb_h": 337.0}},
        "disk_mb_s": 0.1,
        "restarts": 0,
        "windows": [{"window": 0, "from_s": 0.0, "to_s": 20.0, "latency_p95_ms": 12.3}],
    }
    line = report.headline(soak, report.soak_rows(data))
    assert "12.3" in line and "337" not in line and "memory slope" not in line
