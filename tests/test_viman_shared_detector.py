"""A camera's window detector and its decimated search share one C detector (its family's decode
table is ~36 MB), each detecting with its own options."""

from __future__ import annotations

import numpy as np
from shared_attention.modules.viman.detect import DetectorOptions, TagDetector
from shared_attention.modules.viman.pipeline import RoiSettings


def test_two_option_sets_of_one_slot_share_the_c_detector_and_keep_their_options():
    windows = TagDetector(DetectorOptions(), slot="test/shared")
    coarse = TagDetector(DetectorOptions(decimate=2.0), slot="test/shared")
    assert windows._det is coarse._det
    c = windows._det.tag_detector_ptr.contents
    blank = np.zeros((120, 160), np.uint8)
    windows.detect(blank)
    assert c.quad_decimate == 1.0
    coarse.detect(blank)
    assert c.quad_decimate == 2.0
    windows.detect(blank)
    assert c.quad_decimate == 1.0 and windows.options.decimate == 1.0


def test_the_pipelines_decimated_searches_use_the_cameras_detectors():
    from shared_attention.modules.viman.pipeline import StereoPipeline
    from shared_attention.scene.scenario import load_knowledge

    k = load_knowledge("face_to_face")
    p = StereoPipeline(k.robot, k.objects, roi=RoiSettings(coarse_decimate=2.0))
    assert p.coarse and all(p.coarse[cam]._det is p.detectors[cam]._det for cam in p.cameras)
