"""face_tracker's camera sources: a folder in natural name order, a video file frame by frame, and one
clear line for a missing file, an empty folder, a file that is not a video, an absent device."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from shared_attention.modules.face_tracker.sources import check_source, frames


def _png(path, value: int) -> None:
    cv2.imwrite(str(path), np.full((8, 8, 3), value, np.uint8))


def test_folder_in_natural_order_at_the_rate(tmp_path) -> None:
    for i, v in ((10, 100), (2, 20), (1, 10)):
        _png(tmp_path / f"f{i}.png", v)
    (tmp_path / "notes.txt").write_text("not an image")
    (tmp_path / "broken.png").write_bytes(b"xx")
    got = list(frames(str(tmp_path), rate_hz=10.0, start_ns=5))
    assert [int(img[0, 0, 0]) for _, img in got] == [10, 20, 100]  # broken.png skipped
    assert [t for t, _ in got] == [5, 5 + 100_000_000, 5 + 200_000_000]


def test_video_file(tmp_path) -> None:
    p = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 10, (32, 24))
    for v in (0, 128, 255):
        w.write(np.full((24, 32, 3), v, np.uint8))
    w.release()
    assert check_source(str(p)) == "video"
    got = list(frames(str(p)))
    assert len(got) == 3 and got[1][0] - got[0][0] == 100_000_000 and got[0][1].shape == (24, 32, 3)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d / "missing.mp4", "no such file, folder or video device"),
        (lambda d: (d / "empty").mkdir() or d / "empty", "a folder with no images"),
        (lambda d: (d / "x.mp4").write_bytes(b"no video") and d / "x.mp4", "not a readable video"),
        (lambda d: "/dev/video97", "cannot open the video device"),
    ],
)
def test_unreadable_sources_say_why_in_one_line(tmp_path, make, message) -> None:
    with pytest.raises(ValueError, match=message) as e:
        check_source(str(make(tmp_path)))
    assert "\n" not in str(e.value)
