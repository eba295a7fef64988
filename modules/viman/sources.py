"""Camera sources other than the simulator's port: OpenCV video devices and video files, and
folders of images, giving RGB uint8 frames with a timestamp (ns)."""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".tif", ".tiff")


def read_image(path: str | Path, grey: bool = False) -> np.ndarray:
    """An image file as RGB uint8 (H, W, 3), or with ``grey`` as (H, W) decoded straight to grey (as
    the AprilTag library's own tests do: corners within 0.14 px of its reference, against 0.29 px
    decoded in colour and converted); raises ``ValueError`` naming the file when it is missing,
    empty, truncated or not an image."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise ValueError(f"{p}: cannot read: {e.strerror}") from None
    if not data:
        raise ValueError(f"{p}: empty file")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE if grey else cv2.IMREAD_COLOR)
    if img is None or img.size == 0:
        raise ValueError(f"{p}: not a readable image (truncated or unknown format, {len(data)} bytes)")
    return np.ascontiguousarray(img if grey else img[:, :, ::-1])


def _natural_key(p: Path) -> list:
    return [int(x) if x.isdigit() else x for x in re.split(r"(\d+)", p.name)]


class FolderSource:
    """The images of a folder in natural name order, stamped at ``rate_hz`` from ``start_ns``;
    unreadable files are skipped and listed in ``errors``."""

    def __init__(self, folder: str | Path, rate_hz: float = 15.0, loop: bool = False):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise ValueError(f"{self.folder}: not a folder")
        self.files = sorted((f for f in self.folder.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES), key=_natural_key)
        if not self.files:
            raise ValueError(f"{self.folder}: no images ({', '.join(IMAGE_SUFFIXES)})")
        self.period_ns = int(1e9 / rate_hz)
        self.loop = loop
        self.errors: list[str] = []

    def frames(self, start_ns: int = 0) -> Iterator[tuple[int, np.ndarray]]:
        i = 0
        while True:
            for f in self.files:
                try:
                    img = read_image(f)
                except ValueError as e:
                    self.errors.append(str(e))
                    continue
                yield start_ns + i * self.period_ns, img
                i += 1
            if not self.loop:
                return


class VideoSource:
    """An OpenCV video device (an integer index or ``/dev/videoN``) or a video file. Device frames
    are stamped with the system clock when read; file frames by their position in the file."""

    def __init__(
        self,
        spec: str | int,
        width: int | None = None,
        height: int | None = None,
        now_ns: Callable[[], int] = time.time_ns,
    ):
        self.spec, self.now_ns = spec, now_ns  # device frames: the component's clock (corrected on several hosts)
        self.is_device = isinstance(spec, int) or str(spec).isdigit() or str(spec).startswith("/dev/video")
        target = int(spec) if isinstance(spec, int) or str(spec).isdigit() else str(spec)
        if not self.is_device and not Path(str(spec)).exists():
            raise ValueError(f"{spec}: no such video file")
        self.cap = cv2.VideoCapture(target)
        if not self.cap.isOpened():
            raise ValueError(f"{spec}: cannot open as a video {'device' if self.is_device else 'file'}")
        if width and height:
            self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
            self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)

    def frames(self, start_ns: int = 0) -> Iterator[tuple[int, np.ndarray]]:
        fps = self.cap.get(cv2.CAP_PROP_FPS) or 15.0
        i = 0
        try:
            while True:
                ok, img = self.cap.read()
                if not ok or img is None:
                    return
                if self.is_device:
                    stamp = self.now_ns()
                else:
                    stamp = start_ns + int(i * 1e9 / fps)
                i += 1
                yield stamp, np.ascontiguousarray(img[:, :, ::-1])
        finally:
            self.cap.release()


def open_source(
    spec: str, rate_hz: float = 15.0, now_ns: Callable[[], int] = time.time_ns
) -> FolderSource | VideoSource:
    """A folder of images, a video file, or a video device (``0``, ``/dev/video0``); ``now_ns``:
    the clock that stamps a device's frames (the component's)."""
    if Path(spec).is_dir():
        return FolderSource(spec, rate_hz)
    return VideoSource(spec, now_ns=now_ns)
