"""mocap_client with several persons in one unlabelled cloud: identification, stale reasons, bounded cost,
and the knowledge refusing caps that could be taken for each other."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from shared_attention.bench.mocap import run_multi
from shared_attention.modules.mocap_client.cap_model import CapModel, from_person
from shared_attention.modules.mocap_client.identify import MAX_SEARCH_POINTS, by_distances
from shared_attention.modules.mocap_client.pose_filter import rot_exp, rot_log
from shared_attention.modules.mocap_client.tracker import MultiTracker
from shared_attention.scene.scenario import BUILTIN_DIR, ScenarioError, load_knowledge


@pytest.mark.parametrize("persons", [2, 4])
@pytest.mark.parametrize("noise_mm", [0.0, 1.0, 2.0])
def test_several_caps_identified_with_noise_dropout_and_strays(persons, noise_mm):
    """Heads 0.3 m apart, 20 % dropout, 10 strays: every pose given is the right person's."""
    r = run_multi(persons, 0, 240, noise_mm * 1e-3, 0.2, seed=persons * 10 + int(noise_mm), strays=10)
    assert r["wrong"] == 0, r  # never a wrong pose without a stale flag
    assert r["correct"] >= 0.995 * r["posed"], r
    assert r["posed"] >= 0.97 * r["visible"], r  # frames with >= 3 of the cap's markers get a pose


def _cap(name: str, p: np.ndarray) -> CapModel:
    return CapModel(name, tuple(f"{name}_{i}" for i in range(len(p))), p)


CAP_A = _cap(
    "alice",
    np.array(
        [
            [0.087, 0.013, 0.094],
            [-0.011, 0.040, 0.110],
            [-0.046, -0.082, 0.092],
            [-0.090, -0.009, 0.093],
            [0.037, 0.043, 0.105],
        ]
    ),
)


def _at(cap: CapModel, x_m: float, y_m: float, yaw_rad: float = 0.0) -> np.ndarray:
    R = rot_exp(np.array([0.0, 0.0, yaw_rad]))
    return cap.p_head_markers @ R.T + np.array([x_m, y_m, 1.2])


def test_lost_person_is_stale_with_a_reason_and_the_other_keeps_its_pose():
    cap_b = _cap("bob", np.array([[0.06, 0.0, 0.1], [-0.05, 0.07, 0.09], [-0.04, -0.08, 0.095], [0.0, 0.0, 0.125]]))
    mt = MultiTracker([CAP_A, cap_b])
    for i in range(20):
        outs = mt.step(i * 8_000_000, np.vstack([_at(CAP_A, 0.0, 0.15), _at(cap_b, 0.0, -0.15)]))
    assert [o.person for o in outs] == ["alice", "bob"] and not any(o.stale for o in outs)
    for i in range(20, 30):  # bob leaves the volume
        outs = mt.step(i * 8_000_000, _at(CAP_A, 0.0, 0.15))
    a, b = outs
    assert not a.stale and a.reason == ""
    assert b.stale and b.reason.startswith("lost"), b.reason
    assert b.age_s == pytest.approx(10 * 0.008, abs=1e-6)


def test_symmetric_cap_is_ambiguous_never_posed():
    """A rectangle of markers has two labellings that fit exactly: stale, reason 'ambiguous'."""
    square = _cap("carol", np.array([[0.05, 0.03, 0.1], [-0.05, 0.03, 0.1], [-0.05, -0.03, 0.1], [0.05, -0.03, 0.1]]))
    mt = MultiTracker([CAP_A, square])
    # carol has never been posed, so she gives no output at all; alice is posed
    outs = mt.step(0, np.vstack([_at(CAP_A, 0.0, 0.3), _at(square, 0.0, -0.3, 0.4)]))
    assert [o.person for o in outs] == ["alice"]
    tr = mt.trackers["carol"]
    tr.step(100_000_000, _at(square, 0.0, -0.3, 0.4))
    assert tr.last is None and tr._why.startswith("ambiguous"), tr._why


