"""The ViMan component: stereo images + joint state -> tracked object poses in the world.

The shell only wires codels to ports: ``frames`` (messages -> checked arrays), ``joint_history``
(neck angles at the image's time), ``pipeline`` (detect, fit, place, track). Bad input (empty,
truncated or wrong-size images, a bad calibration, no joint state at the image's time) is
rejected with a message saying what and where; the component keeps running.
"""

from __future__ import annotations

import math
import threading

import cv2
import numpy as np
import rerun as rr  # already loaded by the shell (runtime/component.py): no cost at import
from shared_attention.interfaces.components import VIMAN
from shared_attention.interfaces.messages import ObjectPose, ObjectPoses, Pose, StereoImages
from shared_attention.modules.viman.detect import DetectorOptions
from shared_attention.modules.viman.frames import add_joint_state, stereo_arrays
from shared_attention.modules.viman.joint_history import JointHistory
from shared_attention.modules.viman.object_mesh import object_mesh
from shared_attention.modules.viman.pipeline import FrameResult, StereoPipeline
from shared_attention.modules.viman.sources import open_source
from shared_attention.runtime.component import ComponentShell
from shared_attention.runtime.config_error import ConfigError
from shared_attention.runtime.recording import ImageRate, image_archetype
from shared_attention.scene.calibration import Calibration, CalibrationError, load_calibration
from shared_attention.scene.transforms import pose_from_T

#: an object's pose goes to rerun again once it moved this far (m), turned this far (rad), or its
#: confidence changed this much: a still object costs no log a frame (one ``Transform3D`` log costs
#: ~80 us; the tracked objects at 15 Hz took ~1-2 % of a core), and the viewer keeps the last pose
RR_MOVE_M = 0.002
RR_TURN_RAD = math.radians(0.5)
RR_CONFIDENCE_STEP = 0.02
#: the JPEG quality of the logged images (runtime/recording.py's ``image_archetype`` default)
JPEG_QUALITY = 75


def pose_news(
    last: tuple[np.ndarray, np.ndarray, float] | None, p_world_m: np.ndarray, q_xyzw: np.ndarray, confidence: float
) -> bool:
    """Whether an object's pose (position (3,) m, unit quaternion (4,) xyzw) and confidence differ
    from ``last`` (the same three, as logged last; None: never logged) by more than the steps above."""
    if last is None:
        return True
    p0, q0, c0 = last
    if abs(confidence - c0) > RR_CONFIDENCE_STEP or float(np.linalg.norm(p_world_m - p0)) > RR_MOVE_M:
        return True
    dot = min(1.0, abs(float(np.dot(q_xyzw, q0))))
    return 2.0 * math.acos(dot) > RR_TURN_RAD


