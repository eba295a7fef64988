"""One real multi-process evaluation: the first gaze phase of face_to_face through every component.

``shared-attention eval face_to_face --duration 12`` in its own process (sim, mocap_client, viman,
geo, head_ctrl and a Zenoh router): every judged phase must be right, and once the command returns
no process of the run may be left. Latency and the other thresholds are not asserted here (they
depend on the machine's load; docs/EVAL.md has the measured numbers).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.system, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]


def _running(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    state = stat.rsplit(")", 1)[1].split()[0]
    return b"shared_attention.runtime.run" in cmdline and state != "Z"


@pytest.mark.timeout(150)
def test_eval_face_to_face_first_gaze_phase(tmp_path: Path):
    out_json = tmp_path / "eval.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "shared_attention",
            "eval",
            "face_to_face",
            "--duration",
            "12",
            "--out",
            str(tmp_path / "runs"),
            "--json",
            str(out_json),
            "--quiet",
        ],
        cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out_json.exists(), f"no JSON written (rc {proc.returncode}):\n{proc.stdout}\n{proc.stderr[-3000:]}"
    rows = json.loads(out_json.read_text())
    assert len(rows) == 1, rows
    row = rows[0]
    assert row["scenario"] == "face_to_face" and row["seed"] == 0
    assert "error" not in row, row["error"]
    assert row["phases"] >= 2, row.get("phase_detail")
    assert row["phase_accuracy"] == 1.0, row.get("phase_detail")
    assert {"frame_agreement", "reaction_p95_s", "latency_p95_ms"} <= set(row)
    # GEO's share split by GEO (modules/geo/stage_times.py): each stage non-negative, the decision
    # (a render at least) a real duration, and the three within what the loop took end to end
    stages = [row[f"geo_{s}_median_ms"] for s in ("hop", "wait", "decide")]
    assert all(x >= 0 for x in stages) and row["geo_decide_median_ms"] > 0.5, row
    assert row["geo_decide_p95_ms"] >= row["geo_decide_median_ms"]
    assert sum(stages) <= row["head_target_latency_p95_ms"], row
    assert proc.returncode == (0 if row["passed"] else 1)
    assert "face_to_face" in proc.stdout and "phase acc" in proc.stdout
    assert row["reaped"] is True
    summary = json.loads((Path(row["run_dir"]) / "summary.json").read_text())
    assert len(summary["pids"]) == 6  # sim, mocap_client, viman, geo, attention_behaviour, head_ctrl
    left = [pid for pid in summary["pids"] if _running(pid)]
    assert not left, f"processes left after the eval: {left}"
