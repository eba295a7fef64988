"""``shared-attention faces detect`` in process: a photograph's face with its pose, a calibration adds
the position, a video file gives one result per frame, a missing file and a bad option are one
line on stderr with exit 1 and 2."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from shared_attention.modules.face_tracker import cli

skimage = pytest.importorskip("skimage")
ASTRONAUT = Path(skimage.__file__).parent / "data" / "astronaut.png"

CALIB = """image_width: 512
image_height: 512
camera_name: photo
camera_matrix: {rows: 3, cols: 3, data: [443.4, 0, 255.5, 0, 443.4, 255.5, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
"""


def test_photo_json(capsys) -> None:
    assert cli.main(["detect", str(ASTRONAUT), "--json", "-"]) == 0
    (r,) = json.loads(capsys.readouterr().out)
    (f,) = r["faces"]
    assert f["landmarks"] == 468 and f["stale_reason"] == ""
    assert abs(f["yaw_deg"]) < 5 and abs(f["roll_deg"]) < 5
    x0, y0, x1, y1 = f["box_px"]
    assert 150 < x0 < x1 < 300 and 50 < y0 < y1 < 200
    assert "T_camera_head" not in f  # no calibration, no distance


def test_calibration_adds_the_position(tmp_path, capsys) -> None:
    cal = tmp_path / "cal.yaml"
    cal.write_text(CALIB)
    assert cli.main(["detect", str(ASTRONAUT), "--camera", str(cal)]) == 0
    out = capsys.readouterr().out
    assert "1 face(s)" in out and "p_cam (" in out and "468 landmarks" in out
    assert cli.main(["detect", str(ASTRONAUT), "--camera", str(cal), "--json", "-"]) == 0
    (f,) = json.loads(capsys.readouterr().out)[0]["faces"]
    x, y, z = f["T_camera_head"]["position_m"]
    assert 0.4 < z < 1.5 and y < 0  # a head a little above the image centre, within arm's length


def test_video_frames(tmp_path, capsys) -> None:
    img = cv2.imread(str(ASTRONAUT))
    path = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (512, 512))
    assert w.isOpened()
    for _ in range(3):
        w.write(img)
    w.release()
    assert cli.main(["detect", str(path), "--json", "-", "--max-frames", "2"]) == 0
    results = json.loads(capsys.readouterr().out)
    assert [r["frame"] for r in results] == [0, 1]
    assert all(len(r["faces"]) == 1 for r in results)


def test_errors(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    assert cli.main(["detect", str(tmp_path / "missing.png"), str(bad), str(ASTRONAUT)]) == 1
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 2 and "missing.png: no such file" in err[0] and "bad.png: not a readable image" in err[1]
    assert "astronaut.png: 1 face(s)" in captured.out
    assert cli.main(["detect", str(ASTRONAUT), "--eye-span", "0.5"]) == 2
    assert "eye span" in capsys.readouterr().err
    cal = tmp_path / "cal.yaml"
    cal.write_text(CALIB.replace("443.4, 0, 255.5", "-1, 0, 255.5"))
    assert cli.main(["detect", str(ASTRONAUT), "--camera", str(cal)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    cal.write_text(CALIB.replace("512", "640", 1))
    assert cli.main(["detect", str(ASTRONAUT), "--camera", str(cal)]) == 1
    assert "the calibration 640x512" in capsys.readouterr().err


def test_grey_image_has_no_face(tmp_path, capsys) -> None:
    p = tmp_path / "grey.png"
    cv2.imwrite(str(p), np.full((240, 320, 3), 128, np.uint8))
    assert cli.main(["detect", str(p)]) == 0
    assert "0 face(s)" in capsys.readouterr().out
