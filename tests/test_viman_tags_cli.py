"""``shared-attention tags detect`` on photos as labs record them (the shared data's apriltag set): the same
ids and corners as pupil-apriltags on a greyscale decode, no crash at any decimation, quiet on a closed
pipe, each error once on stderr naming the file, the corner convention in --help."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from shared_attention.modules.viman import cli
from shared_attention.modules.viman.detect import PIXEL_OFFSET, decimated_size, shared_detector

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "apriltag"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"real test data absent ({DATA})")
PUPIL = DATA / "pupil_apriltags"
PHOTOS = sorted(PUPIL.glob("test_image*.png"))


def test_same_ids_and_corners_as_pupil_apriltags_on_a_grey_decode(capsys) -> None:
    assert len(PHOTOS) >= 25
    assert cli.main(["detect", *map(str, PHOTOS), "--json", "-"]) == 0
    results = json.loads(capsys.readouterr().out)
    ref = shared_detector("tag36h11", slot="test-reference", decimate=1.0)  # pupil-apriltags, its defaults
    compared = 0
    for r, path in zip(results, PHOTOS, strict=True):
        grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        want = sorted(ref.detect(grey), key=lambda d: d.tag_id)
        got = r["detections"]
        assert [d["id"] for d in got] == [int(d.tag_id) for d in want], path.name
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(np.array(g["corners"]) + PIXEL_OFFSET, w.corners, atol=0.01)
            np.testing.assert_allclose(np.array(g["center"]) + PIXEL_OFFSET, w.center, atol=0.01)
            compared += 1
    assert compared >= 60


def test_decimated_size_follows_the_library() -> None:
    assert decimated_size(8, 8, 4) == (2, 2)
    assert decimated_size(799, 533, 267) == (3, 2)
    assert decimated_size(640, 480, 1.5) == (426, 320)
    assert decimated_size(640, 480, 1) == (640, 480)


@pytest.mark.system
def test_every_decimate_from_1_to_1000_ends_without_a_crash(tmp_path) -> None:
    tiny = tmp_path / "tiny.png"
    cv2.imwrite(str(tiny), np.full((8, 8), 200, np.uint8))
    photo = DATA / "cpm_lab" / "test_img_tag36h11_id_0.jpg"  # 540x413
    script = f"""
import json, sys
from shared_attention.modules.viman.cli import detect_images
from shared_attention.modules.viman.detect import DetectorOptions
out = []
for d in range(1, 1001):
    for path in ({str(tiny)!r}, {str(photo)!r}):
        r = detect_images([path], DetectorOptions("tag36h11", float(d)).validated())[0]
        out.append((d, path, r.get("error"), [t["id"] for t in r.get("detections", [])]))
print(json.dumps(out))
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, f"exit {r.returncode}: {r.stderr[-2000:]}"
    rows = json.loads(r.stdout)
    assert len(rows) == 2000
    for d, path, err, _ids in rows:
        if path == str(tiny):
            assert err and "tiny.png" in err and "16 px a side" in err
        elif decimated_size(540, 413, d)[1] < 16:
            assert err and "use --decimate 25 or less" in err, (d, err)
        else:
            assert err is None, (d, err)
    assert [ids for d, p, _, ids in rows if p == str(photo) and d == 1] == [[0]]


@pytest.mark.system
def test_closed_pipe_is_quiet() -> None:
    cmd = (
        f"{sys.executable} -m modules.viman.cli detect {' '.join(map(str, PHOTOS))} | head -1; exit ${{PIPESTATUS[0]}}"
    )
    r = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.stdout.count("\n") == 1 and "tag(s)" in r.stdout
    assert r.stderr == "", r.stderr
    assert r.returncode == 0


def test_each_error_once_on_stderr_naming_the_file(tmp_path, capsys) -> None:
    one = tmp_path / "one.png"
    cv2.imwrite(str(one), np.zeros((1, 1), np.uint8))
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG not really")
    assert cli.main(["detect", str(one), str(PUPIL / "test_image.png"), str(bad)]) == 1
    out, err = capsys.readouterr()
    assert "one.png" not in out and "bad.png" not in out and "5 tag(s)" in out
    lines = err.strip().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith(f"error: {one}: image of 1x1 px")
    assert lines[1].startswith(f"error: {bad}: not a readable image")


def test_help_states_the_corner_convention(capsys) -> None:
    with pytest.raises(SystemExit):
        cli.main(["detect", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "OpenCV's convention" in text and "minus 0.5" in text