def test_large_cloud_identification_is_bounded():
    """The largest cloud searched (MAX_SEARCH_POINTS markers over a room): found in bounded memory
    (no M x M arrays); a bigger one is refused (tests/test_mocap_cloud_bounds.py)."""
    rng = np.random.default_rng(3)
    m = MAX_SEARCH_POINTS - CAP_A.n
    cloud = np.vstack([rng.uniform([-3, -3, 0], [3, 3, 2.5], (m, 3)), _at(CAP_A, 0.5, 0.5)])
    tracemalloc.start()
    sols = by_distances(CAP_A.distances(), cloud, 0.004)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 10e6, f"{peak / 1e6:.0f} MB"  # the M x M masks took 8 bytes x M^2 x N^2 / 2
    assert sols and np.array_equal(sols[0], np.arange(m, m + CAP_A.n))


def _two_person_yaml(tmp_path: Path, bob_markers: str) -> Path:
    text = (BUILTIN_DIR / "face_to_face.yaml").read_text()
    after_persons = "  person_cameras:" if "  person_cameras:" in text else "  objects:"
    head, tail = text.split(after_persons, 1)
    bob = f"""    - name: bob
      seat: {{position: [1.55, 0.5, 0.0], yaw_deg: 180}}
      head_in_seat_m: [0.0, 0.0, 1.20]
      eyes_in_head_m: [0.085, 0.0, 0.02]
      cap_markers_in_head_m:
{bob_markers}
      posture:
        left_hand_m: [0.38, 0.18, 0.78]
        right_hand_m: [0.38, -0.18, 0.78]
"""
    path = tmp_path / "two.yaml"
    path.write_text(head + bob + after_persons + tail)
    return path


def test_knowledge_refuses_a_cap_too_close_to_another_persons(tmp_path):
    # bob's cap is alice's, shifted by 2 mm on one marker: the same distances
    bob = """        B1: [0.087, 0.013, 0.094]
        B2: [-0.011, 0.040, 0.110]
        B3: [-0.046, -0.082, 0.092]
        B4: [-0.090, -0.009, 0.093]
        B5: [0.037, 0.043, 0.107]"""
    path = _two_person_yaml(tmp_path, bob)
    with pytest.raises(ScenarioError) as e:
        load_knowledge(path)
    msg = str(e.value)
    lines = path.read_text().splitlines()
    bob_lines = [i + 1 for i, x in enumerate(lines) if x.strip().startswith("B")]
    alice_lines = [i + 1 for i, x in enumerate(lines) if x.strip().startswith("C") and ": [" in x]
    assert f"{path}:" in msg and "'bob'" in msg and "'alice'" in msg, msg
    assert e.value.line in bob_lines, msg  # the line of one of bob's two markers
    assert any(f"{path}:{n})" in msg for n in alice_lines), msg  # and where alice's cap is


def test_knowledge_accepts_distinct_caps(tmp_path):
    """Two 4-marker caps whose distances (33-84 mm and 98-168 mm) never come within 8 mm."""
    bob = """        B1: [-0.044, 0.023, 0.104]
        B2: [0.104, -0.026, 0.041]
        B3: [0.029, -0.055, 0.097]
        B4: [0.043, 0.094, 0.051]"""
    path = _two_person_yaml(tmp_path, bob)
    alice = """        C1: [0.003, 0.004, 0.115]
        C2: [0.051, 0.019, 0.101]
        C3: [-0.003, -0.028, 0.112]
        C4: [-0.032, 0.028, 0.107]
"""
    text = path.read_text()
    start = text.index("        C1:")
    end = text.index("      posture:", start)
    path.write_text(text[:start] + alice + text[end:])
    k = load_knowledge(path)
    assert [p.name for p in k.persons] == ["alice", "bob"]