class ViMan(ComponentShell):
    declaration = VIMAN

    def setup(self) -> None:
        a = self.args
        # OpenCV's calls here are small (a grey conversion, a 4-point pose): run them in the calling
        # thread. Its thread pool split each conversion over threads that the other camera's search
        # keeps busy, and the conversion waited ~1.5 ms for them instead of taking 0.05 ms
        cv2.setNumThreads(1)
        options = DetectorOptions(a.family, a.decimate, a.sigma, a.refine_edges).validated()
        self.pipeline = StereoPipeline(self.knowledge.robot, self.knowledge.objects, options)
        self.history = JointHistory(max_gap_s=0.1)
        self.lock = threading.Lock()
        self.overrides: dict[str, Calibration] = {}
        for side, path in (("left", a.left_calib), ("right", a.right_calib)):
            if path:
                try:
                    self.overrides[side] = load_calibration(path, require_mount=True)
                except CalibrationError as e:
                    self.log.error("calibration ignored: %s", e)
                    self.info[f"{side}_calib"] = f"error: {e}"
        self._last_msg: StereoImages | None = None
        self._cals: dict[str, tuple] = {}  # camera -> (CameraInfo, Calibration) of the last pair
        self._frames = 0
        self._logged_meshes = False
        self._logged_poses: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}  # name -> as logged last
        self.images = ImageRate.from_args(a)  # which images go to rerun (runtime/recording.py)
        self.info["detector"] = str(options.to_dict())
        self.ros = self._ros_input() if a.robot == "ros2" else None

    def _ros_input(self):
        """``--robot ros2``: the images, CameraInfo and joint states of a ROS 2 robot (ros2_input.py)."""
        from shared_attention.modules.viman.ros2_input import RosStereoInput
        from shared_attention.runtime import ros2_codec, ros2_wire

        a = self.args
        try:
            ros = RosStereoInput(
                self.session,
                ros2_wire.domain_of(a.ros_domain),
                self.knowledge.robot,
                self.clock.now_ns,
                lambda port, kind, detail: self.reject(port, detail, kind),
                lambda: self.wake("detect"),
                camera_prefix=a.ros_cameras,
                compressed=a.ros_compressed,
                ros_joints=ros2_codec.ros_joint_names(a.ros_joints),
                use_sim_time=a.use_sim_time,
                frames_from=a.frames_from,
            )
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.info["robot"] = "ros2: " + ", ".join(ros.topics)
        return ros

    def teardown(self) -> None:
        if self.ros is not None:
            self.ros.close()

    # --- inputs ------------------------------------------------------------------------------------

    def _update_history(self) -> None:
        for js in self.drain("joint_state") if self.ros is None else self.ros.drain_joints():
            try:
                add_joint_state(self.history, js)
            except ValueError as e:
                self.reject("joint_state", str(e))

    def _joints_at(self, stamp_ns: int) -> tuple[float, float] | None:
        try:
            q = self.history.at(stamp_ns)
            return float(q[0]), float(q[1])
        except LookupError as e:
            if self.args.fixed_joints is not None:
                return float(self.args.fixed_joints[0]), float(self.args.fixed_joints[1])
            self.reject("stereo", f"cannot place the cameras: {e}")
            return None

    # --- tasks -------------------------------------------------------------------------------------

    def task_detect(self) -> None:
        msg, T_world_head = (self.latest("stereo"), None) if self.ros is None else self.ros.latest()  # tf's or None
        self._update_history()
        if msg is None or msg is self._last_msg:  # identity, not seq: raw publishers all send seq 0
            return
        self._last_msg = msg
        try:
            images, cals = stereo_arrays(msg, self.overrides, self._cals)
        except ValueError as e:
            self.reject("stereo", str(e))
            return
        joints = self._joints_at(msg.stamp_ns)
        if joints is not None:
            self._process(msg.stamp_ns, images, cals, joints, T_world_head)

    def task_source(self) -> None:
        a = self.args
        if not a.left_source:
            self.stopping.wait()
            return
        if not a.right_source or set(self.overrides) != {"left", "right"}:
            self.log.error(
                "an external source needs --left-source, --right-source and valid --left-calib, --right-calib"
            )
            self.stopping.wait()
            return
        try:
            left = open_source(a.left_source, a.source_rate, self.clock.now_ns)
            right = open_source(a.right_source, a.source_rate, self.clock.now_ns)
        except ValueError as e:
            self.log.error("source: %s", e)
            self.info["source"] = f"error: {e}"
            self.stopping.wait()
            return
        start = self.clock.now_ns()  # file and folder frames from here, on the (corrected) clock
        period = 1.0 / a.source_rate
        for (t_l, img_l), (_t_r, img_r) in zip(left.frames(start), right.frames(start), strict=False):
            if self.stopping.is_set():
                return
            self._update_history()
            joints = self._joints_at(t_l)
            if joints is not None:
                try:
                    self._process(t_l, {"left": img_l, "right": img_r}, self.overrides, joints)
                except ValueError as e:
                    self.reject("stereo", f"source frame: {e}")
            if not getattr(left, "is_device", False):
                self.stopping.wait(period)
        self.info["source"] = "ended"

    def _process(
        self,
        stamp_ns: int,
        images: dict[str, np.ndarray],
        cals: dict[str, Calibration],
        joints: tuple[float, float],
        T_world_head: np.ndarray | None = None,
    ) -> None:
        with self.lock:
            try:
                res = self.pipeline.process(stamp_ns, images, cals, *joints, T_world_head=T_world_head)
            except ValueError as e:
                self.reject("stereo", str(e))
                return
            snapshot = self.pipeline.tracker.snapshot(stamp_ns)
        objects = [
            ObjectPose(
                object_id=t.object_id,
                name=t.name,
                T_world_object=Pose(*pose_from_T(t.T_world_object)),
                last_seen_ns=t.last_seen_ns,
                confidence=round(c, 4),
                tags_seen=t.tags_seen if t.last_seen_ns == stamp_ns else 0,
            )
            for t, c in snapshot
        ]
        self.publish("objects", ObjectPoses(stamp_ns=stamp_ns, objects=objects, unknown_tags=res.unknown_tags))
        self._frames += 1
        self.info["frames"] = str(self._frames)
        self.info["unknown_tags"] = str(self.pipeline.unknown_total)
        self.info["searches"] = ", ".join(f"{k} {v}" for k, v in self.pipeline.searches.items())  # per image
        try:
            self._log_rerun(res, images)
        except Exception as e:  # rerun must never stop perception
            self.log.warning("rerun logging failed: %s", e)

    def _log_rerun(self, res: FrameResult, images: dict[str, np.ndarray]) -> None:
        rec = self.rr
        if rec is None:
            return
        timed = False  # the recording's time set once, and only for a pair that logs something

        def at_stamp() -> None:
            nonlocal timed
            if not timed:
                self.log_time(res.stamp_ns)
                timed = True

        if not self._logged_meshes:
            for o in self.knowledge.objects:
                vertices, faces = object_mesh(o)  # not o.mesh(): trimesh is 57 MB of this process
                rec.log(
                    f"world/viman/objects/{o.name}/mesh",
                    rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces, albedo_factor=[*o.colour, 0.6]),
                    static=True,
                )
            self._logged_meshes = True
        for side, img in images.items():
            if self.images.due(side, res.stamp_ns):
                at_stamp()
                # the grey image the tags were searched in: its JPEG costs a third of the colour one's
                rec.log(f"viman/{side}", self._image(res.gray.get(side, img)))
                dets = res.detections.get(side, [])
                rec.log(
                    f"viman/{side}/tags",
                    rr.LineStrips2D(
                        [np.vstack([d.corners_px, d.corners_px[:1]]) for d in dets],
                        labels=[str(d.tag_id) for d in dets],
                        colors=[(0, 255, 0)] * len(dets),
                    ),
                )
        for t, c in self.pipeline.tracker.snapshot(res.stamp_ns):
            p, q = (np.asarray(x, dtype=float) for x in pose_from_T(t.T_world_object))
            if not pose_news(self._logged_poses.get(t.name), p, q, float(c)):
                continue
            self._logged_poses[t.name] = (p, q, float(c))
            at_stamp()
            rec.log(f"world/viman/objects/{t.name}", rr.Transform3D(translation=p, quaternion=rr.Quaternion(xyzw=q)))
            self.log_scalar(f"viman/confidence/{t.name}", float(c))

    def _image(self, gray: np.ndarray):
        """The image to log: a JPEG by OpenCV when images are reduced (quality 75, as
        ``image_archetype``'s; a third of the processor of its encoder), else the image itself."""
        if self.images.mode != "reduced":
            return image_archetype(gray, self.images.mode)
        ok, jpeg = cv2.imencode(".jpg", gray, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            return image_archetype(gray, self.images.mode)
        return rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg")

    # --- services ----------------------------------------------------------------------------------

    def srv_detector(
        self, family: str | None, decimate: float | None, sigma: float | None, refine_edges: bool | None
    ) -> dict:
        """Read the detector options (no arguments) or change some of them (validated against the
        contract on the way in)."""
        o = self.pipeline.options
        if all(v is None for v in (family, decimate, sigma, refine_edges)):
            return o.to_dict()
        new = DetectorOptions(
            o.family if family is None else family,
            o.decimate if decimate is None else decimate,
            o.sigma if sigma is None else sigma,
            o.refine_edges if refine_edges is None else refine_edges,
            o.sharpening,
            o.threads,
        ).validated()
        with self.lock:
            self.pipeline.configure(new)
        self.info["detector"] = str(new.to_dict())
        return new.to_dict()

    def srv_objects(self) -> list:
        now = self.clock.now_ns()
        with self.lock:
            snap = self.pipeline.tracker.snapshot(now)
        out = []
        for t, c in snap:
            p, q = pose_from_T(t.T_world_object)
            out.append(
                {
                    "object_id": t.object_id,
                    "name": t.name,
                    "position_m": list(p),
                    "quat_xyzw": list(q),
                    "last_seen_ns": t.last_seen_ns,
                    "age_s": round(t.age_s(now), 3),
                    "confidence": round(c, 4),
                }
            )
        return out
