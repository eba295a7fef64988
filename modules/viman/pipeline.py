"""One stereo pair -> object poses in the world: detect in each image, fit each object's tags in the
head frame, place the head with the neck angles at the image's time, filter over time. No I/O: the
component shell feeds it and publishes what it returns."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from shared_attention.modules.viman.calibration import Calibration
from shared_attention.modules.viman.detect import DetectorOptions, TagDetection, TagDetector
from shared_attention.modules.viman.fuse import Catalogue, ObjectEstimate, estimate_objects, make_view
from shared_attention.modules.viman.tracker import Tracker, TrackerSettings, measurement_quality
from shared_attention.scene.objects import ObjectModel
from shared_attention.scene.robot import RobotModel
from shared_attention.scene.transforms import invert


@dataclass
class FrameResult:
    """What one stereo pair gave: detections per camera, fits in the head frame, the head pose."""

    stamp_ns: int
    detections: dict[str, list[TagDetection]]
    estimates: list[ObjectEstimate]
    T_world_head: np.ndarray
    unknown_tags: int
    T_world_objects: dict[int, np.ndarray] = field(default_factory=dict)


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
    ):
        self.robot = robot
        self.catalogue = Catalogue(objects)
        self.cameras = cameras
        self.options = (options or DetectorOptions()).validated()
        self.detectors = {c: TagDetector(self.options, slot=f"viman/{c}") for c in cameras}
        # one thread per extra camera: the C detector runs without the GIL (ctypes), so the two
        # images of a pair are searched at once on two cores
        self._pool = ThreadPoolExecutor(len(cameras) - 1, "viman-detect") if len(cameras) > 1 else None
        self.tracker = Tracker(tracker)
        self.max_rms_px = max_rms_px
        self.unknown_total = 0

    def configure(self, options: DetectorOptions) -> DetectorOptions:
        options = options.validated()
        for d in self.detectors.values():
            d.configure(options)
        self.options = options
        return options

    def detect(self, images: dict[str, np.ndarray]) -> dict[str, list[TagDetection]]:
        """Every camera's detections, the cameras searched in parallel (the first in this thread)."""
        first, *rest = self.cameras
        futures = {c: self._pool.submit(self.detectors[c].detect, images[c]) for c in rest}
        out = {first: self.detectors[first].detect(images[first])}
        out.update({c: f.result() for c, f in futures.items()})
        return out

    def process(
        self,
        stamp_ns: int,
        images: dict[str, np.ndarray],
        cals: dict[str, Calibration],
        pan_rad: float,
        tilt_rad: float,
    ) -> FrameResult:
        """Detect, fit and track one synchronised set of images (``images[camera]`` RGB or grey)."""
        T_world_head = self.robot.T_world_head(pan_rad, tilt_rad)
        T_head_world = invert(T_world_head)
        for c in self.cameras:
            img, cal = images[c], cals[c]
            if img.shape[0] != cal.height or img.shape[1] != cal.width:
                raise ValueError(
                    f"{c} image is {img.shape[1]}x{img.shape[0]}, its calibration {cal.width}x{cal.height}"
                )
        found = self.detect(images)
        dets = {c: [d for d in found[c] if d.family == self.options.family] for c in self.cameras}
        views = [make_view(cals[c], dets[c]) for c in self.cameras]
        priors = {oid: T_head_world @ tr.T_world_object for oid, tr in self.tracker.tracks.items()}
        estimates, unknown = estimate_objects(views, self.catalogue, priors, self.max_rms_px)
        self.unknown_total += unknown
        res = FrameResult(stamp_ns, dets, estimates, T_world_head, unknown)
        for e in estimates:
            T_world_object = T_world_head @ e.T_head_object
            res.T_world_objects[e.object_id] = T_world_object
            self.tracker.update(
                stamp_ns, e.object_id, e.name, T_world_object, measurement_quality(e.rms_px, e.stereo), e.tags_seen
            )
        return res