def test_presence_appears_lost_with_times_and_reason_and_round_trips():
    from shared_attention.interfaces.codec import decode, encode
    from shared_attention.interfaces.messages import PersonsPresent
    from shared_attention.modules.mocap_client.head_pose import persons_present_message
    from shared_attention.modules.mocap_client.presence import Presence

    mt = MultiTracker([CAP_A])
    pres = Presence(["alice", "bob"], lost_after_s=0.5, heartbeat_s=0.5)
    sent = []
    for i in range(200):  # 8 ms frames: alice seen for 0.8 s, then gone
        t = i * 8_000_000
        outs = mt.step(t, _at(CAP_A, 0.0, 0.0) if i < 100 else np.zeros((0, 3)))
        if pres.update(t, outs):
            sent.append((t, {s.person: (s.tracked, s.since_ns, s.reason) for s in pres.state.values()}))
    assert sent[0][1]["alice"] == (True, 0, "") and sent[0][1]["bob"] == (False, 0, "never seen")
    lost = [(t, s["alice"]) for t, s in sent if not s["alice"][0]]
    t_lost, (_, since, reason) = lost[0]
    assert since == t_lost and abs(t_lost - (99 * 8_000_000 + 500_000_000)) <= 8_000_000
    assert reason.startswith("lost"), reason
    assert len(sent) <= 2 + 200 * 0.008 / 0.5 + 1  # changes and heartbeats, not every frame
    msg = persons_present_message(sent[-1][0], pres)
    back = decode(encode(msg), PersonsPresent)
    assert [(s.person, s.tracked) for s in back.persons] == [("alice", False), ("bob", False)]


def test_simulator_streams_every_persons_cap_in_one_cloud_and_both_are_tracked(tmp_path):
    """Two persons with distinct caps: the simulator's cloud holds both, the tracker poses both."""
    from shared_attention.modules.mocap_client.cap_model import from_person
    from shared_attention.sim.core import SimCore
    from shared_attention.sim.world import load_scenario

    path = _two_person_yaml(
        tmp_path,
        """        B1: [-0.044, 0.023, 0.104]
        B2: [0.104, -0.026, 0.041]
        B3: [0.029, -0.055, 0.097]
        B4: [0.043, 0.094, 0.051]""",
    )
    text = path.read_text()
    start = text.index("        C1:")
    end = text.index("      posture:", start)
    path.write_text(
        text[:start]
        + """        C1: [0.003, 0.004, 0.115]
        C2: [0.051, 0.019, 0.101]
        C3: [-0.003, -0.028, 0.112]
        C4: [-0.032, 0.028, 0.107]
"""
        + text[end:]
    )
    sc = load_scenario(path)
    core = SimCore(sc, start_ns=0, seed=3, marker_noise_mm=0.5, marker_dropout=0.1, marker_strays=4)
    mt = MultiTracker([from_person(p) for p in sc.knowledge.persons])
    posed = {"alice": 0, "bob": 0}
    for i in range(120):
        msg, _ = core.mocap(i * 8_333_333)
        assert len(msg.positions_m) <= 4 + 4 + 4
        for o in mt.step(msg.stamp_ns, np.array(msg.positions_m)):
            if not o.stale:
                posed[o.person] += 1
                if o.person == "bob":
                    T = sc.knowledge.person("bob").T_world_head_nominal()
                    assert np.linalg.norm(o.T_world_head[:3, 3] - T[:3, 3]) < 0.01
    assert posed["alice"] >= 110 and posed["bob"] >= 110, posed


def test_two_caps_tracked_through_bursty_delivery_never_a_wrong_pose():
    """A loaded source delivers late, then in bursts: frames 1 ms apart, then 20-35 ms gaps. The
    cap's velocity must not turn 1 ms of marker noise into metres per second (it once predicted
    alice's cap 2 cm off and a wrong 3-marker labelling won, 45 deg off, not stale)."""
    from shared_attention.sim.core import SimCore
    from shared_attention.sim.world import load_scenario

    sc = load_scenario("two_people")
    core = SimCore(sc, 0, seed=0)
    core.start(0)
    tracker = MultiTracker([from_person(p) for p in core.knowledge.persons])
    rng = np.random.default_rng(1)
    t_s, wrong, stale, posed = 2.5, [], 0, 0
    while t_s < 8.0:  # alice's toolbox hold, bob's gaze shift to it
        t_s += float(rng.choice([0.001, 0.0083, 0.0083, 0.0083, 0.02, 0.035]))
        now = int(t_s * 1e9)
        msg, _ = core.mocap(now)
        for o in tracker.step(now, np.array(msg.positions_m).reshape(-1, 3), None):
            R_true = core.player.state(t_s).persons[o.person].T_world_head[:3, :3]
            err_deg = np.degrees(np.linalg.norm(rot_log(o.T_world_head[:3, :3].T @ R_true)))
            stale += o.stale
            posed += not o.stale
            if not o.stale and err_deg > 5.0:
                wrong.append((round(t_s, 3), o.person, round(float(err_deg), 1)))
    assert wrong == []
    assert stale <= 0.01 * (stale + posed), (stale, posed)


