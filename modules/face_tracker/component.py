"""The face_tracker component: the robot's stereo images + joint state -> each declared person's
``HeadPose`` and ``PersonsPresent``, as mocap_client publishes them, from the faces (no cap).

The shell only wires codels to ports: ``camera`` (messages -> checked calibrations), ``joints``
(the neck at the image's stamp), ``pipeline`` (crops, detection, mesh, pose; stereo where both
cameras see the face), ``tracker`` (faces to persons by position; stale poses with their reason).
Bad input (a wrong-size image, a bad calibration, no joint state at the image's time) is rejected
with a message saying what; the component keeps running.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np
from shared_attention.interfaces.components import FACE_TRACKER
from shared_attention.interfaces.messages import (
    CameraImages,
    HeadPose,
    PersonsPresent,
    Pose,
    StereoImages,
    persons_present,
)
from shared_attention.modules.face_tracker import head_pose as hp
from shared_attention.modules.face_tracker.camera import Camera, CameraError, from_camera_info, load_camera
from shared_attention.modules.face_tracker.head_pose import FaceModel
from shared_attention.modules.face_tracker.joints import NeckAt
from shared_attention.modules.face_tracker.networks import FaceNetworks
from shared_attention.modules.face_tracker.pipeline import CameraTracking, PlacedCamera, observations
from shared_attention.modules.face_tracker.sources import check_source, frames
from shared_attention.modules.face_tracker.tracker import FaceTracker, Observation, PersonOutput, merge_views
from shared_attention.runtime.component import ComponentShell
from shared_attention.runtime.config_error import ConfigError
from shared_attention.scene.joints import neck_joints
from shared_attention.scene.robot import PersonCamera
from shared_attention.scene.transforms import pose_from_T

#: PersonsPresent goes out on every change and at least this often (s)
HEARTBEAT_S = 0.5
CHANNELS = {"mono8": 1, "rgb8": 3, "bgr8": 3}


@dataclass
class Frame:
    """One instant's looking as its images come: the tracks' predictions at its start (person ->
    (T_world_head, face model, p_head_eyes)), the faces observed so far, the cameras looked in."""

    stamp_ns: int
    predicted: dict[str, tuple]
    obs: list[Observation] = field(default_factory=list)
    used: set[str] = field(default_factory=set)


def image_rgb(img, where: str) -> np.ndarray:
    """An ``Image`` message as (H, W, 3) RGB uint8; ``ValueError`` naming ``where`` when malformed."""
    c = CHANNELS.get(img.encoding)
    if c is None:
        raise ValueError(f"{where}: unsupported encoding {img.encoding!r} (supported: {', '.join(CHANNELS)})")
    if len(img.data) != img.width * img.height * c:
        raise ValueError(f"{where}: {len(img.data)} bytes, {img.width}x{img.height} {img.encoding} needs more or less")
    a = np.frombuffer(img.data, np.uint8).reshape(img.height, img.width, c)
    if c == 1:
        return np.repeat(a, 3, axis=2)
    return np.ascontiguousarray(a[:, :, ::-1]) if img.encoding == "bgr8" else a


def head_pose_message(stamp_ns: int, o: PersonOutput, p_head_eyes: np.ndarray) -> HeadPose:
    """The output as mocap_client's message: the gaze is the head's X axis from the eyes; ``rms_mm``
    carries the position's 1-sigma error and ``markers_used`` 0 (no markers)."""
    T = o.T_world_head
    pos, q = pose_from_T(T)
    eyes = T[:3, :3] @ p_head_eyes + T[:3, 3]
    return HeadPose(
        stamp_ns=int(stamp_ns),
        person=o.person,
        T_world_head=Pose(pos, q),
        gaze_origin_m=tuple(float(x) for x in eyes),
        gaze_dir=tuple(float(x) for x in T[:3, 0]),
        rms_mm=float(o.err_m * 1e3) if np.isfinite(o.err_m) else 0.0,
        markers_used=0,
        stale=o.stale,
        age_s=float(o.age_s),
        stale_reason=o.reason,
    )


