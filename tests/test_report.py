"""``shared-attention report --from DIR``: the results page from fixed JSON, without running anything."""

from __future__ import annotations

import json

import pytest
from shared_attention.evaluation import report
from shared_attention.evaluation.report import cell, parse_json_output, replace_block

PNG = b"\x89PNG\r\n\x1a\n"


def eval_row(seed: int, p95: float, person: str = "alice") -> dict:
    return {
        "scenario": "face_to_face",
        "spec": "face_to_face",
        "seed": seed,
        "person": person,
        "phases": 4,
        "phase_accuracy": 1.0,
        "frame_agreement": 0.98,
        "latency_median_ms": 20.0,
        "latency_p95_ms": p95,
        "duration_s": 10.0,
        "passed": True,
        "failures": [],
        "goal": "median <= 25 ms, p95 <= 50 ms",
        "meets_goal": p95 <= 50.0,
        "latency_samples_ms": [15.0 + (k % 20) for k in range(200)] + [p95] * 12,
        "attention_timeline": {
            person: {
                "truth": [[0.0, "none"], [2.0, "cup"], [6.0, "toolbox"]],
                "geo": [[0.0, "none"], [2.3, "cup"], [6.4, "toolbox"]],
            }
        },
    }


def soak_report() -> dict:
    trace = [[10.0 * k, 300.0 + 0.1 * k] for k in range(7)]
    return {
        "scenario": "face_to_face",
        "duration_s": 60.0,
        "warmup_s": 20.0,
        "components": {"geo": {"rss_start_mb": 300.0, "rss_end_mb": 300.6, "slope_mb_h": 9.5, "trace": trace}},
        "disk_mb_s": 0.09,
        "restarts": 0,
        "windows": [
            {"window": i, "from_s": 20.0 * i, "to_s": 20.0 * (i + 1), "phase_accuracy": 1.0, "latency_p95_ms": 40.0}
            | {"cpu_pct": {"geo": 30.0 + i, "sim": 50.0}}
            for i in range(3)
        ],
        "failures": [],
    }


@pytest.fixture
def saved(tmp_path):
    d = tmp_path / "saved"
    d.mkdir()
    (d / "eval.json").write_text(json.dumps([eval_row(0, 41.0), eval_row(1, 57.5)], indent=1))
    geo = [
        {"resolution": "320x240", "objects": 10, "ours_ms": 4.2, "ours_over_single": 1.21, "goal": "<= 1.3x"},
        {"resolution": "640x480", "objects": 10, "ours_ms": 9.9, "ours_over_single": 1.44, "goal": "<= 1.3x"},
    ]
    geo[0]["meets_goal"], geo[1]["meets_goal"] = True, False
    (d / "geo.json").write_text("".join(json.dumps(r) + "\n" for r in geo))  # JSON lines
    rows = [{"port": "head_pose", "rate_hz": 120, "median_ms": 0.08, "core_share_pct": 1.0}]
    total = {"core_share_pct": 6.0, "goal": "<= 15 %", "meets_goal": True}
    (d / "ros2.json").write_text(json.dumps({"rows": rows, **total}))
    (d / "soak.json").write_text(json.dumps(soak_report()))
    faults = [
        {"fault": "kill -9 geo", "at_s": 5.0, "outage_s": 1.2, "recovery_s": 2.5, "lost": 0, "rejected": 0},
        {"fault": "markers occluded 2 s", "at_s": 20.0, "outage_s": 2.0, "recovery_s": None, "lost": 0, "rejected": 0},
    ]
    (d / "faults.json").write_text(json.dumps(faults))
    manifest = {
        "quick": True,
        "date": "2030-01-02 03:04 UTC",
        "machine": {"cores": 2, "cpu": "Test CPU 9000", "gl_renderer": "llvmpipe (test)"},
        "runs": {
            "eval": {"command": "shared-attention eval face_to_face --json eval.json", "rc": 1, "duration_s": 61.0},
            "geo": {"command": "shared-attention bench geo --quick --json geo.json", "rc": 0, "duration_s": 9.0},
            "head_ctrl": {
                "command": "shared-attention bench head_ctrl --json head_ctrl.json",
                "rc": None,
                "error": "this version of the command has no --json option",
            },
        },
    }
    (d / report.MANIFEST).write_text(json.dumps(manifest))
    return d


