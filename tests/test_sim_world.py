"""The world part of scenarios: every built-in scenario loads and plays; head motion; errors."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.scene.scenario import builtin_names
from shared_attention.sim.motion import min_jerk
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.world import ScenarioError, load_scenario, parse_scenario

BUILTINS = builtin_names()


def test_builtins_present():
    assert {"face_to_face", "occluded_cup", "laptop", "hand_occlusion"} <= set(BUILTINS)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


@pytest.mark.parametrize("name", BUILTINS)
def test_scenario_plays_and_gaze_reaches_targets(name):
    sc = load_scenario(name)
    player = WorldPlayer(sc.knowledge, sc.world)
    person = sc.knowledge.person(sc.world.person)
    assert sc.world.gazes, "a built-in scenario has a gaze plan"
    for t in np.arange(0.0, sc.world.duration_s, 0.05):
        st = player.state(float(t))
        assert np.all(np.isfinite(st.T_world_head))
        assert np.allclose(st.T_world_head[:3, :3] @ st.T_world_head[:3, :3].T, np.eye(3), atol=1e-9)
        if not st.shifting:  # fixating: the head's X axis from the eyes points at the target
            eyes = person.eyes_world(st.T_world_head)
            assert _angle_deg(st.T_world_head[:3, 0], st.p_target - eyes) < 1.5, (name, t)
    for seg in player.segments[1:]:
        lo, hi = sc.world.head_motion.shift_s
        assert lo - 1e-9 <= seg.shift_s <= hi + 1e-9


def test_shift_is_minimum_jerk_smooth():
    sc = load_scenario("face_to_face")
    player = WorldPlayer(sc.knowledge, sc.world)
    seg = player.segments[1]
    dt = 0.001
    ts = np.arange(seg.start_s - 0.05, seg.start_s + seg.shift_s + 0.05, dt)
    x = np.array([player.head_pose(float(t))[0][:3, 0] for t in ts])
    speed_deg_s = np.degrees(np.linalg.norm(np.diff(x, axis=0), axis=1)) / dt
    peak = speed_deg_s.max()
    assert peak > 60.0  # a real saccade-like head shift
    i0 = int(round(0.05 / dt))
    assert speed_deg_s[i0] < 0.05 * peak and speed_deg_s[-i0] < 0.05 * peak  # starts and ends at rest
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and abs(min_jerk(0.5) - 0.5) < 1e-12


def test_jitter_is_small_and_seeded():
    sc = load_scenario("face_to_face")
    a, b = WorldPlayer(sc.knowledge, sc.world), WorldPlayer(sc.knowledge, sc.world)
    ts = np.arange(4.0, 7.0, 0.01)
    xa = np.array([a.head_pose(float(t))[0][:3, 0] for t in ts])
    xb = np.array([b.head_pose(float(t))[0][:3, 0] for t in ts])
    assert np.array_equal(xa, xb)  # deterministic
    spread = max(_angle_deg(x, xa.mean(axis=0)) for x in xa)
    assert 0.05 < spread < 2.0  # it moves, a little
    other = load_scenario("face_to_face")
    from dataclasses import replace

    c = WorldPlayer(other.knowledge, replace(other.world, seed=99))
    xc = np.array([c.head_pose(float(t))[0][:3, 0] for t in ts])
    assert not np.allclose(xa, xc)


def test_hand_and_object_moves():
    sc = load_scenario("hand_occlusion")
    player = WorldPlayer(sc.knowledge, sc.world)
    move = sc.world.hand_moves[0]
    before = player.posture(move.at_s - 0.1).left_hand_m
    after = player.posture(move.at_s + move.duration_s + 0.01).left_hand_m
    assert np.allclose(before, sc.knowledge.person("alice").posture.left_hand_m)
    assert np.allclose(after, move.to_seat_m)
    text = load_scenario("face_to_face").file and open(load_scenario("face_to_face").file).read()
    text = text.replace(
        "    - {at_s: 16.0, look_at: cup, hold_s: 5.0, expect: cup}",
        "    - {at_s: 16.0, look_at: cup, hold_s: 5.0, expect: cup}\n"
        "    - {at_s: 10.0, move: cup, to: [0.9, -0.2, 0.795], yaw_deg: 30, duration_s: 1.0}",
    )
    sc2 = parse_scenario(text, "moved.yaml")
    p2 = WorldPlayer(sc2.knowledge, sc2.world)
    assert np.allclose(p2.object_pose("cup", 9.9)[:3, 3], [0.80, -0.30, 0.795])
    T = p2.object_pose("cup", 11.5)
    assert np.allclose(T[:3, 3], [0.9, -0.2, 0.795]) and np.isclose(np.degrees(np.arctan2(T[1, 0], T[0, 0])), 30.0)
    mid = p2.object_pose("cup", 10.5)[:3, 3]
    assert np.allclose(mid, [0.85, -0.25, 0.795], atol=1e-9)  # min-jerk is half-way at mid-time


def _face_text() -> str:
    return open(load_scenario("face_to_face").file).read()


def _line_of(text: str, needle: str) -> int:
    """The line (1-based) where ``needle`` starts (``needle`` may span lines)."""
    return text[: text.index(needle)].count("\n") + 1 + (1 if needle.startswith("  objects:\n") else 0)


@pytest.mark.parametrize(
    "old,new,key,what,line_has",
    [
        ("look_at: small_box", "look_at: teapot", "world.timeline[1].look_at", "is not an object", "teapot"),
        (
            "hold_s: 5.0, expect: small_box}",
            "hold_s: -1, expect: small_box}",
            "world.timeline[1].hold_s",
            "outside",
            "hold_s: -1",
        ),
        ("expect: small_box}", "expect: spoon}", "world.timeline[1].expect", "is not an object", "spoon"),
        (
            "  robot: {pan_deg: 0.0, tilt_deg: 32.0}",
            "  robot: {pan_deg: 80.0, tilt_deg: 32.0}",
            "world.robot",
            "outside the neck limits",
            "pan_deg: 80",
        ),
        (
            "    cup: {position: [0.80, -0.30, 0.795], yaw_deg: 0}\n",
            "",
            "world.objects",
            "missing the true pose",
            "  objects:\n    toolbox: {position",
        ),
        (
            "  person: alice\n  timeline",
            "  person: bob\n  timeline",
            "world.person",
            "is not one of",
            "person: bob",
        ),
        (
            "{at_s: 9.0, look_at: small_box",
            "{at_s: 1.0, look_at: small_box",
            "world.timeline[1].at_s",
            "must come after",
            "at_s: 1.0",
        ),
        ("  seed: 1", "  seed: 1\n  speed: 3", "world.speed", "unknown key", "speed: 3"),
    ],
)
def test_errors_name_file_line_and_key(tmp_path, old, new, key, what, line_has):
    text = _face_text()
    assert old in text
    bad = text.replace(old, new, 1)
    path = tmp_path / "broken.yaml"
    path.write_text(bad)
    with pytest.raises(ScenarioError) as e:
        load_scenario(path)
    msg = str(e.value)
    assert str(path) in msg and key in msg and what in msg, msg
    assert e.value.line is not None and e.value.line > 1
    assert e.value.line == _line_of(bad, line_has), msg


def test_hand_move_overlap_is_an_error():
    text = open(load_scenario("hand_occlusion").file).read()
    bad = text.replace("{at_s: 9.0, hand: left", "{at_s: 5.5, hand: left")
    with pytest.raises(ScenarioError, match=r"hand left: at_s 5.5 must come after"):
        parse_scenario(bad, "overlap.yaml")


def test_gaze_angles_are_the_fixed_point_of_the_eyes_ray():
    """``gaze_angles`` (on floats) is the fixed-point iteration written with rotation matrices: each
    step aims the ray from where the eyes are at the last step's (yaw, pitch)."""
    from shared_attention.scene.transforms import rot_y, rot_z
    from shared_attention.sim.player import gaze_angles

    person = load_scenario("face_to_face").knowledge.persons[0]
    rng = np.random.default_rng(4)
    centre = np.array([0.3, -0.2, 1.2])
    for _ in range(200):
        target = centre + rng.uniform(0.3, 3.0) * rng.normal(size=3) * [1.0, 1.0, 0.4]
        yaw = pitch = 0.0
        for _ in range(5):
            d = target - (centre + rot_z(yaw) @ rot_y(pitch) @ person.p_head_eyes)
            yaw, pitch = np.arctan2(d[1], d[0]), np.arctan2(-d[2], np.hypot(d[0], d[1]))
        np.testing.assert_allclose(gaze_angles(person, centre, target), [yaw, pitch], atol=1e-12)
