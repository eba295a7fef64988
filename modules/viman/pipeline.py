"""One stereo pair -> object poses in the world: detect in each image, fit each object's tags in the
head frame, place the head with the neck angles at the image's time, filter over time. No I/O: the
component shell feeds it and publishes what it returns.

Between full-frame searches (each camera every ``RoiSettings.full_every`` pairs, the cameras in
turn) each camera is searched only in windows around the tags it found in the last pair, grown by
half a tag size, a margin and the neck's move since then; a window that loses a tag has its camera
searched whole at once, so a tag lost to motion costs one full search, and a tag that appears
waits for the next full search of a camera that sees it. A camera that sees every tag of the
catalogue has nothing left to find: it is searched whole only every ``RoiSettings.refresh_every``
pairs (tags that are no object's are counted then).

Work is paid only where the image changed. Each grey image is reduced to the means of its
``RoiSettings.block_px`` blocks; while the neck stays where it was at the camera's last full search
(within ``RoiSettings.still_px`` of image motion), a window whose blocks all differ from those of
the image last searched there by under ``RoiSettings.change_grey`` keeps the tags it had, with no
detector call, and a full search that falls due covers only the changed blocks (grown by
``RoiSettings.change_margin_px``) besides the windows; a full search of the whole image comes when
the neck has moved, when the changed blocks would cover more than ``max_area``, when a window loses a
tag, and at least every ``refresh_every`` pairs. An object whose tags were all kept has its last fit
again (same detections, the head still)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from shared_attention.modules.viman.detect import (
    MIN_DECIMATED_PX,
    DetectorOptions,
    TagDetection,
    TagDetector,
    to_gray,
)
from shared_attention.modules.viman.fuse import Catalogue, ObjectEstimate, estimate_objects, make_view
from shared_attention.modules.viman.tag_pose import normalize, project_rays
from shared_attention.modules.viman.tracker import Tracker, TrackerSettings, measurement_quality
from shared_attention.scene.calibration import Calibration
from shared_attention.scene.objects import ObjectModel
from shared_attention.scene.robot import RobotModel
from shared_attention.scene.transforms import invert


@dataclass(frozen=True)
class RoiSettings:
    """Where to search between full-frame searches (see the module's docstring)."""

    # a camera searched whole every this many pairs (2.5 Hz at 15 Hz), the cameras in turn: one of
    # them every full_every / cameras pairs (5 Hz with two); 1: every camera, every pair
    full_every: int = 6
    # a camera that saw every tag of the catalogue in the last pair: searched whole this seldom (2 s)
    refresh_every: int = 30
    margin_tags: float = 0.5  # a window: the tag's last box grown by this many of its sizes a side,
    margin_px: float = 24.0  # plus this (px), plus the neck's move since that pair (f |d pan| + |d tilt|,
    # times motion_residual around the predicted box)
    max_area: float = 0.6  # windows covering more than this fraction of the image: search it whole
    align_px: int = 4  # window origins on this grid (the decimation's pixel grid)
    # change detection: the block means of the grey image (block_px a side, rounded to grey levels)
    # against those of the image last searched there; a block changed when it differs by change_grey
    # or more. The simulator's pixel noise (2 grey levels) gives block-mean differences of 0.3 grey
    # levels (sigma) at 8 px, up to 4 over an image of a still scene; a tag's edge of 150 grey levels
    # moved by 0.25 px changes its blocks by 5
    block_px: int = 8
    change_grey: float = 5.0
    change_margin_px: float = 64.0  # changed blocks grown by this (a near tag's side) before a search
    still_px: float = 0.5  # the neck counts as still while it moved the image by under this (f |d q|)
    reuse: bool = True  # False: search every window and every full search whole, changed or not
    # a full search that falls due while the last pair's tags are tracked in windows: those windows at
    # full resolution, the whole image at this decimation only to find the tags outside them (each
    # then searched in its own window at full resolution); whole at full resolution every
    # refresh_every pairs. 1 (or the detector's own decimation or more): whole at full resolution
    coarse_decimate: float = 2.0
    # a window follows its tag's image motion predicted from the neck's move since the last pair (the
    # camera's rotation; the tag's corners moved as if far away), grown by this share of that move
    # (f |d pan| + |d tilt|) for what the rotation leaves out (the camera's shift: parallax) instead of
    # by all of it; None: not predicted, grown by the whole move
    motion_residual: float | None = 0.25
    # an object whose tags are detected again (a window searched anew) with every corner within this
    # of those of its last fit (px) keeps that fit: below the corners' noise from image to image
    fit_keep_px: float = 0.25


Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (px, x1 and y1 excluded)

#: A reference block not searched since the neck stopped: it differs from any image's.
UNKNOWN_GREY = -1000.0


def _merge(boxes: list[Box]) -> list[Box]:
    """Overlapping boxes joined into their bounding box until none overlap."""
    out = list(boxes)
    merged = True
    while merged:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    out[i] = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return out


def search_windows(
    corners: list[np.ndarray], width: int, height: int, extra_px: float, roi: RoiSettings, min_side_px: int
) -> list[Box] | None:
    """Windows around the tags of ``corners`` (each (4, 2) px) in a ``width`` x ``height`` image,
    each at least ``min_side_px`` a side; None when they would cover more than ``roi.max_area``."""
    boxes = []
    for c in corners:
        lo, hi = c.min(axis=0), c.max(axis=0)
        m = roi.margin_tags * float(np.max(hi - lo)) + roi.margin_px + extra_px
        x0, y0 = (int(max(0.0, v - m)) // roi.align_px * roi.align_px for v in lo)
        x1, y1 = int(min(width, np.ceil(hi[0] + m) + 1)), int(min(height, np.ceil(hi[1] + m) + 1))
        if x1 - x0 < min_side_px:
            x0 = max(0, min(x0, width - min_side_px) // roi.align_px * roi.align_px)
            x1 = min(width, x0 + min_side_px + roi.align_px)
        if y1 - y0 < min_side_px:
            y0 = max(0, min(y0, height - min_side_px) // roi.align_px * roi.align_px)
            y1 = min(height, y0 + min_side_px + roi.align_px)
        boxes.append((x0, y0, x1, y1))
    boxes = _merge(boxes)
    if sum((b[2] - b[0]) * (b[3] - b[1]) for b in boxes) > roi.max_area * width * height:
        return None
    return boxes


def _inside(d: TagDetection, box: Box) -> bool:
    """Whether a tag's corners all lie in the box."""
    x0, y0, x1, y1 = box
    c = d.corners_px
    return bool(c[:, 0].min() >= x0 and c[:, 1].min() >= y0 and c[:, 0].max() < x1 and c[:, 1].max() < y1)


def _in_image(corners_px: np.ndarray, width: int, height: int) -> bool:
    """Whether a tag's corners (4, 2) all lie in the image (pixel centres at integer coordinates)."""
    return bool(
        corners_px[:, 0].min() >= 0.0
        and corners_px[:, 1].min() >= 0.0
        and corners_px[:, 0].max() <= width - 1
        and corners_px[:, 1].max() <= height - 1
    )


def _shifted(d: TagDetection, dx: int, dy: int) -> TagDetection:
    off = np.array([dx, dy], dtype=float)
    return replace(d, corners_px=d.corners_px + off, center_px=d.center_px + off)


@dataclass
class FrameResult:
    """What one stereo pair gave: detections per camera, fits in the head frame, the head pose."""

    stamp_ns: int
    detections: dict[str, list[TagDetection]]
    estimates: list[ObjectEstimate]
    T_world_head: np.ndarray
    unknown_tags: int
    T_world_objects: dict[int, np.ndarray] = field(default_factory=dict)
    gray: dict[str, np.ndarray] = field(default_factory=dict)  # camera -> the grey image searched


class StereoPipeline:
    """Detectors (one per camera, long-lived), the catalogue, the robot's kinematics, the tracker."""

    def __init__(
        self,
        robot: RobotModel,
        objects: tuple[ObjectModel, ...] | list[ObjectModel],
        options: DetectorOptions | None = None,
        tracker: TrackerSettings | None = None,
        cameras: tuple[str, ...] = ("left", "right"),
        max_rms_px: float = 4.0,
        roi: RoiSettings | None = None,
        parallel: bool = False,
    ):
        self.robot = robot
        self.catalogue = Catalogue(objects)
        self.cameras = cameras
        self.options = (options or DetectorOptions()).validated()
        self.detectors = {c: TagDetector(self.options, slot=f"viman/{c}") for c in cameras}
        self.roi = roi or RoiSettings()
        self.coarse: dict[str, TagDetector] = {}
        self._configure_coarse()
        # ``parallel``: one thread per extra camera (the C detector runs without the GIL), the images
        # of a pair searched at once on two cores; else one after the other in the calling thread
        self._pool = ThreadPoolExecutor(len(cameras) - 1, "viman-detect") if parallel and len(cameras) > 1 else None
        self.tracker = Tracker(tracker)
        self.max_rms_px = max_rms_px
        self.unknown_total = 0
        self._seen: dict[str, list[np.ndarray]] = {}  # camera -> corners of the tags of the last pair
        self._seen_ids: dict[str, set[int]] = {}  # camera -> ids of the tags of the last pair
        self._q_last: np.ndarray | None = None  # the neck (pan, tilt) at the last pair
        self._since_full: dict[str, int] = {}  # camera -> pairs since its last full-frame search (none: never)
        self._since_whole: dict[str, int] = {}  # camera -> pairs since its image was last searched whole
        self._full_done: dict[str, bool] = {}  # camera -> searched whole on this pair
        self._coarse_done: dict[str, bool] = {}  # camera -> searched whole, decimated, on this pair
        self._coarse_due: dict[str, bool] = {}  # camera -> its full search may be the decimated one
        self._expected: dict[str, int] = {}  # camera -> the last pair's tags expected in the image now
        self._min_side = MIN_DECIMATED_PX + 2  # a window's smallest side (px) at the detector's decimation
        self._whole_due: dict[str, bool] = {}  # camera -> due a search of the whole image on this pair
        self._settled: dict[str, bool] = {}  # camera -> the neck still since the last pair (not since q_ref)
        self._rebased: dict[str, bool] = {}  # camera -> its reference restarted from this pair's windows
        self._tracked_windows: dict[str, list[Box] | None] = {}  # camera -> this pair's windows of its tags
        self._last_dets: dict[str, list[TagDetection]] = {}  # camera -> the last pair's detections
        # per camera image: how it was searched; "kept": windows whose tags were kept unchanged,
        # "changed": full searches that covered only the changed blocks
        # "coarse": full searches decimated besides the tracked windows (``coarse_decimate``)
        self.searches = {"full": 0, "windows": 0, "lost": 0, "kept": 0, "changed": 0, "coarse": 0}
        self._ref: dict[str, np.ndarray] = {}  # camera -> block means of the image last searched there
        self._q_ref: dict[str, np.ndarray] = {}  # camera -> the neck at its last full search
        self._still: dict[str, bool] = {}  # camera -> the neck where it was at that search (this pair)
        # object id -> the detections of its last fit (every camera's, in order), their cameras, the fit (None: refused)
        self._fits: dict[int, tuple[list[TagDetection], list[str], ObjectEstimate | None]] = {}

    def configure(self, options: DetectorOptions) -> DetectorOptions:
        options = options.validated()
        for d in self.detectors.values():
            d.configure(options)
        self.options = options
        self._configure_coarse()
        self._forget()  # what was kept came from the old options
        return options

    def _configure_coarse(self) -> None:
        """The decimated detectors of the full searches, when ``coarse_decimate`` is above the options'."""
        if self.roi.coarse_decimate > max(1.0, self.options.decimate):
            coarse = replace(self.options, decimate=self.roi.coarse_decimate)
            for c in self.cameras:
                if c in self.coarse:
                    self.coarse[c].configure(coarse)
                else:
                    self.coarse[c] = TagDetector(coarse, slot=f"viman/{c}")  # the camera's C detector
        else:
            self.coarse = {}

    def _forget(self) -> None:
        """No reference images, no kept fits: the next pair of each camera is searched afresh."""
        self._ref.clear()
        self._q_ref.clear()
        self._fits.clear()

    def detect(self, images: dict[str, np.ndarray]) -> dict[str, list[TagDetection]]:
        """Every camera's detections, the cameras searched in parallel (the first in this thread), each
        image whole (it need not be the tracked cameras': what was kept is forgotten)."""
        self._forget()
        self._still = {}
        found = self._detect_all(images, dict.fromkeys(self.cameras))
        self._forget()
        return {c: dets for c, (dets, _) in found.items()}

    def _detect_all(
        self, images: dict[str, np.ndarray], windows: dict[str, list[Box] | None]
    ) -> dict[str, tuple[list[TagDetection], np.ndarray]]:
        """``_search`` in every camera, in parallel (the first camera in this thread)."""
        if self._pool is None:
            return {c: self._search(c, images[c], windows[c]) for c in self.cameras}
        first, *rest = self.cameras
        futures = {c: self._pool.submit(self._search, c, images[c], windows[c]) for c in rest}
        out = {first: self._search(first, images[first], windows[first])}
        out.update({c: f.result() for c, f in futures.items()})
        return out

    def _search(
        self, camera: str, image: np.ndarray, windows: list[Box] | None
    ) -> tuple[list[TagDetection], np.ndarray]:
        """One camera's detections and its grey image: the whole image searched (``windows`` None),
        or each window, shifted back into the image; a window that lost one of its tags has the
        whole image searched now. With the neck still (``_still``), an unchanged window keeps its
        tags, and a full search covers only the changed blocks when they are few."""
        det = self.detectors[camera]
        gray = to_gray(image)
        still = self._still.get(camera, False) and self.roi.reuse
        # the blocks serve only a neck that stays: while it moves, no reference would be compared
        blocks = self._blocks(gray) if self.roi.reuse and (still or self._settled.get(camera, False)) else None
        ref = self._ref.get(camera)
        if ref is not None and (blocks is None or ref.shape != blocks.shape):
            ref = None
        compare = still and ref is not None  # this image against the reference, at the same neck pose
        if windows is None and compare and not self._whole_due.get(camera, True):
            windows = self._changed_windows(camera, gray.shape[1], gray.shape[0], blocks, ref)
            if windows is not None:
                self.searches["changed"] += 1
        coarse = False
        if windows is None and self._coarse_due.get(camera, False) and camera in self.coarse:
            windows = self._coarse_windows(camera, gray)
            coarse = windows is not None
        if windows is None:
            return self._full(camera, gray, blocks), gray
        self.searches["windows"] += 1
        found: dict[int, TagDetection] = {}
        last = self._last_dets.get(camera, [])
        for x0, y0, x1, y1 in windows:
            if compare and not self._changed(blocks, ref, (x0, y0, x1, y1)):
                self.searches["kept"] += 1
                dets = [d for d in last if _inside(d, (x0, y0, x1, y1))]
            else:
                dets = [_shifted(d, x0, y0) for d in det.detect(gray[y0:y1, x0:x1])]
                if compare:
                    self._update_ref(ref, blocks, (x0, y0, x1, y1))
            for d in dets:
                if d.tag_id not in found or d.decision_margin > found[d.tag_id].decision_margin:
                    found[d.tag_id] = d
        if len(found) < self._expected.get(camera, len(self._seen.get(camera, ()))):
            self.searches["lost"] += 1
            return self._full(camera, gray, blocks), gray
        if coarse:  # the whole image looked at: its blocks and the neck become the references
            self._coarse_done[camera] = True
            if self.roi.reuse:
                self._ref[camera] = self._blocks(gray) if blocks is None else blocks
        elif blocks is not None and not compare and self._settled.get(camera, False):
            self._rebase(camera, blocks, windows)
        return sorted(found.values(), key=lambda t: t.tag_id), gray

    def _coarse_windows(self, camera: str, gray: np.ndarray) -> list[Box] | None:
        """A full search's windows: the tracked tags' and one around each tag the decimated search
        of the whole image finds outside them; None (search whole at full resolution) when they
        would cover more than ``max_area``."""
        tracked = self._tracked_windows.get(camera)
        if tracked is None:
            return None
        self.searches["coarse"] += 1
        new = [d.corners_px for d in self.coarse[camera].detect(gray) if not any(_inside(d, b) for b in tracked)]
        if not new:
            return list(tracked)
        h, w = gray.shape[:2]
        extra = search_windows(new, w, h, 0.0, self.roi, self._min_side)
        if extra is None:
            return None
        boxes = _merge(list(tracked) + extra)
        if sum((b[2] - b[0]) * (b[3] - b[1]) for b in boxes) > self.roi.max_area * w * h:
            return None
        return boxes

    def _full(self, camera: str, gray: np.ndarray, blocks: np.ndarray | None) -> list[TagDetection]:
        """The whole image searched; its blocks and the neck become the camera's references."""
        self.searches["full"] += 1
        self._full_done[camera] = True
        if self.roi.reuse:
            self._ref[camera] = self._blocks(gray) if blocks is None else blocks
        return self.detectors[camera].detect(gray)

    def _blocks(self, gray: np.ndarray) -> np.ndarray:
        """The means of the image's ``block_px`` blocks (the incomplete ones at the right and bottom
        edges left out), float32."""
        b = self.roi.block_px
        h, w = gray.shape[0] // b, gray.shape[1] // b
        return cv2.resize(gray[: h * b, : w * b], (w, h), interpolation=cv2.INTER_AREA).astype(np.float32)

    def _rebase(self, camera: str, blocks: np.ndarray, windows: list[Box]) -> None:
        """The neck stopped away from the camera's last full search: this pair's windows (searched
        now) become the reference there, every other block counts as changed until searched."""
        ref = np.full_like(blocks, UNKNOWN_GREY)
        for box in windows:
            self._update_ref(ref, blocks, box)
        self._ref[camera] = ref
        self._rebased[camera] = True

    def _block_range(self, box: Box, shape: tuple[int, int], inner: bool) -> tuple[int, int, int, int]:
        """The blocks a box touches (``inner`` False) or covers whole (True): bx0, by0, bx1, by1."""
        b = self.roi.block_px
        x0, y0, x1, y1 = box
        if inner:
            bx0, by0, bx1, by1 = -(-x0 // b), -(-y0 // b), x1 // b, y1 // b
        else:
            bx0, by0, bx1, by1 = x0 // b, y0 // b, -(-x1 // b), -(-y1 // b)
        return bx0, by0, min(bx1, shape[1]), min(by1, shape[0])

    def _changed(self, blocks: np.ndarray, ref: np.ndarray, box: Box) -> bool:
        """Whether a block the box covers whole differs from the reference by ``change_grey`` or
        more (a window's margin holds its partly covered edge blocks: its tags are in the rest)."""
        bx0, by0, bx1, by1 = self._block_range(box, blocks.shape, inner=True)
        if bx1 <= bx0 or by1 <= by0:
            return True
        d = cv2.absdiff(blocks[by0:by1, bx0:bx1], ref[by0:by1, bx0:bx1])
        return float(d.max()) >= self.roi.change_grey

    def _update_ref(self, ref: np.ndarray, blocks: np.ndarray, box: Box) -> None:
        """The blocks a searched box covers whole take this image's means."""
        bx0, by0, bx1, by1 = self._block_range(box, blocks.shape, inner=True)
        if bx1 > bx0 and by1 > by0:
            ref[by0:by1, bx0:bx1] = blocks[by0:by1, bx0:bx1]

    def _changed_windows(
        self, camera: str, width: int, height: int, blocks: np.ndarray, ref: np.ndarray
    ) -> list[Box] | None:
        """A full search's windows with the neck still: the changed blocks' clusters grown by
        ``change_margin_px``, with the tracked tags' windows; None (search whole) when they would
        cover more than ``max_area`` or when the image's incomplete edge blocks could hide a change."""
        b = self.roi.block_px
        if blocks.shape[1] * b != width or blocks.shape[0] * b != height:
            return None
        mask = (cv2.absdiff(blocks, ref) >= self.roi.change_grey).astype(np.uint8)
        boxes = list(self._tracked_windows.get(camera) or [])
        if mask.any():
            grow = int(np.ceil(self.roi.change_margin_px / b))
            mask = cv2.dilate(mask, np.ones((2 * grow + 1, 2 * grow + 1), np.uint8))
            n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
            a = self.roi.align_px
            for x, y, w, h, _ in stats[1:n]:
                boxes.append((x * b // a * a, y * b // a * a, min(width, (x + w) * b), min(height, (y + h) * b)))
            boxes = _merge(boxes)
        if sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in boxes) > self.roi.max_area * width * height:
            return None
        return boxes

    def _windows(self, cals: dict[str, Calibration], q: np.ndarray) -> dict[str, list[Box] | None]:
        """Per camera: its windows, or None for a full-frame search (due, or none to go on)."""
        dq = float(np.sum(np.abs(q - self._q_last))) if self._q_last is not None else 0.0
        min_side = int(np.ceil(MIN_DECIMATED_PX * max(1.0, self.options.decimate))) + 2
        self._min_side = min_side
        out: dict[str, list[Box] | None] = {}
        wanted = {tag_id for family, tag_id in self.catalogue.by_tag if family == self.options.family}
        for c in self.cameras:
            cal = cals[c]
            q_ref = self._q_ref.get(c)
            self._still[c] = (
                q_ref is not None and float(cal.K[0, 0]) * float(np.sum(np.abs(q - q_ref))) < self.roi.still_px
            )
            self._tracked_windows[c] = None
            self._expected.pop(c, None)
            self._settled[c] = self._q_last is not None and float(cal.K[0, 0]) * dq < self.roi.still_px
            # searched whole at least this often, whatever changed
            self._whole_due[c] = self._since_whole.get(c, 0) + 1 >= self.roi.refresh_every
            since = self._since_full.get(c)
            every = self.roi.refresh_every if wanted and wanted <= self._seen_ids.get(c, set()) else self.roi.full_every
            self._coarse_due[c] = False
            if since is None or self._q_last is None:
                out[c] = None
                continue
            extra = float(cal.K[0, 0]) * dq
            corners = self._seen.get(c, [])
            moved = extra >= self.roi.still_px
            if corners and moved and self.roi.motion_residual is not None and cal.T_head_camera is not None:
                corners = self._predicted(corners, cal, self._q_last, q)
                extra *= self.roi.motion_residual
            windows = search_windows(corners, cal.width, cal.height, extra, self.roi, min_side)
            self._tracked_windows[c] = windows
            # a tag the neck's move takes out of the image is not lost: no whole search for it
            self._expected[c] = sum(_in_image(x, cal.width, cal.height) for x in corners)
            due = since + 1 >= every
            # decimated: the frequent searches for tags left to find, not the seldom whole ones
            self._coarse_due[c] = due and not self._whole_due[c] and every == self.roi.full_every
            out[c] = None if due else windows
        return out

    def _predicted(
        self, corners: list[np.ndarray], cal: Calibration, q_last: np.ndarray, q: np.ndarray
    ) -> list[np.ndarray]:
        """The tags' corners (each (4, 2) px, seen with the neck at ``q_last``) where the camera's
        rotation to the neck at ``q`` moves them (points far away: the camera's shift is left out)."""
        R_head_cam = cal.T_head_camera[:3, :3]
        R_last = self.robot.T_world_head(float(q_last[0]), float(q_last[1]))[:3, :3] @ R_head_cam
        R_now = self.robot.T_world_head(float(q[0]), float(q[1]))[:3, :3] @ R_head_cam
        uv = normalize(np.concatenate(corners), cal)
        rays = np.column_stack([uv, np.ones(len(uv))]) @ (R_now.T @ R_last).T  # in the camera now
        if np.any(rays[:, 2] <= 1e-6):  # a corner turned behind the camera: keep the last pixels
            return corners
        if cal.has_distortion:
            px = project_rays(rays, cal)
        else:
            px = rays[:, :2] / rays[:, 2:3] @ cal.K[:2, :2].T + cal.K[:2, 2]
        return [px[4 * i : 4 * i + 4] for i in range(len(corners))]

    def detect_tracked(
        self, images: dict[str, np.ndarray], cals: dict[str, Calibration], pan_rad: float, tilt_rad: float
    ) -> dict[str, tuple[list[TagDetection], np.ndarray]]:
        """``detect`` (with each camera's grey image), in windows around the last pair's tags
        between full-frame searches."""
        q = np.array([pan_rad, tilt_rad], dtype=float)
        windows = self._windows(cals, q)
        self._full_done = dict.fromkeys(self.cameras, False)
        self._coarse_done = dict.fromkeys(self.cameras, False)
        self._rebased = dict.fromkeys(self.cameras, False)
        out = self._detect_all(images, windows)
        for k, c in enumerate(self.cameras):
            if self._full_done[c] or self._coarse_done[c] or self._rebased[c]:
                self._q_ref[c] = q
            if self._full_done[c]:
                self._since_whole[c] = 0
            else:
                self._since_whole[c] = self._since_whole.get(c, 0) + 1
            if c not in self._since_full:  # the first search: the cameras' next ones in turn
                self._since_full[c] = k * self.roi.full_every // len(self.cameras)
            else:
                self._since_full[c] = 0 if windows[c] is None else self._since_full[c] + 1
        self._q_last = q
        return out

    def _fit(
        self, dets: dict[str, list[TagDetection]], cals: dict[str, Calibration], T_head_world: np.ndarray
    ) -> tuple[list[ObjectEstimate], int]:
        """Each object's fit in the head frame, and the unknown tags: an object whose detections are
        the very ones of its last fit (kept, in every camera), or the same tags in the same cameras
        with every corner within ``RoiSettings.fit_keep_px`` of them, has that fit again (the head
        frame moves with the cameras: the same pixels give the same fit); the others are fitted
        together."""
        by_object: dict[int, list[TagDetection]] = {}
        cams_of: dict[int, list[str]] = {}  # object id -> the camera of each of its detections
        owner: dict[int, int] = {}  # id() of a detection -> its object's id
        unknown = 0
        for c in self.cameras:
            for d in dets[c]:
                entry = self.catalogue.by_tag.get((d.family, d.tag_id))
                if entry is None:
                    unknown += 1
                else:
                    by_object.setdefault(entry[0].object_id, []).append(d)
                    cams_of.setdefault(entry[0].object_id, []).append(c)
                    owner[id(d)] = entry[0].object_id
        out: dict[int, ObjectEstimate] = {}
        dirty = set()
        for oid, ds in by_object.items():
            cached = self._fits.get(oid)
            if cached is not None and self._same_pixels(cached[0], cached[1], ds, cams_of[oid]):
                if cached[2] is not None:
                    out[oid] = cached[2]
            else:
                dirty.add(oid)
        if dirty:
            views = [make_view(cals[c], [d for d in dets[c] if owner.get(id(d)) in dirty]) for c in self.cameras]
            priors = {oid: T_head_world @ tr.T_world_object for oid, tr in self.tracker.tracks.items() if oid in dirty}
            fitted = {e.object_id: e for e in estimate_objects(views, self.catalogue, priors, self.max_rms_px)[0]}
            out.update(fitted)
        self._fits = {
            oid: (ds, cams_of[oid], out.get(oid)) if oid in dirty else self._fits[oid] for oid, ds in by_object.items()
        }
        return [out[oid] for oid in sorted(out)], unknown

    def _same_pixels(
        self, fitted: list[TagDetection], fitted_cams: list[str], ds: list[TagDetection], cams: list[str]
    ) -> bool:
        """Whether detections ``ds`` (in ``cams``) are those of a fit: the very objects, or the same
        tags in the same cameras with every corner within ``fit_keep_px``."""
        if len(fitted) != len(ds) or fitted_cams != cams:
            return False
        if all(a is b for a, b in zip(fitted, ds, strict=True)):
            return True
        keep = self.roi.fit_keep_px
        return keep > 0.0 and all(
            a.tag_id == b.tag_id and float(np.abs(a.corners_px - b.corners_px).max()) < keep
            for a, b in zip(fitted, ds, strict=True)
        )

    def process(
        self,
        stamp_ns: int,
        images: dict[str, np.ndarray],
        cals: dict[str, Calibration],
        pan_rad: float,
        tilt_rad: float,
        T_world_head: np.ndarray | None = None,
    ) -> FrameResult:
        """Detect, fit and track one synchronised set of images (``images[camera]`` RGB or grey);
        the head placed by the kinematics at (pan, tilt), or by ``T_world_head`` (4, 4) when given
        (a robot's /tf)."""
        if T_world_head is None:
            T_world_head = self.robot.T_world_head(pan_rad, tilt_rad)
        T_head_world = invert(T_world_head)
        for c in self.cameras:
            img, cal = images[c], cals[c]
            if img.shape[0] != cal.height or img.shape[1] != cal.width:
                raise ValueError(
                    f"{c} image is {img.shape[1]}x{img.shape[0]}, its calibration {cal.width}x{cal.height}"
                )
        if self.roi.full_every > 1:
            found = self.detect_tracked(images, cals, pan_rad, tilt_rad)
        else:
            found = self._detect_all(images, dict.fromkeys(self.cameras))
        dets = {c: [d for d in found[c][0] if d.family == self.options.family] for c in self.cameras}
        self._seen = {c: [d.corners_px for d in dets[c]] for c in self.cameras}
        self._seen_ids = {c: {d.tag_id for d in dets[c]} for c in self.cameras}
        self._last_dets = {c: found[c][0] for c in self.cameras}
        estimates, unknown = self._fit(dets, cals, T_head_world)
        self.unknown_total += unknown
        res = FrameResult(stamp_ns, dets, estimates, T_world_head, unknown, gray={c: found[c][1] for c in self.cameras})
        for e in estimates:
            T_world_object = T_world_head @ e.T_head_object
            res.T_world_objects[e.object_id] = T_world_object
            self.tracker.update(
                stamp_ns, e.object_id, e.name, T_world_object, measurement_quality(e.rms_px, e.stereo), e.tags_seen
            )
        return res
