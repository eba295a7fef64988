"""ViMan leaves out tags cut by the image's edge: a lone border tag fitted on the wrong side of IPPE's
ambiguity put three_people's toolbox 12 cm off and turned by 120 deg for one frame as the neck swept
it into view, which gave a person a spurious attention event."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.modules.viman.detect import DetectorOptions, TagDetection
from shared_attention.modules.viman.fuse import BORDER_PX, inside_image, make_view
from shared_attention.modules.viman.pipeline import RoiSettings, StereoPipeline
from shared_attention.modules.viman.tag_pose import rotation_angle_rad
from shared_attention.scene.calibration import Calibration
from shared_attention.sim.camera_render import StereoRenderer
from shared_attention.sim.world import load_scenario


def detection(corners_px, tag_id: int = 2) -> TagDetection:
    c = np.asarray(corners_px, float)
    return TagDetection("tag36h11", tag_id, c, c.mean(axis=0), 0, 50.0)


def calibrations(knowledge) -> dict[str, Calibration]:
    return {
        c: Calibration(c, m.width, m.height, m.K, np.zeros(5), "plumb_bob", m.T_head_camera)
        for c, m in knowledge.robot.cameras.items()
    }


def test_a_corner_at_the_edge_is_not_fitted() -> None:
    sc = load_scenario("three_people")
    cal = calibrations(sc.knowledge)["left"]
    cut = detection([[-0.4, 352.9], [40.1, 348.0], [51.4, 326.1], [6.4, 331.3]], tag_id=2)
    near = detection([[BORDER_PX + 0.1, 352.9], [44.0, 348.0], [55.0, 326.1], [10.0, 331.3]], tag_id=3)
    right_edge = detection([[600.0, 100.0], [cal.width - 1 - 1.0, 100.0], [cal.width - 2.0, 140.0], [600.0, 140.0]], 4)
    assert not inside_image(cut, cal.width, cal.height)
    assert inside_image(near, cal.width, cal.height)
    assert not inside_image(right_edge, cal.width, cal.height)
    view = make_view(cal, [cut, near, right_edge])
    assert list(view.uv) == [("tag36h11", 3)]


@pytest.fixture(scope="module")
def scene():
    sc = load_scenario("three_people")
    return sc, StereoRenderer(sc.knowledge, noise_sigma=2.0, blur_px=0.5, seed=1)


@pytest.mark.parametrize("cameras", [("left",), ("left", "right")])
def test_toolbox_entering_the_view_is_not_flipped(scene, cameras) -> None:
    """The neck on its way from bob to the table (pan -18, tilt 18 deg): the left image holds only
    the toolbox's top tag, one corner on its left edge (the right image none of its tags)."""
    sc, r = scene
    k, w = sc.knowledge, sc.world
    cals = calibrations(k)
    pipe = StereoPipeline(
        k.robot, k.objects, DetectorOptions(sigma=0.8), cameras=cameras, roi=RoiSettings(full_every=1, reuse=False)
    )
    left, right = r.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)
    pipe.process(0, {"left": left, "right": right}, cals, w.pan_rad, w.tilt_rad)  # every tag in view
    pan, tilt = np.radians(-18.0), np.radians(18.0)
    left, right = r.render_stereo(w.T_world_objects, pan, tilt)
    res = pipe.process(2_400_000_000, {"left": left, "right": right}, cals, pan, tilt)
    toolbox = k.object("toolbox").object_id
    top = [d for d in res.detections["left"] if d.tag_id == 2]
    assert top and top[0].corners_px[:, 0].min() < 1.0  # the tag the case is about: cut by the edge
    T = res.T_world_objects.get(toolbox)
    if T is not None:  # not fitted at all is right too: the other tags are out of view
        T_true = w.T_world_objects["toolbox"]
        assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.03
        assert np.degrees(rotation_angle_rad(T[:3, :3], T_true[:3, :3])) < 5.0
    # the track keeps the pose it had
    tr = pipe.tracker.tracks[toolbox].T_world_object
    assert np.linalg.norm(tr[:3, 3] - w.T_world_objects["toolbox"][:3, 3]) < 0.03
