"""AprilTag 3 detection (pupil-apriltags) with options, one long-lived detector per camera.

The C detector holds one family only (the bindings take the first family they know). Every
detector of the process comes from ``shared_detector`` (the ONE factory: viman, its CLI, the
tests): created once per (family, slot), kept for the life of the process, options other than the
family changed in place on the C struct. Its class, ``SafeDetector``, fixes pupil-apriltags
1.0.4's destructor, which frees the tag families before the detector whose destruction then reads
them (a use after free: ``malloc(): mismatching next->prev_size`` aborts a later allocation,
e.g. when two test files that create detectors run in one pytest process, or at exit).

Pixel coordinates: the AprilTag library puts a pixel's centre at (0.5, 0.5) (AprilRobotics/apriltag
#121; confirmed here on rendered tags: a constant +0.5 px offset in u and v), OpenCV and the
ROS camera model at (0, 0). ``TagDetection`` gives OpenCV's convention (the library's values minus
0.5), the one ``K`` is calibrated in.

The library leaks: ``quad_segment_maxima`` keeps two buffers (12 bytes a boundary point) of every
cluster whose boundary gives fewer than 4 corners (valgrind: "definitely lost", called from
``fit_quad``), 0.2 to 0.5 kB an image of tiny blobs: 33 MB an hour in a viman at 15 stereo pairs
a second. Those clusters are small (about 30 boundary points); a tag's outer edge gives about 12
points per pixel of its side. ``MIN_CLUSTER_PIXELS`` (the library's ``qtp.min_cluster_pixels``, 5
by default) drops every cluster under 64 points before the fit: no leak, and no tag lost that the
library could decode (one of under 6 px a side; the real photos give the same detections, corner
for corner: tests/test_viman_detector.py). That holds up to a decimation of 2. Above it, a tag's
cluster shrinks with the decimated image: the bound falls as ``128 / decimate`` (``min_cluster_px``),
which keeps every tag of the real photos, and there the leak remains (measured at 3 and 4: the
small tags' clusters are the leaky blobs' size).
"""

from __future__ import annotations

import ctypes
import threading
from dataclasses import asdict, dataclass, replace

import cv2
import numpy as np
import pupil_apriltags
from shared_attention.interfaces.components import TAG_FAMILIES

FAMILIES = TAG_FAMILIES  # declared with ViMan's contract (its detector attribute)

#: The library's pixel coordinates minus OpenCV's.
PIXEL_OFFSET = 0.5
#: The smallest side (px) the detector may work on after decimation: the C library crashes (segfault)
#: on images of about 2 px left by decimation (an 8x8 image at decimate 4; 799x533 at decimate 267).
MIN_DECIMATED_PX = 16


def decimated_size(width: int, height: int, decimate: float) -> tuple[int, int]:
    """The size the AprilTag 3 library decimates an image to (``image_u8_decimate``): 2/3 of it at
    1.5, else ``1 + (side - 1) // int(decimate)``; unchanged at 1."""
    if decimate <= 1.0:
        return width, height
    if decimate == 1.5:
        return width // 3 * 2, height // 3 * 2
    f = int(decimate)
    return 1 + (width - 1) // f, 1 + (height - 1) // f


