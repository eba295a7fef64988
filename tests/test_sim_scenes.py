"""Tags in the robot's view, random scenes, marker synthesis and the simulator's codels."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.interfaces.codec import decode, encode
from shared_attention.interfaces.messages import GroundTruth, JointCommand, MarkerFrame
from shared_attention.scene.scenario import builtin_names
from shared_attention.sim.core import SimCore
from shared_attention.sim.expect import expected_at, statements
from shared_attention.sim.markers import MarkerSynth
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.random_scene import random_scenario
from shared_attention.sim.tag_check import tag_views
from shared_attention.sim.truth import SceneMeshes, TruthOracle, truth_timeline
from shared_attention.sim.world import load_scenario, parse_scenario


@pytest.mark.parametrize("name", builtin_names())
def test_every_tag_is_seen_by_both_cameras_at_the_initial_neck(name):
    sc = load_scenario(name)
    views = tag_views(
        SceneMeshes(sc.knowledge),
        WorldPlayer(sc.knowledge, sc.world).state(0.0),
        sc.world.pan_rad,
        sc.world.tilt_rad,
    )
    assert len(views) == 2 * sum(len(o.tags) for o in sc.knowledge.objects)
    bad = [v for v in views if not v.seen]
    assert not bad, bad
    assert min(v.side_px for v in views) > 15.0


def test_a_tag_turned_away_or_out_of_view_is_not_seen():
    sc = load_scenario("face_to_face")
    st = WorldPlayer(sc.knowledge, sc.world).state(0.0)
    views = {(v.object_name, v.camera): v for v in tag_views(SceneMeshes(sc.knowledge), st, 0.7, -0.4)}
    assert not all(v.in_image for v in views.values())
    from dataclasses import replace

    from shared_attention.scene.transforms import make_T, rot_z

    turned = dict(st.T_world_objects)
    turned["small_box"] = make_T(rot_z(np.pi), st.T_world_objects["small_box"][:3, 3])
    v = [
        x
        for x in tag_views(SceneMeshes(sc.knowledge), replace(st, T_world_objects=turned), 0.0, 0.56)
        if x.object_name == "small_box"
    ]
    assert v and not any(x.facing for x in v)


@pytest.mark.parametrize("seed,n", [(1, 3), (7, 6), (3, 10)])
def test_random_scene_loads_and_its_truth_follows_the_rule(seed, n):
    text = random_scenario(seed, n)
    assert text == random_scenario(seed, n)  # deterministic
    sc = parse_scenario(text, "random.yaml")
    assert len(sc.knowledge.objects) == n and sc.world.gazes
    player = WorldPlayer(sc.knowledge, sc.world)
    assert all(
        v.seen for v in tag_views(SceneMeshes(sc.knowledge), player.state(0.0), sc.world.pan_rad, sc.world.tilt_rad)
    )
    stmts = statements(player, sc.world.truth.dwell_s)
    assert stmts
    ticks = truth_timeline(TruthOracle(sc.knowledge), player)
    for k in ticks:
        want = expected_at(stmts, sc.world.person, k.t_s)
        assert want is None or k.attended == want


def test_random_scenes_include_occlusions():
    hidden = 0
    for seed in range(4):  # one of the first four seeds' scenes at least
        sc = parse_scenario(random_scenario(seed, 8))
        hidden += sum(1 for g in sc.world.gazes if g.expect not in (None, g.target))
        if hidden:
            break
    assert hidden >= 1


def test_markers_noise_dropout_shuffle_and_occlusion():
    sc = load_scenario("face_to_face")
    person = sc.knowledge.person("alice")
    T = person.T_world_head_nominal()
    exact = person.markers_world(T)
    s = MarkerSynth(person, noise_mm=1.0, dropout=0.0, seed=1)
    errs, orders = [], set()
    for _ in range(300):
        f = s.frame(T)
        d = np.linalg.norm(f.unlabelled_m[:, None, :] - exact[None, :, :], axis=2)
        errs.append(f.unlabelled_m - exact[d.argmin(axis=1)])
        orders.add(tuple(d.argmin(axis=1)))
    assert 0.8e-3 < np.std(np.concatenate(errs)) < 1.2e-3
    assert len(orders) > 50  # shuffled
    drop = MarkerSynth(person, noise_mm=0.0, dropout=0.3, seed=2)
    counts = [len(drop.frame(T).unlabelled_m) for _ in range(400)]
    assert abs(1.0 - np.mean(counts) / len(exact) - 0.3) < 0.05
    assert len(drop.frame(T, occluded=True).unlabelled_m) == 0
    with pytest.raises(ValueError):
        MarkerSynth(person, dropout=1.5)


def test_core_messages_encode_and_follow_the_world():
    sc = load_scenario("occluded_cup")
    core = SimCore(sc, start_ns=0, seed=3, marker_noise_mm=0.0)
    msg, packet = core.mocap(int(3e9))
    assert decode(encode(msg), MarkerFrame).positions_m == msg.positions_m and len(msg.positions_m) == 5
    assert packet[:2] == (7).to_bytes(2, "little")
    cup = next(g for g in sc.world.gazes if g.target == "cup")
    for k in range(int((cup.at_s + 2.0) * 10) + 1):  # the truth's clock: 10 Hz ticks up to then
        gt, tick, _ = core.truth(k * 100_000_000)
    gt = decode(encode(gt), GroundTruth)
    assert gt.attended == "toolbox" == gt.instant and gt.looking_at == "cup" and gt.phase == cup.index
    assert gt.expect == "toolbox" and gt.t_s == pytest.approx(cup.at_s + 2.0)
    assert {w.name: w.watch for w in gt.watch}["cup"] == 0.0
    core.occlude_markers(int(3e9), 1.0)
    assert core.mocap(int(3.5e9))[0].positions_m == [] and len(core.mocap(int(4.1e9))[0].positions_m) == 5
    # the neck follows commands within its limits, stamped joint states
    core.command(JointCommand(names=["pan", "tilt"], position_rad=[0.3, 0.2], velocity_rad_s=[0.0, 0.0]))
    for i in range(200):
        js = core.neck_step(int(5e9) + i * 10_000_000)
    assert np.allclose(js.position_rad, [0.3, 0.2], atol=1e-3)
    assert "unknown joints" in core.command(JointCommand(names=["x"], position_rad=[0.0], velocity_rad_s=[]))
    info = core.describe(int(1e9))
    assert info["name"] == "occluded_cup" and info["duration_s"] == sc.world.duration_s


def test_core_camera_renders_with_the_neck_at_the_image_time():
    sc = load_scenario("face_to_face")
    core = SimCore(sc, start_ns=0, image_noise=0.0, image_blur=0.0)
    for i in range(10):
        core.neck_step(i * 10_000_000)
    msg = core.camera(45_000_000)
    cam = sc.knowledge.robot.cameras["left"]
    assert (msg.left.width, msg.left.height, msg.left.encoding) == (cam.width, cam.height, "rgb8")
    assert len(msg.left.data) == cam.width * cam.height * 3 and msg.stamp_ns == 45_000_000
    assert np.allclose(np.array(msg.left_info.K).reshape(3, 3), cam.K)
    img = np.frombuffer(msg.left.data, np.uint8).reshape(cam.height, cam.width, 3)
    assert img.std() > 10.0  # a scene, not a blank image
    core.pause_camera(50_000_000, 1.0)
    assert core.camera(60_000_000) is None
