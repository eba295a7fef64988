"""ViMan on real photos (the shared data folder's apriltag set): ids, corners, and pose from the turntable set."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from shared_attention.modules.viman import cli
from shared_attention.modules.viman.detect import DetectorOptions, TagDetector
from shared_attention.modules.viman.sources import read_image
from shared_attention.modules.viman.tag_pose import mono_tag_pose, normalize
from shared_attention.scene.calibration import Calibration, save_calibration

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "apriltag"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"real test data absent ({DATA})")
PUPIL = DATA / "pupil_apriltags"
CPM = DATA / "cpm_lab"

MULTIPLE = {
    1: {22, 24, 58, 85, 144, 198},
    2: {22, 24, 85, 144, 198},
    3: {22, 24, 58, 85, 144, 198},
    4: {22, 24, 58, 85, 144, 198},
    5: {22, 24, 85, 198},
    6: {22, 24, 58, 85, 144, 198},
    7: {22, 24, 58, 85, 144, 198},
    8: {85, 144, 198},
    9: {22, 24, 58, 85, 144},
    10: {24, 58, 85, 198},
}


@pytest.fixture(scope="module")
def det36() -> TagDetector:
    return TagDetector(DetectorOptions("tag36h11"), slot="test-photos")


def ids(det: TagDetector, path: Path) -> set[int]:
    return {d.tag_id for d in det.detect(read_image(path))}


def test_sample_image_ids(det36: TagDetector) -> None:
    assert ids(det36, PUPIL / "test_image.png") == {60, 82, 318, 328, 387}


@pytest.mark.parametrize("n", sorted(MULTIPLE))
def test_multiple_ids(det36: TagDetector, n: int) -> None:
    assert ids(det36, PUPIL / f"test_image_multiple_{n:02d}.png") == MULTIPLE[n]


def test_cpm_lab_tag25h9_ids() -> None:
    det = TagDetector(DetectorOptions("tag25h9"), slot="test-photos")
    assert ids(det, CPM / "test_img_tag25h9_ids_0_4.jpg") == {0, 4}


def test_cpm_lab_centre_and_corner(det36: TagDetector) -> None:
    dets = det36.detect(read_image(CPM / "test_img_tag36h11_id_0.jpg"))
    assert [d.tag_id for d in dets] == [0]
    assert np.abs(dets[0].center_px - [357, 257]).max() <= 1.0  # +-1 px in u and v
    assert np.abs(dets[0].corners_px[2] - [380, 271]).max() <= 1.0


def rotation_files() -> list[tuple[int, Path]]:
    out = []
    for f in PUPIL.glob("test_image_rotation_*.png"):
        out.append((int(re.search(r"_(-?\d+)\.png$", f.name).group(1)), f))
    return sorted(out)


@pytest.mark.parametrize("angle_deg", list(range(-70, 71, 10)))
def test_turntable_yaw(det36: TagDetector, angle_deg: int) -> None:
    info = yaml.safe_load((PUPIL / "test_info.yaml").read_text())["rotation_test"]
    cal = Calibration("turntable", info["width"], info["height"], np.array(info["K"], float).reshape(3, 3))
    dets = det36.detect(read_image(PUPIL / f"test_image_rotation_{angle_deg}.png"))
    assert [d.tag_id for d in dets] == [76]
    m = mono_tag_pose(normalize(dets[0].corners_px, cal), info["tag_size"], float(cal.K[0, 0]))
    z = m.T_cam_tag[:3, 2]  # the tag's normal (into the tag) in the camera frame
    yaw_deg = np.degrees(np.arctan2(z[0], z[2]))  # rotation about the camera's y axis
    assert abs(yaw_deg - (-angle_deg)) <= 6.0
    assert 0.18 < np.linalg.norm(m.T_cam_tag[:3, 3]) < 0.24  # measured distance about 0.21 m


def test_cli_json_with_pose(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    info = yaml.safe_load((PUPIL / "test_info.yaml").read_text())["sample_test"]
    calib = tmp_path / "cam.yaml"
    save_calibration(Calibration("cam", 640, 480, np.array(info["K"], float).reshape(3, 3)), calib)
    bad = tmp_path / "truncated.png"
    bad.write_bytes((PUPIL / "test_image.png").read_bytes()[:200])
    rc = cli.main(
        [
            "detect",
            str(PUPIL / "test_image.png"),
            str(bad),
            "--camera",
            str(calib),
            "--tag-size",
            "0.065",
            "--json",
            "-",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert rc == 1  # one image failed
    assert out[0]["image"].endswith("test_image.png")
    assert {d["id"] for d in out[0]["detections"]} == {60, 82, 318, 328, 387}
    for d in out[0]["detections"]:
        assert len(d["corners"]) == 4 and len(d["center"]) == 2
        assert 0.1 < d["pose"]["distance_m"] < 3.0 and d["pose"]["error_px"] < 2.0
    assert "error" in out[1] and "truncated.png" in out[1]["error"]


def test_cli_text_and_options(capsys: pytest.CaptureFixture[str]) -> None:
    rc = cli.main(
        [
            "detect",
            str(CPM / "test_img_tag25h9_ids_0_4.jpg"),
            "--family",
            "tag25h9",
            "--sigma",
            "0.8",
            "--refine-edges",
            "0",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert "id    0" in out and "id    4" in out
    assert cli.main(["detect", "x.png", "--camera", "c.yaml"]) == 2  # --tag-size missing
