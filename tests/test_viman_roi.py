"""ViMan between full-frame searches: windows around the last pair's tags find what a full search
finds (same tags, same corners), a tag lost to motion costs one full search of that camera."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from shared_attention.modules.viman.pipeline import RoiSettings, StereoPipeline, _merge, search_windows
from shared_attention.scene.calibration import Calibration

ROI = RoiSettings()
WINDOWS = RoiSettings(reuse=False)  # every window searched, every full search whole


def test_windows_grow_merge_and_give_up_past_the_area_limit() -> None:
    tag = np.array([[100.0, 100.0], [120.0, 100.0], [120.0, 120.0], [100.0, 120.0]])
    (box,) = search_windows([tag], 640, 480, 0.0, ROI, 18)
    assert box[0] <= 100 - 10 - 24 and box[2] >= 120 + 10 + 24  # half a tag size and the margin a side
    assert box[0] > 100 - 10 - 24 - ROI.align_px and box[2] <= 120 + 10 + 24 + 2  # no more
    assert box[0] % ROI.align_px == 0 and box[1] % ROI.align_px == 0
    (moved,) = search_windows([tag], 640, 480, 30.0, ROI, 18)  # the neck turned: 30 px more a side
    assert moved[0] <= box[0] - 28 and moved[2] >= box[2] + 30
    near = tag + [30.0, 0.0]
    assert len(search_windows([tag, near], 640, 480, 0.0, ROI, 18)) == 1  # overlapping: joined
    assert len(search_windows([tag, tag + [400.0, 300.0]], 640, 480, 0.0, ROI, 18)) == 2
    big = np.array([[220.0, 140.0], [420.0, 140.0], [420.0, 340.0], [220.0, 340.0]])
    assert search_windows([big], 640, 480, 0.0, ROI, 18) is None  # most of the image: search it whole
    (edge,) = search_windows([np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])], 640, 480, 0.0, ROI, 40)
    assert edge[0] == 0 and edge[1] == 0 and edge[2] - edge[0] >= 40 and edge[3] - edge[1] >= 40
    assert _merge([(0, 0, 10, 10), (5, 5, 20, 20), (19, 19, 30, 30)]) == [(0, 0, 30, 30)]


@pytest.fixture(scope="module")
def frames():
    """Six stereo pairs of face_to_face's first second, the neck still (the simulator's renderer)."""
    from shared_attention.sim.core import SimCore
    from shared_attention.sim.world import load_scenario

    sc = load_scenario("face_to_face")
    core = SimCore(sc, 0, seed=0)
    core.start(0)
    out = []
    for k in range(6):
        msg = core.camera(int(0.5e9) + k * 66_666_667)
        out.append(
            {
                img.camera: np.frombuffer(img.data, np.uint8).reshape(img.height, img.width, 3)
                for img in (msg.left, msg.right)
            }
        )
    cals = {
        c: Calibration(c, m.width, m.height, m.K, np.zeros(5), "plumb_bob", m.T_head_camera)
        for c, m in sc.knowledge.robot.cameras.items()
    }
    return sc.knowledge, out, cals


def test_windows_find_what_the_full_search_finds(frames) -> None:
    knowledge, pairs, cals = frames
    full = StereoPipeline(knowledge.robot, knowledge.objects, roi=RoiSettings(full_every=1))
    roi = StereoPipeline(knowledge.robot, knowledge.objects, roi=WINDOWS)
    for k, images in enumerate(pairs):
        a = full.process(k * 66_666_667, images, cals, 0.0, 0.0)
        b = roi.process(k * 66_666_667, images, cals, 0.0, 0.0)
        for c in ("left", "right"):
            assert [d.tag_id for d in a.detections[c]] == [d.tag_id for d in b.detections[c]], (k, c)
            assert a.detections[c], "the scene shows tags"
            assert b.gray[c].shape == images[c].shape[:2] and b.gray[c].dtype == np.uint8  # what was searched
            for da, db in zip(a.detections[c], b.detections[c], strict=True):
                assert np.abs(da.corners_px - db.corners_px).max() < 0.05, (k, c, da.tag_id)
        assert sorted(a.T_world_objects) == sorted(b.T_world_objects)
        for oid, T in a.T_world_objects.items():
            assert np.linalg.norm(T[:3, 3] - b.T_world_objects[oid][:3, 3]) < 1e-3
    # six pairs: both cameras searched whole at the 1st; each sees every tag of the catalogue
    # then (nothing left to find): windows at the others
    assert roi.searches == {"full": 2, "windows": 10, "lost": 0, "kept": 0, "changed": 0, "coarse": 0}


def test_a_camera_that_sees_every_tag_is_searched_whole_only_every_refresh_every_pairs(frames) -> None:
    knowledge, pairs, cals = frames
    p = StereoPipeline(knowledge.robot, knowledge.objects, roi=WINDOWS)
    assert p.roi.refresh_every == 30
    for k in range(31):
        p.process(k * 66_666_667, pairs[k % len(pairs)], cals, 0.0, 0.0)
    # the first pair, then the right camera at the 28th (the cameras in turn), the left at the 31st
    assert p.searches == {"full": 4, "windows": 58, "lost": 0, "kept": 0, "changed": 0, "coarse": 0}
    cup = knowledge.objects[-1]
    ghost = replace(cup, object_id=99, name="ghost", tags=(replace(cup.tags[0], tag_id=9),))  # in no image
    q = StereoPipeline(knowledge.robot, [*knowledge.objects, ghost], roi=WINDOWS)
    for k in range(6):  # a tag of the catalogue is still to find: the cameras in turn, every sixth pair,
        q.process(k * 66_666_667, pairs[k], cals, 0.0, 0.0)  # decimated besides the tracked windows
    assert q.searches == {"full": 2, "windows": 10, "lost": 0, "kept": 0, "changed": 0, "coarse": 1}


def test_a_tag_lost_to_a_jump_costs_one_full_search_of_that_camera(frames) -> None:
    knowledge, pairs, cals = frames
    roi = StereoPipeline(knowledge.robot, knowledge.objects)
    roi.process(0, pairs[0], cals, 0.0, 0.0)  # full: tags known
    jumped = dict(pairs[1])
    jumped["left"] = np.ascontiguousarray(np.roll(pairs[1]["left"], 150, axis=1))  # the left image moved 150 px
    res = roi.process(66_666_667, jumped, cals, 0.0, 0.0)
    assert roi.searches["lost"] == 1
    ref = StereoPipeline(knowledge.robot, knowledge.objects, roi=RoiSettings(full_every=1)).detect(jumped)
    assert [d.tag_id for d in res.detections["left"]] == [d.tag_id for d in ref["left"]]


def test_the_cameras_are_searched_whole_in_turn_each_every_full_every_pairs() -> None:
    """Both cameras whole at the first pair, then one of them every third pair: the right at the
    4th and 10th, the left at the 7th (each every sixth); windows at the others."""
    from shared_attention.scene.scenario import load_knowledge

    knowledge = load_knowledge("face_to_face")
    cals = {
        c: Calibration(c, m.width, m.height, m.K, np.zeros(5), "plumb_bob", m.T_head_camera)
        for c, m in knowledge.robot.cameras.items()
    }
    blank = {c: np.full((cal.height, cal.width), 128, np.uint8) for c, cal in cals.items()}
    p = StereoPipeline(knowledge.robot, knowledge.objects, roi=WINDOWS)
    whole: list[tuple[int, str]] = []
    search = p._search

    def recorded(camera: str, image: np.ndarray, windows):
        if windows is None:
            whole.append((k, camera))
        return search(camera, image, windows)

    p._search = recorded
    for k in range(12):
        p.process(k * 66_666_667, blank, cals, 0.0, 0.0)
    assert sorted(whole) == [(0, "left"), (0, "right"), (3, "right"), (6, "left"), (9, "right")]
    # after the first pair, those whole searches are decimated ones (besides the windows: none here)
    assert p.searches == {"full": 2, "windows": 22, "lost": 0, "kept": 0, "changed": 0, "coarse": 3}


def _counting(p: StereoPipeline) -> dict[str, int]:
    """The pipeline's detector calls per camera, counted from now."""
    calls = dict.fromkeys(p.cameras, 0)
    for c, det in p.detectors.items():

        def counted(image, _c=c, _detect=det.detect):
            calls[_c] += 1
            return _detect(image)

        det.detect = counted
    return calls