def test_page_from_saved_json(saved, tmp_path):
    out = tmp_path / "docs" / "RESULTS.md"
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\nbefore\n{report.BEGIN}\nold table\n{report.END}\nafter\n")
    assert report.main(["--from", str(saved), "--out", str(out), "--readme", str(readme), "--quiet"]) == 0
    page = out.read_text()
    # the header names the machine, the date and the version
    assert "2 cores, Test CPU 9000" in page and "llvmpipe (test)" in page and "2030-01-02 03:04 UTC" in page
    assert "- version: shared-attention " in page
    # one table per area that has results, each under its exact command
    for title in ("## Whole loop (eval)", "## GEO", "## head_ctrl", "## ros2", "## Faults", "## Soak"):
        assert title in page
    assert "`shared-attention eval face_to_face --json eval.json` (exit status 1, 61 s)" in page
    assert "`shared-attention bench geo --quick --json geo.json` (9 s)" in page
    # no manifest entry: the job's own quick command line
    assert "`shared-attention bench ros2 --repeat 100 --json ros2.json`" in page
    # goals beside the rows, and a miss stands out; GEO's ratio and the loop's latency are
    # reported without a goal of their own (eval's goal: each run passes its thresholds)
    assert "| 320x240 | 10 | 4.20 | 1.21 | - | - |" in page
    assert "| 640x480 | 10 | 9.90 | 1.44 | - | - |" in page
    assert "| face_to_face seed 1 (alice) |" in page
    assert "57.5 | pass | passes its scene's thresholds | yes |" in page
    assert "| - | all | - | - | 6.00 | <= 15 % | yes |" in page
    # a 60 s soak's memory slope is noise: reported, no verdict
    assert "| geo memory | 300.0 | 300.6 | - | 9.50 | MB/h | no verdict under 600 s | - |" in page
    assert "| markers occluded 2 s |" in page and page.count("recovers, nothing lost, budgets kept") == 2
    # a command that failed is a row that says why
    assert "| **failed**: this version of the command has no --json option |" in page
    # the plots exist, are PNGs and are linked from the page
    for stem in ("latency", "attention", "soak"):
        png = out.parent / "img" / f"{stem}.png"
        assert png.read_bytes()[:8] == PNG
        assert f"](img/{stem}.png)" in page
    # the README's block became the short table, linking the page; the rest is untouched
    text = readme.read_text()
    assert "old table" not in text and text.startswith("# x\n\nbefore\n") and text.endswith(f"{report.END}\nafter\n")
    geo = "| [GEO](docs/RESULTS.md#geo) | assessment 4.20 to 9.90 ms; 1.21 to 1.44x one render | - | - |"
    assert geo + " `shared-attention bench geo --quick --json geo.json` |" in text
    assert "| [ros2](docs/RESULTS.md#ros2) | 6.0 % of a core | <= 15 % | 1/1 |" in text
    assert "| [head_ctrl](docs/RESULTS.md#head_ctrl) | failed: this version of the command has no --json" in text


def test_unreadable_json_is_a_failed_row(saved, tmp_path):
    (saved / "geo.json").write_text("{not json")
    out = tmp_path / "RESULTS.md"
    assert report.main(["--from", str(saved), "--out", str(out), "--readme", str(tmp_path / "none.md"), "--quiet"]) == 0
    section = out.read_text().split("## GEO")[1].split("##")[0]
    assert "**failed**" in section and "geo.json" in section


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        report.main(["--from", str(tmp_path / "missing"), "--out", str(tmp_path / "R.md")])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "not a directory" in err and len(err.splitlines()) == 1
    with pytest.raises(SystemExit) as e:
        report.main(["--only", "geo,nope", "--out", str(tmp_path / "R.md")])
    assert e.value.code == 2


def test_json_lines_and_documents_read_alike():
    assert parse_json_output('{"a": 1}\n{"a": 2}\n') == [{"a": 1}, {"a": 2}]
    assert parse_json_output('[{"a": 1}]') == [{"a": 1}]
    with pytest.raises(ValueError):
        parse_json_output("  ")


def test_cells_and_block():
    assert cell(None) == "-" and cell(True) == "yes" and cell(0.25, ".0%") == "25%" and cell(1234.5) == "1234"
    assert cell(float("nan"), ".2f") == "-" and cell(3, ".2f") == "3"
    assert cell("a|b") == "a\\|b"
    assert replace_block("no markers here", "x") is None