def check_size(width: int, height: int, decimate: float) -> None:
    """Refuse an image that would leave fewer than ``MIN_DECIMATED_PX`` a side after decimation."""
    w, h = decimated_size(width, height, decimate)
    if min(w, h) < MIN_DECIMATED_PX:
        most = max(1, min(width, height) // MIN_DECIMATED_PX)
        hint = (
            f"use --decimate {most} or less"
            if min(width, height) >= MIN_DECIMATED_PX
            else f"images need {MIN_DECIMATED_PX} px a side or more"
        )
        raise ValueError(
            f"image of {width}x{height} px leaves {w}x{h} px after decimation by {decimate:g}, "
            f"under {MIN_DECIMATED_PX} px a side: {hint}"
        )


#: Clusters of fewer boundary points are not fitted (see the module's docstring: the library's leak).
MIN_CLUSTER_PIXELS = 64


def min_cluster_px(decimate: float) -> int:
    """The cluster bound at a decimation: ``MIN_CLUSTER_PIXELS`` up to 2, then ``128 / decimate``
    (never under the library's default of 5)."""
    return MIN_CLUSTER_PIXELS if decimate <= 2.0 else max(5, int(2 * MIN_CLUSTER_PIXELS / decimate))


class _QuadThreshParams(ctypes.Structure):
    """``struct apriltag_quad_thresh_params`` (apriltag.h)."""

    _fields_ = [
        ("min_cluster_pixels", ctypes.c_int),
        ("max_nmaxima", ctypes.c_int),
        ("critical_rad", ctypes.c_float),
        ("cos_critical_rad", ctypes.c_float),
        ("max_line_fit_mse", ctypes.c_float),
        ("min_white_black_diff", ctypes.c_int),
        ("deglitch", ctypes.c_int),
    ]


class _DetectorHead(ctypes.Structure):
    """The head of ``struct apriltag_detector`` up to its quad parameters (pupil-apriltags' own
    struct stops before them). Its fields are written out again, not inherited: a ctypes subclass
    would pad the base to 8 bytes and put ``qtp`` at 32, not at the C offset of 28."""

    _fields_ = [
        ("nthreads", ctypes.c_int),
        ("quad_decimate", ctypes.c_float),
        ("quad_sigma", ctypes.c_float),
        ("refine_edges", ctypes.c_int),
        ("decode_sharpening", ctypes.c_double),
        ("debug", ctypes.c_int),
        ("qtp", _QuadThreshParams),
    ]


def quad_params(det: pupil_apriltags.Detector) -> _QuadThreshParams:
    """The detector's quad-threshold parameters, in place on its C struct."""
    return _DetectorHead.from_address(ctypes.addressof(det.tag_detector_ptr.contents)).qtp


class SafeDetector(pupil_apriltags.Detector):
    """``pupil_apriltags.Detector`` freed in the upstream library's order: the detector first
    (``apriltag_detector_destroy`` clears its families, reading them), then the families."""

    applied: object | None = None  # the TagDetector whose options are set (``set_options``)

    def __del__(self) -> None:
        ptr = getattr(self, "tag_detector_ptr", None)
        if ptr is None:
            return
        self.libc.apriltag_detector_destroy.restype = None
        self.libc.apriltag_detector_destroy(ptr)
        self.tag_detector_ptr = None
        for family, tf in self.tag_families.items():
            destroy = getattr(self.libc, f"{family}_destroy")
            destroy.restype = None
            destroy(tf)
        self.tag_families = {}


_POOL: dict[tuple[str, str], SafeDetector] = {}
_POOL_LOCK = threading.Lock()


def shared_detector(
    family: str = "tag36h11",
    slot: str = "default",
    *,
    decimate: float = 1.0,
    sigma: float = 0.0,
    refine_edges: bool = True,
    sharpening: float = 0.25,
    threads: int = 1,
) -> SafeDetector:
    """The process's long-lived AprilTag 3 detector of ``family`` for ``slot`` (one slot per user:
    a camera, a test module), with these options set in place on every call. It gives the
    library's raw detections (pixel centres at +0.5); ``TagDetector`` converts them."""
    if family not in FAMILIES:
        raise ValueError(f"family {family!r} is not one of {', '.join(FAMILIES)}")
    with _POOL_LOCK:
        det = _POOL.get((family, slot))
        if det is None:
            det = _POOL[(family, slot)] = SafeDetector(families=family, nthreads=int(threads))
    set_options(det, decimate=decimate, sigma=sigma, refine_edges=refine_edges, sharpening=sharpening, threads=threads)
    return det


def set_options(
    det: SafeDetector, *, decimate: float, sigma: float, refine_edges: bool, sharpening: float, threads: int
) -> None:
    """Set a detector's options in place: one C detector (its family's decode table is ~36 MB) then
    serves several option sets of one thread, e.g. a camera's windows and its decimated searches."""
    c = det.tag_detector_ptr.contents
    c.quad_decimate = float(decimate)
    c.quad_sigma = float(sigma)
    c.refine_edges = int(bool(refine_edges))
    c.decode_sharpening = float(sharpening)
    c.nthreads = int(threads)
    det.params["nthreads"] = int(threads)
    quad_params(det).min_cluster_pixels = min_cluster_px(float(decimate))
    det.applied = None  # whose options these are: TagDetector sets itself


@dataclass(frozen=True)
class DetectorOptions:
    """``decimate``: quad_decimate (>= 1, faster, less range); ``sigma``: Gaussian blur before quad
    detection (about 0.8 with noisy images); ``refine_edges``; ``sharpening``: decode sharpening."""

    family: str = "tag36h11"
    decimate: float = 1.0
    sigma: float = 0.0
    refine_edges: bool = True
    sharpening: float = 0.25
    threads: int = 1

    def validated(self) -> DetectorOptions:
        if self.family not in FAMILIES:
            raise ValueError(f"family {self.family!r} is not one of {', '.join(FAMILIES)}")
        if not np.isfinite(self.decimate) or self.decimate < 1.0:
            raise ValueError(f"decimate must be >= 1, got {self.decimate}")
        if not np.isfinite(self.sigma) or not 0.0 <= self.sigma <= 10.0:
            raise ValueError(f"sigma must be in [0, 10], got {self.sigma}")
        if not np.isfinite(self.sharpening) or not 0.0 <= self.sharpening <= 10.0:
            raise ValueError(f"sharpening must be in [0, 10], got {self.sharpening}")
        if not 1 <= int(self.threads) <= 64:
            raise ValueError(f"threads must be in [1, 64], got {self.threads}")
        return self

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class TagDetection:
    """One tag in one image: corners (4, 2) in px in the AprilTag 3 order, centre (2,) in px, both
    in OpenCV's pixel convention (pixel centres at integer coordinates)."""

    family: str
    tag_id: int
    corners_px: np.ndarray
    center_px: np.ndarray
    hamming: int
    decision_margin: float

    def to_json(self) -> dict:
        return {
            "id": self.tag_id,
            "family": self.family,
            "corners": [[round(float(u), 3), round(float(v), 3)] for u, v in self.corners_px],
            "center": [round(float(self.center_px[0]), 3), round(float(self.center_px[1]), 3)],
            "hamming": self.hamming,
            "decision_margin": round(self.decision_margin, 2),
        }


def to_gray(image: np.ndarray) -> np.ndarray:
    """A C-contiguous uint8 grey image from an (H, W) or (H, W, 3|4) uint8 array (RGB order)."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError(f"expected a uint8 image array, got {getattr(image, 'dtype', type(image))}")
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(np.ascontiguousarray(image[:, :, :3]), cv2.COLOR_RGB2GRAY)
    elif image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim != 2:
        raise ValueError(f"expected an (H, W) or (H, W, 3) image, got shape {image.shape}")
    return np.ascontiguousarray(image)


class TagDetector:
    """A detector for one camera (``slot``), reconfigurable without creating a new C detector. Two
    TagDetectors of one slot share its C detector, each with its own options (set before a detection
    when the other one set its own): they must be used from one thread."""

    def __init__(self, options: DetectorOptions | None = None, slot: str = "default"):
        self.slot = slot
        self._det: SafeDetector | None = None
        self.options = DetectorOptions()
        self.configure(options or DetectorOptions())

    def configure(self, options: DetectorOptions) -> DetectorOptions:
        options = replace(options).validated()
        self._det = shared_detector(
            options.family,
            self.slot,
            decimate=options.decimate,
            sigma=options.sigma,
            refine_edges=options.refine_edges,
            sharpening=options.sharpening,
            threads=options.threads,
        )
        self.options = options
        self._det.applied = self
        return options

    def _own_options(self) -> None:
        """The shared C detector set to these options, if another TagDetector of the slot set its own."""
        if self._det.applied is not self:
            self.configure(self.options)

    def detect(self, image: np.ndarray) -> list[TagDetection]:
        """Detections in an RGB or grey image; ``ValueError`` for one too small for the decimation."""
        gray = to_gray(image)
        check_size(gray.shape[1], gray.shape[0], self.options.decimate)
        self._own_options()
        out = []
        for d in self._det.detect(gray):
            fam = d.tag_family.decode() if isinstance(d.tag_family, bytes) else str(d.tag_family)
            out.append(
                TagDetection(
                    fam,
                    int(d.tag_id),
                    np.array(d.corners, dtype=float) - PIXEL_OFFSET,
                    np.array(d.center, dtype=float) - PIXEL_OFFSET,
                    int(d.hamming),
                    float(d.decision_margin),
                )
            )
        out.sort(key=lambda t: t.tag_id)
        return out