def test_a_still_scene_keeps_its_tags_and_fits_without_detector_calls(frames) -> None:
    knowledge, pairs, cals = frames
    full = StereoPipeline(knowledge.robot, knowledge.objects, roi=RoiSettings(full_every=1))
    p = StereoPipeline(knowledge.robot, knowledge.objects)
    calls = _counting(p)
    for k in range(12):  # fresh sensor noise each pair, nothing moves
        images = pairs[k % len(pairs)]
        a = full.process(k * 66_666_667, images, cals, 0.0, 0.0)
        b = p.process(k * 66_666_667, images, cals, 0.0, 0.0)
        for c in ("left", "right"):
            assert [d.tag_id for d in a.detections[c]] == [d.tag_id for d in b.detections[c]], (k, c)
            for da, db in zip(a.detections[c], b.detections[c], strict=True):
                assert np.abs(da.corners_px - db.corners_px).max() < 0.3, (k, c, da.tag_id)  # another pair's noise
        for oid, T in a.T_world_objects.items():
            assert np.linalg.norm(T[:3, 3] - b.T_world_objects[oid][:3, 3]) < 2e-3
    # the first pair whole in both cameras (each sees every tag: the next whole search in 2 s), then
    # nothing changed: the three windows of each camera kept, no detector call
    assert calls == {"left": 1, "right": 1}
    assert p.searches == {"full": 2, "windows": 22, "lost": 0, "kept": 66, "changed": 0, "coarse": 0}
    p.process(12 * 66_666_667, pairs[0], cals, 0.01, 0.0)  # the neck turned 0.6 deg: every window searched
    assert calls == {"left": 4, "right": 4} and p.searches["kept"] == 66


