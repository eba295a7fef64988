"""Recording and playback: a short recorded session played twice gives the same attention events.

``launch --record`` (run_once(record=True)) keeps the simulator's raw inputs in session.rrd; each
play launches mocap_client, viman, geo and head_ctrl and republishes them at their recorded timing.
What is deterministic (runtime/playback.py): the sequence of (person, kind, name) events exactly,
and their stamps within two GEO periods (GEO assesses the latest head pose at 30 Hz, slower on a
loaded machine: the tolerance takes the slowest period measured in the two plays).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from runtime.playback import PLAY_COMPONENTS, read_inputs, same_events, tolerance_s


def test_same_events_tolerates_one_cycle_but_not_another_sequence():
    a = [{"stamp_ns": 10**9, "person": "alice", "kind": "start", "name": "cup"}]
    assert same_events(a, [dict(a[0], stamp_ns=10**9 + 30_000_000)]) is None
    assert "stamps differ" in same_events(a, [dict(a[0], stamp_ns=10**9 + 200_000_000)])
    assert "sequences differ" in same_events(a, [dict(a[0], name="bowl")])
    assert "sequences differ" in same_events(a, [])


@pytest.mark.timeout(400)
def test_a_recorded_session_played_twice_gives_the_same_events(tmp_path: Path):
    from runtime.playback import play
    from runtime.session import run_once

    rec = run_once("face_to_face", duration=8.0, out=tmp_path, record=True)
    assert rec["reaped"] and rec["rrd"], rec
    rrd = Path(rec["rrd"])
    inputs = read_inputs(rrd)
    ports = {r.port for r in inputs}
    assert ports == {"markers", "stereo", "joint_state"}, ports
    assert all(r.sent_ns >= r.stamp_ns for r in inputs)

    first = play(rrd, out=tmp_path / "plays")
    second = play(rrd, out=tmp_path / "plays")
    for r in (first, second):
        assert r["reaped"] and r["sent"] == len(inputs)
        assert r["attention_messages"] > 0
    kinds = [(e["kind"], e["name"]) for e in first["events"]]
    assert ("start", "toolbox") in kinds, f"the first gaze phase (toolbox) was not recomputed: {kinds}"
    tol = tolerance_s(first, second)
    assert tol < 0.5, f"GEO ran at {1 / first['geo_period_s']:.1f} / {1 / second['geo_period_s']:.1f} Hz"
    assert same_events(first["events"], second["events"], tol) is None, (first["events"], second["events"])
    assert len(PLAY_COMPONENTS) == 4 and "sim" not in PLAY_COMPONENTS
