"""Tag bitmaps (sim/tag_texture.py) against AprilTag 3 (pupil-apriltags): ids, corner order, frame."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.modules.viman.detect import SafeDetector as Detector
from shared_attention.modules.viman.detect import shared_detector
from shared_attention.scene.objects import tag_corners_tag
from shared_attention.sim.tag_texture import FAMILIES, family, quad_size_m, tag_bitmap, tag_texture_rgb

CELL_PX = 12
ORIGIN_PX = 40


@pytest.fixture(scope="module")
def detectors() -> dict[str, Detector]:
    return {f: shared_detector(f, "test_sim_camera_tags", decimate=1.0) for f in FAMILIES}


def _place(bitmap: np.ndarray) -> np.ndarray:
    img = np.full((bitmap.shape[0] + 2 * ORIGIN_PX,) * 2, 160, dtype=np.uint8)
    img[ORIGIN_PX : ORIGIN_PX + bitmap.shape[0], ORIGIN_PX : ORIGIN_PX + bitmap.shape[1]] = bitmap
    return img


@pytest.mark.parametrize("fam", sorted(FAMILIES))
def test_bitmap_decodes_to_its_id_in_apriltag_3_corner_order(fam: str, detectors: dict[str, Detector]) -> None:
    f = family(fam)
    ids = sorted({0, 1, 2, 3, 4, f.n_codes // 2, f.n_codes - 1})
    for tag_id in ids:
        bitmap = tag_bitmap(fam, tag_id, CELL_PX)
        assert bitmap.shape == (f.total_cells * CELL_PX,) * 2
        found = detectors[fam].detect(_place(bitmap))
        assert [d.tag_id for d in found] == [tag_id], (fam, tag_id)
        # The tag seen face on, unrotated: the tag frame's x is the image's u, y is v, and the black
        # square spans CELL_PX * black_cells pixels. Model corners -> pixels (OpenCV convention,
        # pixel centres at integers, so the black square's edge lies half a pixel before its first
        # pixel); AprilTag 3 puts pixel centres at +0.5 (AprilRobotics/apriltag#121).
        side_px = f.black_cells * CELL_PX
        centre_px = ORIGIN_PX + CELL_PX - 0.5 + side_px / 2.0
        model = tag_corners_tag(1.0)[:, :2] * side_px + centre_px
        err = found[0].corners - 0.5 - model
        assert np.abs(err).max() < 0.5, (fam, tag_id, found[0].corners.tolist(), model.tolist())


def test_bitmap_rotated_is_not_the_same_code_orientation(detectors: dict[str, Detector]) -> None:
    # OpenCV's own bitmap (turned by 180 deg) decodes to the same id but with its corners turned:
    # the rotation back is what puts corner 0 at the tag's bottom-left.
    bitmap = np.rot90(tag_bitmap("tag36h11", 7, CELL_PX), 2)
    d = detectors["tag36h11"].detect(_place(bitmap))[0]
    assert d.tag_id == 7
    centre = d.center
    assert d.corners[0, 0] > centre[0] and d.corners[0, 1] < centre[1]  # corner 0 is now top-right


def test_white_border_and_quad_size() -> None:
    b = tag_bitmap("tag36h11", 0, 1)
    assert b.shape == (10, 10)
    assert np.all(b[0] == 255) and np.all(b[:, -1] == 255)  # white border
    assert np.all(b[1, 1:-1] == 0) and np.all(b[1:-1, 1] == 0)  # black border inside it
    assert quad_size_m("tag36h11", 0.08) == pytest.approx(0.10)
    assert quad_size_m("tag25h9", 0.07) == pytest.approx(0.09)
    assert quad_size_m("tag16h5", 0.06) == pytest.approx(0.08)
    t = tag_texture_rgb("tag25h9", 3, 256)
    assert t.shape[0] >= 256 and t.shape[0] % 9 == 0 and t.shape[2] == 3


def test_bad_family_and_id_are_refused_clearly() -> None:
    with pytest.raises(ValueError, match="tagStandard41h12.*supported"):
        tag_bitmap("tagStandard41h12", 0)
    with pytest.raises(ValueError, match="outside tag16h5's 0..29"):
        tag_bitmap("tag16h5", 30)
    with pytest.raises(ValueError, match="cell_px"):
        tag_bitmap("tag36h11", 0, 0)