def test_a_window_that_changed_is_searched_again(frames) -> None:
    knowledge, pairs, cals = frames
    p = StereoPipeline(knowledge.robot, knowledge.objects)
    for k in range(3):
        p.process(k * 66_666_667, pairs[k], cals, 0.0, 0.0)
    calls = _counting(p)
    before = p.process(3 * 66_666_667, pairs[3], cals, 0.0, 0.0).detections["left"]
    assert calls == {"left": 0, "right": 0}
    moved = dict(pairs[4])
    tag = before[0].corners_px
    x0, y0 = (int(v) - 20 for v in tag.min(axis=0))
    x1, y1 = (int(v) + 20 for v in tag.max(axis=0))
    left = pairs[4]["left"].copy()
    left[y0:y1, x0 + 2 : x1] = pairs[4]["left"][y0:y1, x0 : x1 - 2]  # that tag moved 2 px right
    moved["left"] = left
    after = p.process(4 * 66_666_667, moved, cals, 0.0, 0.0).detections["left"]
    assert calls["left"] >= 1 and calls["right"] == 0
    d = after[[t.tag_id for t in after].index(before[0].tag_id)].corners_px - tag
    assert np.allclose(d[:, 0], 2.0, atol=0.3) and np.allclose(d[:, 1], 0.0, atol=0.3)