def fixed_cameras(
    declared: dict[str, PersonCamera], T_world_base: np.ndarray, images: list
) -> tuple[dict[str, tuple[PlacedCamera, np.ndarray]], list[str]]:
    """The person cameras' ``Image`` messages as placed cameras (their pose in the world from the
    knowledge) with RGB arrays, and one error per image refused (an undeclared camera, a size
    other than the declared one, a malformed image)."""
    out, errors = {}, []
    for img in images:
        pc = declared.get(img.camera)
        if pc is None:
            errors.append(f"image of {img.camera!r}: no such person camera in the knowledge")
            continue
        try:
            a = image_rgb(img, f"person camera {img.camera}")
        except ValueError as e:
            errors.append(str(e))
            continue
        if (a.shape[1], a.shape[0]) != (pc.width, pc.height):
            errors.append(f"{img.camera} is {a.shape[1]}x{a.shape[0]}, declared {pc.width}x{pc.height}")
            continue
        cam = Camera(pc.name, pc.width, pc.height, pc.K, np.asarray(pc.D, float), pc.T_mount_camera)
        out[pc.name] = (PlacedCamera(cam, pc.T_world_camera(T_world_base)), a)
    return out, errors


class FaceTrackerShell(ComponentShell):
    declaration = FACE_TRACKER

    def setup(self) -> None:
        a = self.args
        self.nets = FaceNetworks(a.detector)
        self.persons = {p.name: p for p in self.knowledge.persons}
        self.models = {p.name: FaceModel.for_person(p.p_head_eyes) for p in self.knowledge.persons}
        self.tracker = FaceTracker({p.name: p.T_world_head_nominal() for p in self.knowledge.persons})
        self.neck = NeckAt()
        self.tracking: dict[str, CameraTracking] = {}  # per camera: the faces meshed in its last frame
        self.lock = threading.Lock()
        self._last_msg: StereoImages | None = None
        self._last_pc: CameraImages | None = None
        self._waiting: Frame | None = None  # the person cameras looked in, the pair to come
        self._done_ns = 0  # the stamp of the last instant finished
        self._last_presence_ns = 0
        self._frames = 0
        # the person cameras (fixed to the base or the world): the head's pair looks only for the
        # persons they do not see usably this frame
        self.fixed = {c.name: c for c in self.knowledge.person_cameras}
        self._used: set[str] = set()  # the cameras looked in last frame
        self.info["person_cameras"] = ", ".join(f"{c.name} ({c.mount})" for c in self.fixed.values()) or "none"
        self.info["model"] = f"MediaPipe BlazeFace ({a.detector} range) + face mesh, LiteRT"
        self.source_camera, self.source_kind = None, ""
        if a.source:
            if not a.source_calib:
                raise ConfigError("--source needs --source-calib (the camera's camera_info YAML with T_head_camera)")
            try:
                self.source_kind = check_source(a.source)
                self.source_camera = load_camera(a.source_calib)
            except (ValueError, CameraError) as e:
                raise ConfigError(f"--source: {e}") from None
            if self.source_camera.T_mount_camera is None:
                raise ConfigError(f"--source-calib {a.source_calib}: no T_head_camera (the camera on the head)")

    def _update_neck(self) -> None:
        for js in self.drain("joint_state"):
            try:
                q, _ = neck_joints(js)
                self.neck.add(js.stamp_ns, np.asarray(q[:2], float))
            except ValueError as e:
                self.reject("joint_state", str(e))

    def _joints_at(self, stamp_ns: int) -> tuple[float, float] | None:
        try:
            q = self.neck.at(stamp_ns)
            return float(q[0]), float(q[1])
        except LookupError as e:
            if self.args.fixed_joints is not None:
                return float(self.args.fixed_joints[0]), float(self.args.fixed_joints[1])
            self.reject("stereo", f"cannot place the cameras: {e}")
            return None

    def task_track(self) -> None:
        """Each instant's images as they come: the person cameras' first (the simulator sends them
        before the pair), the persons they see usably published at once; the head's pair, when it
        comes, only for the others (or for everyone where there are no person cameras)."""
        self._update_neck()
        pc: CameraImages | None = self.latest("person_cameras") if self.fixed else None
        if pc is not None and pc is not self._last_pc:
            self._last_pc = pc
            self._on_person_cameras(pc)
        msg: StereoImages | None = self.latest("stereo")
        if msg is not None and msg is not self._last_msg:
            self._last_msg = msg
            self._on_pair(msg)

    def _on_person_cameras(self, msg: CameraImages) -> None:
        fixed, errors = fixed_cameras(self.fixed, self.knowledge.robot.T_world_base, msg.images)
        for e in errors:
            self.reject("person_cameras", e)
        with self.lock:
            if msg.stamp_ns <= self._done_ns:
                return  # its instant was finished already (its pair came first)
            self._close_open()
            frame = self._open(msg.stamp_ns)
            self._look(frame, {n: pc for n, (pc, _) in fixed.items()}, {n: a for n, (_, a) in fixed.items()}, None)
            if self._missing(frame):
                self._waiting = frame  # the pair of the same instant looks for the others
            else:
                self._finish(frame)

    def _on_pair(self, msg: StereoImages) -> None:
        with self.lock:
            waiting = self._waiting if self._waiting is not None and self._waiting.stamp_ns == msg.stamp_ns else None
            if waiting is None and msg.stamp_ns <= self._done_ns:
                return  # the person cameras saw everyone at this instant
            if waiting is None and self._waiting is not None and msg.stamp_ns < self._waiting.stamp_ns:
                return  # a pair older than the instant being looked at: late, left out
        placed = None
        joints = self._joints_at(msg.stamp_ns)
        if joints is not None:
            try:
                placed = self._placed(msg, joints)
            except ValueError as e:
                self.reject("stereo", str(e))
        with self.lock:
            if placed is None:
                self._close_open()
                return
            if waiting is None or self._waiting is not waiting:
                self._close_open()
                waiting = self._open(msg.stamp_ns)
            self._waiting = None
            self._look(waiting, *placed, ("left", "right") if self.args.stereo_fit else None)
            self._finish(waiting)

    def task_source(self) -> None:
        """One camera's frames (the source), placed by the neck at each frame's stamp."""
        cam = self.source_camera
        if cam is None:
            self.stopping.wait()
            return
        live = self.source_kind == "device"
        try:
            for stamp_ns, image in frames(
                self.args.source, self.args.source_rate, self.clock.now_ns(), self.clock.now_ns
            ):
                if self.stopping.is_set():
                    return
                self._update_neck()
                joints = self._joints_at(stamp_ns)
                if joints is not None and (image.shape[1], image.shape[0]) == (cam.width, cam.height):
                    placed = PlacedCamera(cam, self.knowledge.robot.T_world_head(*joints) @ cam.T_mount_camera)
                    with self.lock:
                        self._track(stamp_ns, {cam.name: placed}, {cam.name: image})
                elif joints is not None:
                    self.reject(
                        "stereo",
                        f"source frame {image.shape[1]}x{image.shape[0]}, its calibration {cam.width}x{cam.height}",
                    )
                if not live:
                    self.stopping.wait(1.0 / self.args.source_rate)
        except ValueError as e:
            self.log.error("source: %s", e)
            self.info["source"] = f"error: {e}"
            return
        self.info["source"] = "ended"

    def _placed(self, msg: StereoImages, joints: tuple[float, float]):
        T_world_head = self.knowledge.robot.T_world_head(*joints)
        cams, images = {}, {}
        for side, img, info in (("left", msg.left, msg.left_info), ("right", msg.right, msg.right_info)):
            cam = from_camera_info(info)
            a = image_rgb(img, f"{side} image")
            if (a.shape[1], a.shape[0]) != (cam.width, cam.height):
                raise ValueError(f"{side} image is {a.shape[1]}x{a.shape[0]}, its calibration {cam.width}x{cam.height}")
            cams[side] = PlacedCamera(cam, T_world_head @ cam.T_mount_camera)
            images[side] = a
        return cams, images

    def _track(
        self,
        stamp_ns: int,
        cams: dict[str, PlacedCamera],
        images: dict[str, np.ndarray],
        fixed: dict[str, tuple[PlacedCamera, np.ndarray]] | None = None,
    ) -> None:
        """One instant with all its images at hand: the person cameras first (fixed, a longer lens:
        the face larger and always in view), then the head's pair for the persons they do not see
        usably."""
        self._close_open()
        frame = self._open(stamp_ns)
        if fixed:
            self._look(frame, {n: pc for n, (pc, _) in fixed.items()}, {n: a for n, (_, a) in fixed.items()}, None)
        self._look(frame, cams, images, ("left", "right") if self.args.stereo_fit else None)
        self._finish(frame)

    def _open(self, stamp_ns: int) -> Frame:
        predicted = {
            n: (t.predicted(), self.models[n], self.persons[n].p_head_eyes) for n, t in self.tracker.tracks.items()
        }
        return Frame(stamp_ns, predicted)

    def _missing(self, frame: Frame) -> list[tuple]:
        """The predictions of the persons no usable observation of the frame covers yet."""
        covered = self.tracker.covered(frame.obs)
        return [frame.predicted[n] for n in frame.predicted if n not in covered]

    def _look(
        self,
        frame: Frame,
        placed: dict[str, PlacedCamera],
        images: dict[str, np.ndarray],
        stereo: tuple[str, str] | None,
    ) -> None:
        """Look for the persons still missing in one group of cameras (a camera not looked in last
        frame starts its tracking afresh: its face crops are old)."""
        missing = self._missing(frame)
        if not missing or not placed:
            return
        per_camera = {}
        for name in placed:
            if name not in self._used:
                self.tracking[name] = CameraTracking()
            per_camera[name] = self.tracking[name].faces(self.nets, images[name], placed[name], missing)
            frame.used.add(name)
        frame.obs = merge_views(frame.obs + observations(per_camera, placed, stereo))

    def _close_open(self) -> None:
        """A frame still waiting for its pair when a later instant comes: finished with what it has."""
        if self._waiting is not None:
            frame, self._waiting = self._waiting, None
            self._finish(frame)

    def _finish(self, frame: Frame) -> None:
        stamp_ns = frame.stamp_ns
        self._used = frame.used
        self._done_ns = max(self._done_ns, stamp_ns)
        outs, changed = self.tracker.update(stamp_ns, frame.obs)
        for o in outs:
            self.publish("head_pose", head_pose_message(stamp_ns, o, self.persons[o.person].p_head_eyes))
        if changed or stamp_ns - self._last_presence_ns >= HEARTBEAT_S * 1e9:
            self._last_presence_ns = stamp_ns
            self.publish("persons", self._presence(stamp_ns))
        self._frames += 1
        self.info["frames"] = str(self._frames)
        self.info["faces"] = str(len(frame.obs))
        self.info["unknown_faces"] = str(self.tracker.unknown_faces)

    def _presence(self, stamp_ns: int) -> PersonsPresent:
        return persons_present(stamp_ns, self.tracker.tracks.values())

    # --- services ----------------------------------------------------------------------------------

    def srv_max_yaw_deg(self, value: float | None) -> float:
        if value is not None:
            hp.MAX_YAW_DEG = float(value)
        return hp.MAX_YAW_DEG

    def srv_min_face_px(self, value: float | None) -> float:
        if value is not None:
            hp.MIN_FACE_PX = float(value)
        return hp.MIN_FACE_PX