def test_the_batched_prediction_gives_the_poses_of_the_one_by_one_path(monkeypatch):
    """MultiTracker fits every person its prediction identifies at once (and reports those it finds
    with 1 or 2 markers lost); the same frames through the one-by-one path (the batch turned off)
    give the same poses, the same stale flags and the same reasons."""
    from shared_attention.bench.mocap import head_motion, multi_cloud, random_caps, seat_heads

    rng = np.random.default_rng(3)
    caps = random_caps(3, rng)
    truths = [head_motion(T0, 240, rng) for T0 in seat_heads(3)]
    frames = [multi_cloud(caps, truths, i, 0.001, 0.2, 20, rng)[0] for i in range(240)]
    batched = MultiTracker(caps)
    got = [batched.step(int(i * 1e9 / 120), f) for i, f in enumerate(frames)]
    assert batched.batched > 0.6 * 3 * 240  # most person-frames go through the batch
    monkeypatch.setattr(MultiTracker, "_predicted_fits", lambda self, now, p, valid, every=None, floats=None: {})
    single = MultiTracker(caps)
    ref = [single.step(int(i * 1e9 / 120), f) for i, f in enumerate(frames)]
    assert single.batched == 0
    few = [o for outs in got for o in outs if o.reason.endswith("markers where predicted, a pose needs 3")]
    assert len(few) > 10  # 20 % dropout: 2 of 5 markers seen now and then
    for a_outs, b_outs in zip(got, ref, strict=True):
        key = [(o.person, o.stale, o.reason, o.markers_used) for o in a_outs]
        assert key == [(o.person, o.stale, o.reason, o.markers_used) for o in b_outs]
        for a, b in zip(a_outs, b_outs, strict=True):
            np.testing.assert_allclose(a.T_world_head, b.T_world_head, atol=1e-9)
            np.testing.assert_array_equal(a.assignment, b.assignment)


def test_a_cloud_given_as_float_tuples_tracks_as_its_array():
    """A decoded MarkerFrame's list of (x, y, z) floats is read as it is (no array a frame): every
    output equals that of the same frames as arrays, a frame with a NaN point (read as an array)
    and the frames where persons are lost or acquired included."""
    from shared_attention.bench.mocap import head_motion, multi_cloud, random_caps, seat_heads

    rng = np.random.default_rng(5)
    caps = random_caps(3, rng)
    truths = [head_motion(T0, 240, rng) for T0 in seat_heads(3)]
    frames = [multi_cloud(caps, truths, i, 0.001, 0.2, 20, rng)[0] for i in range(240)]
    frames[100] = np.vstack([frames[100], [np.nan, 0.0, 0.0]])
    as_arrays, as_floats = MultiTracker(caps), MultiTracker(caps)
    for i, f in enumerate(frames):
        stamp = int(i * 1e9 / 120)
        a = as_arrays.step(stamp, f)
        b = as_floats.step(stamp, [tuple(q) for q in f.tolist()])
        assert [(o.person, o.stale, o.reason, o.markers_used) for o in a] == [
            (o.person, o.stale, o.reason, o.markers_used) for o in b
        ]
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x.T_world_head, y.T_world_head)
            np.testing.assert_array_equal(x.gaze_origin_m, y.gaze_origin_m)
            np.testing.assert_array_equal(x.assignment, y.assignment)
            np.testing.assert_array_equal(x.residuals_mm, y.residuals_mm)
    assert as_floats.batched == as_arrays.batched > 0.6 * 3 * 240