def test_a_tag_that_appears_is_found_by_a_search_of_the_changed_blocks(frames) -> None:
    knowledge, pairs, cals = frames
    ref = StereoPipeline(knowledge.robot, knowledge.objects, roi=RoiSettings(full_every=1)).detect(pairs[0])
    last = ref["left"][-1]  # covered by grey at first, uncovered later
    lo, hi = last.corners_px.min(axis=0).astype(int) - 3, last.corners_px.max(axis=0).astype(int) + 4

    def covered(images: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        left = images["left"].copy()
        left[lo[1] : hi[1], lo[0] : hi[0]] = 128
        return {**images, "left": left}

    p = StereoPipeline(knowledge.robot, knowledge.objects, roi=replace(ROI, refresh_every=1000))
    for k in range(4):
        res = p.process(k * 66_666_667, covered(pairs[k % 6]), cals, 0.0, 0.0)
        assert last.tag_id not in {d.tag_id for d in res.detections["left"]}
    full_before = p.searches["full"]
    for k in range(4, 4 + p.roi.full_every):  # uncovered: found by the next full search of the left camera
        res = p.process(k * 66_666_667, pairs[k % 6], cals, 0.0, 0.0)
        if last.tag_id in {d.tag_id for d in res.detections["left"]}:
            break
    else:
        raise AssertionError("the uncovered tag was not found")
    assert p.searches["changed"] >= 1 and p.searches["full"] == full_before  # not by a whole search


def test_a_tag_that_appears_with_the_neck_moving_is_found_by_the_decimated_search_at_full_resolution(
    frames,
) -> None:
    """The decimated whole-image search finds the tag outside the tracked windows; its corners come
    from a window searched at full resolution: the full search's own."""
    knowledge, pairs, cals = frames
    ref = StereoPipeline(knowledge.robot, knowledge.objects, roi=RoiSettings(full_every=1)).detect(pairs[0])
    last = ref["left"][-1]
    lo, hi = last.corners_px.min(axis=0).astype(int) - 3, last.corners_px.max(axis=0).astype(int) + 4
    left = pairs[0]["left"].copy()
    left[lo[1] : hi[1], lo[0] : hi[0]] = 128
    p = StereoPipeline(knowledge.robot, knowledge.objects, roi=replace(WINDOWS, refresh_every=1000))
    p.process(0, {**pairs[0], "left": left}, cals, 0.0, 0.0)  # whole, at full resolution: the tag hidden
    for k in range(1, 1 + p.roi.full_every):
        res = p.process(k * 66_666_667, pairs[0], cals, 0.0, 0.0)
        found = {d.tag_id: d for d in res.detections["left"]}
        if last.tag_id in found:
            break
    else:
        raise AssertionError("the uncovered tag was not found")
    assert p.searches["coarse"] == 1 and p.searches["full"] == 2  # the first pair's two only
    assert np.abs(found[last.tag_id].corners_px - last.corners_px).max() < 0.05
    for d in ref["left"]:
        assert np.abs(found[d.tag_id].corners_px - d.corners_px).max() < 0.05, d.tag_id


def test_a_window_follows_the_image_motion_of_the_neck(frames) -> None:
    """Corners moved by the cameras' rotation from one neck pose to another land where the camera
    sees the point: within 0.05 px for a point 200 m away (0.16 px at 20 m: the camera also shifts),
    within a quarter of the move at 0.5 m."""
    knowledge, _, cals = frames
    p = StereoPipeline(knowledge.robot, knowledge.objects)
    robot = knowledge.robot
    q0, q1 = np.array([0.10, 0.30]), np.array([0.16, 0.27])
    for c, cal in cals.items():
        for depth_m, tol_px in ((200.0, 0.05), (0.5, 0.25 * float(cal.K[0, 0]) * float(np.abs(q1 - q0).sum()))):
            rays = np.array([[-0.2, -0.1, 1.0], [0.1, 0.05, 1.0], [0.3, 0.2, 1.0], [0.0, 0.0, 1.0]])
            p_cam0 = rays * depth_m

            def pixels(T_world_cam, p_world, K=cal.K):
                p = (np.linalg.inv(T_world_cam) @ np.c_[p_world, np.ones(len(p_world))].T).T[:, :3]
                return (p[:, :2] / p[:, 2:3]) @ K[:2, :2].T + K[:2, 2]

            T0, T1 = (robot.T_world_head(*q) @ cal.T_head_camera for q in (q0, q1))
            p_world = (T0 @ np.c_[p_cam0, np.ones(4)].T).T[:, :3]
            (moved,) = p._predicted([pixels(T0, p_world)], cal, q0, q1)
            assert np.abs(moved - pixels(T1, p_world)).max() < tol_px, (c, depth_m)
            assert np.abs(pixels(T0, p_world) - pixels(T1, p_world)).max() > 10.0  # the image did move


def test_a_tag_the_neck_takes_out_of_the_image_is_not_lost(frames) -> None:
    """Tags gone with the neck still cost a whole search (lost); tags the neck's turn moves out of
    the image do not."""
    knowledge, pairs, cals = frames
    blank = {c: np.full_like(img, 128) for c, img in pairs[0].items()}
    for pan_rad, lost in ((0.0, 2), (1.2, 0)):  # 1.2 rad: every tag out of both images
        p = StereoPipeline(knowledge.robot, knowledge.objects, roi=WINDOWS)
        p.process(0, pairs[0], cals, 0.0, 0.0)
        p.process(66_666_667, blank, cals, pan_rad, 0.0)
        assert p.searches["lost"] == lost and p.searches["full"] == 2 + lost, pan_rad


def test_an_object_detected_again_within_a_quarter_pixel_keeps_its_fit(frames) -> None:
    knowledge, pairs, cals = frames
    p = StereoPipeline(knowledge.robot, knowledge.objects)
    res = p.process(0, pairs[0], cals, 0.0, 0.0)
    T_head_world = np.linalg.inv(res.T_world_head)
    first = {e.object_id: e for e in res.estimates}

    def fitted(shift_px: float) -> dict:
        dets = {c: [_shifted_by(d, shift_px) for d in res.detections[c]] for c in p.cameras}
        return {e.object_id: e for e in p._fit(dets, cals, T_head_world)[0]}

    again = fitted(0.1)
    assert all(again[oid] is e for oid, e in first.items())  # the same fits, not refitted
    moved = fitted(1.0)
    assert all(moved[oid] is not e for oid, e in first.items())
    for oid, e in first.items():  # refitted: the object moved with its corners
        assert np.linalg.norm(moved[oid].T_head_object[:3, 3] - e.T_head_object[:3, 3]) > 1e-4


def _shifted_by(d, dx_px: float):
    return replace(d, corners_px=d.corners_px + np.array([dx_px, 0.0]), center_px=d.center_px + np.array([dx_px, 0.0]))
