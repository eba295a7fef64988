"""Recording and playback: a short recorded session, played, gives the attention events of the live session.

``launch --record`` (the suite's ``recorded_session``) keeps the simulator's raw inputs in session.rrd; each
play launches mocap_client, viman, geo and head_ctrl and republishes them at their recorded timing.
What is deterministic (runtime/playback.py): the sequence of (person, kind, name) events exactly,
and their stamps within two GEO periods (GEO assesses the latest head pose at 30 Hz, slower on a
loaded machine: the tolerance takes the period measured in the play).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from shared_attention.runtime.playback import PLAY_COMPONENTS, read_inputs, same_events, tolerance_s


def test_same_events_tolerates_one_cycle_but_not_another_sequence():
    a = [{"stamp_ns": 10**9, "person": "alice", "kind": "start", "name": "cup"}]
    assert same_events(a, [dict(a[0], stamp_ns=10**9 + 30_000_000)]) is None
    assert "stamps differ" in same_events(a, [dict(a[0], stamp_ns=10**9 + 200_000_000)])
    assert "sequences differ" in same_events(a, [dict(a[0], name="bowl")])
    assert "sequences differ" in same_events(a, [])


def test_recorded_inputs_read_back_as_the_exact_payloads(tmp_path: Path):
    import rerun as rr
    from shared_attention.interfaces.codec import decode, encode
    from shared_attention.interfaces.messages import CameraInfo, Image, JointState, MarkerFrame, Pose, StereoImages
    from shared_attention.sim.input_record import log_input

    stream = rr.RecordingStream("test_playback", recording_id="rec")
    stream.save(str(tmp_path / "sim.rrd"))
    t = 1_797_000_000_123_456_789
    info = CameraInfo(
        camera="left",
        width=8,
        height=4,
        K=(1.0, 0.0, 4.0, 0.0, 1.0, 2.0, 0.0, 0.0, 1.0),
        T_head_camera=Pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
    )
    img = Image(camera="left", width=8, height=4, encoding="mono8", data=bytes(range(32)))
    msgs = [
        (
            "markers",
            MarkerFrame(stamp_ns=t, sent_ns=t + 7, seq=1, source="sim", frame_number=1, positions_m=[[1.0, 2.0, 3.0]]),
        ),
        (
            "joint_state",
            JointState(
                stamp_ns=t + 1,
                sent_ns=t + 9,
                seq=1,
                source="sim",
                names=["pan", "tilt"],
                position_rad=[0.1, -0.2],
                velocity_rad_s=[0.0, 0.0],
            ),
        ),
        (
            "stereo",
            StereoImages(
                stamp_ns=t + 2, sent_ns=t + 5, seq=1, source="sim", left=img, right=img, left_info=info, right_info=info
            ),
        ),
        (
            "markers",
            MarkerFrame(
                stamp_ns=t + 3, sent_ns=t + 11, seq=2, source="sim", frame_number=2, positions_m=[[1.0, 2.0, 3.5]]
            ),
        ),
    ]
    for port, m in msgs:
        log_input(stream, port, m)
    stream.flush()
    stream.disconnect()
    got = read_inputs(tmp_path / "sim.rrd")
    assert [(r.port, r.sent_ns) for r in got] == [
        ("stereo", t + 5),
        ("markers", t + 7),
        ("joint_state", t + 9),
        ("markers", t + 11),
    ]  # in the order they were sent
    by_sent = {m.sent_ns: (port, m) for port, m in msgs}
    for r in got:
        port, m = by_sent[r.sent_ns]
        assert r.payload == encode(m) and r.stamp_ns == m.stamp_ns
        back = decode(r.payload, type(m))
        assert (back.seq, back.source, back.sent_ns) == (m.seq, m.source, m.sent_ns) and encode(back) == r.payload


def test_a_run_directory_plays_all_its_segments_in_order(tmp_path: Path):
    import rerun as rr
    from shared_attention.interfaces.messages import MarkerFrame
    from shared_attention.runtime.playback import session_scenario
    from shared_attention.sim.input_record import log_input

    t = 1_797_000_000_000_000_000
    for seg in range(2):  # two merged segments, written out of order on purpose
        stream = rr.RecordingStream("test_playback", recording_id="rec")
        stream.save(str(tmp_path / f"session-{1 - seg:04d}.rrd"))
        for i in range(3):
            k = (1 - seg) * 3 + i
            log_input(
                stream,
                "markers",
                MarkerFrame(
                    stamp_ns=t + k,
                    sent_ns=t + k + 1,
                    seq=k + 1,
                    source="sim",
                    frame_number=k,
                    positions_m=[[1.0, 2.0, float(k)]],
                ),
            )
        stream.flush()
        stream.disconnect()
    (tmp_path / "launch.json").write_text('{"scenario": "face_to_face", "seed": 3, "pid": 1}')
    got = read_inputs(tmp_path)
    assert [r.stamp_ns - t for r in got] == list(range(6))
    assert session_scenario(tmp_path) == ("face_to_face", 3)
    unmerged = tmp_path / "unmerged"
    unmerged.mkdir()
    with pytest.raises(ValueError, match="shared-attention merge"):
        read_inputs(unmerged)


def test_a_session_without_recorded_inputs_is_refused(tmp_path: Path):
    import rerun as rr

    stream = rr.RecordingStream("test_playback", recording_id="rec")
    stream.save(str(tmp_path / "empty.rrd"))
    stream.log("events", rr.TextLog("nothing recorded"))
    stream.flush()
    stream.disconnect()
    with pytest.raises(ValueError, match="launched with --record"):
        read_inputs(tmp_path / "empty.rrd")


@pytest.mark.system
@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_recorded_session_played_gives_the_events_of_the_live_session(recorded_session, tmp_path: Path):
    from shared_attention.runtime.playback import event_rows, play

    rrd = recorded_session["rrd"]  # launched with --record (conftest.py); the toolbox phase ends ~8.5 s
    inputs = read_inputs(rrd)
    ports = {r.port for r in inputs}
    assert ports == {"markers", "stereo", "joint_state"}, ports
    assert all(r.sent_ns >= r.stamp_ns for r in inputs)

    played = play(rrd, out=tmp_path / "plays")
    assert played["reaped"] and played["sent"] == len(inputs)
    assert played["attention_messages"] > 0
    kinds = [(e["kind"], e["name"]) for e in played["events"]]
    assert ("start", "toolbox") in kinds, f"the first gaze phase (toolbox) was not recomputed: {kinds}"
    # the live session's GEO saw the same inputs at the same times: the same events, stamps within
    # two GEO periods and half as much again (under a host's steal one cycle slips further); a
    # different sequence fails at once. Compared where both looked: after the live collection began
    # (and its subscription reached the router) and before the recording's last second (a dwell
    # that the live session completed after its inputs stopped being recorded)
    tol = 1.5 * tolerance_s(played)
    assert tol < 0.5, f"GEO ran at {1 / played['geo_period_s']:.1f} Hz"
    both = event_rows(recorded_session["events"]) + played["events"]
    lo_ns = clear_of(both, recorded_session["events_from_ns"] + 500_000_000, +1, tol)
    hi_ns = clear_of(both, inputs[-1].stamp_ns - 1_000_000_000, -1, tol)

    def window(rows: list[dict]) -> list[dict]:
        return [e for e in rows if lo_ns <= e["stamp_ns"] <= hi_ns]

    live, replayed = window(event_rows(recorded_session["events"])), window(played["events"])
    assert any(e["name"] == "toolbox" for e in live), live
    assert same_events(live, replayed, tol) is None, (live, replayed)
    assert len(PLAY_COMPONENTS) == 5 and "sim" not in PLAY_COMPONENTS and "attention_behaviour" in PLAY_COMPONENTS


def clear_of(events: list[dict], bound_ns: int, direction: int, tolerance_s: float) -> int:
    """``bound_ns`` moved (later for +1, earlier for -1) until no event lies within ``tolerance_s`` of
    it, so that an event and its counterpart a cycle away fall on the same side of the bound."""
    tol_ns = int(tolerance_s * 1e9)
    moved = True
    while moved:
        moved = False
        for e in events:
            if abs(e["stamp_ns"] - bound_ns) < tol_ns:
                bound_ns = e["stamp_ns"] + direction * tol_ns
                moved = True
    return bound_ns
