"""Where face_tracker's images come from besides the simulator's port: a video file, an OpenCV video
device (``0``, ``/dev/video0``, V4L2 on Linux), a folder of images, or one image file. Each yields
``(stamp_ns, RGB uint8 image)``; a missing or unreadable source is a ``ValueError`` of one line
naming it."""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".tif", ".tiff")


def is_device(spec: str) -> bool:
    return spec.isdigit() or spec.startswith("/dev/video")


def read_image(path: Path) -> np.ndarray:
    """An image file as RGB uint8; ``ValueError`` naming it when missing, empty or not an image."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ValueError(f"{path}: cannot read: {e.strerror}") from None
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    if bgr is None:
        raise ValueError(f"{path}: not a readable image (truncated or unknown format)")
    return np.ascontiguousarray(bgr[:, :, ::-1])


def _natural(p: Path) -> list:
    return [int(x) if x.isdigit() else x for x in re.split(r"(\d+)", p.name)]


def check_source(spec: str) -> str:
    """What ``spec`` is (``device``, ``folder``, ``image``, ``video``), or ``ValueError`` saying why it
    cannot be read, before any frame is asked for."""
    if is_device(spec):
        cap = cv2.VideoCapture(int(spec) if spec.isdigit() else spec)
        ok = cap.isOpened()
        cap.release()
        if not ok:
            raise ValueError(f"{spec}: cannot open the video device")
        return "device"
    p = Path(spec)
    if p.is_dir():
        if not any(f.suffix.lower() in IMAGE_SUFFIXES for f in p.iterdir()):
            raise ValueError(f"{p}: a folder with no images ({', '.join(IMAGE_SUFFIXES)})")
        return "folder"
    if not p.is_file():
        raise ValueError(f"{p}: no such file, folder or video device")
    if p.suffix.lower() in IMAGE_SUFFIXES:
        return "image"
    cap = cv2.VideoCapture(str(p))
    ok = cap.isOpened() and cap.read()[0]
    cap.release()
    if not ok:
        raise ValueError(f"{p}: not a readable video")
    return "video"


def frames(
    spec: str, rate_hz: float = 15.0, start_ns: int = 0, now_ns: Callable[[], int] = time.time_ns
) -> Iterator[tuple[int, np.ndarray]]:
    """The frames of a source: a device's stamped by ``now_ns`` when read, a video file's by their
    position, a folder's (natural name order; unreadable files skipped) and an image's at ``rate_hz``."""
    kind = check_source(spec)
    if kind in ("image", "folder"):
        p = Path(spec)
        files = (
            [p]
            if kind == "image"
            else sorted((f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES), key=_natural)
        )
        i = 0
        for f in files:
            try:
                img = read_image(f)
            except ValueError:
                if kind == "image":
                    raise
                continue
            yield start_ns + int(i * 1e9 / rate_hz), img
            i += 1
        return
    cap = cv2.VideoCapture(int(spec) if spec.isdigit() else spec)
    fps = cap.get(cv2.CAP_PROP_FPS) or rate_hz
    try:
        i = 0
        while True:
            ok, bgr = cap.read()
            if not ok or bgr is None:
                return
            stamp = now_ns() if kind == "device" else start_ns + int(i * 1e9 / fps)
            i += 1
            yield stamp, np.ascontiguousarray(bgr[:, :, ::-1])
    finally:
        cap.release()
