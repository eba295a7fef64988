"""The simulator's codels, without Zenoh: each sensor and the truth as a call at a given instant.

``SimCore`` holds the world player, the neck plant, the marker synthesiser, the renderer (made
on first use) and the ground-truth oracle, and builds the messages that sim/component.py
publishes. Scenario time is ``(now_ns - start_ns) / 1e9``. The neck plant is guarded by a lock
(the neck, camera and truth tasks run in different threads); the rest is either pure or used by
one task only.
"""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np
from shared_attention.interfaces.messages import (
    CameraImages,
    CameraInfo,
    GroundTruth,
    Image,
    JointCommand,
    JointState,
    MarkerFrame,
    ObjectPose,
    Pose,
    StereoImages,
    TruthWatch,
)
from shared_attention.scene.robot import JOINT_NAMES
from shared_attention.scene.transforms import pose_from_T
from shared_attention.sim import natnet_packets as nn
from shared_attention.sim.expect import Expectations, statements
from shared_attention.sim.gaze_response import GazeResponder, Response, visible_if_looked_at
from shared_attention.sim.markers import MarkerSynth, natnet_frame_persons, natnet_models
from shared_attention.sim.neck import NeckPlant
from shared_attention.sim.player import WorldPlayer, WorldState
from shared_attention.sim.truth import TruthOracle, TruthTick
from shared_attention.sim.world import Scenario


def pose(T: np.ndarray) -> Pose:
    p, q = pose_from_T(T)
    return Pose(p, q)


class SimCore:
    def __init__(
        self,
        scenario: Scenario,
        start_ns: int,
        seed: int | None = None,
        marker_noise_mm: float = 0.5,
        marker_dropout: float = 0.0,
        marker_strays: int = 0,
        image_noise: float = 2.0,
        image_blur: float = 0.5,
        natnet_up_axis: str = "y",
        natnet_cap: str = "markers",
        faces: bool = False,
    ):
        self.scenario, self.knowledge, self.world = scenario, scenario.knowledge, scenario.world
        self.seed = self.world.seed if not seed else seed  # 0 / None: the scenario's own seed
        self.start_ns = start_ns
        self.player = WorldPlayer(self.knowledge, replace(self.world, seed=self.seed))
        self.person = self.knowledge.person(self.world.person)
        self.neck = NeckPlant(self.knowledge.robot.limits, self.world.pan_rad, self.world.tilt_rad)
        self._neck_lock = threading.Lock()
        self._last_neck_ns: int | None = None
        self.markers = MarkerSynth(self.person, marker_noise_mm, marker_dropout, marker_strays, seed=self.seed)
        # every person's cap joins the one cloud: the acting ones' on their heads, the others' at
        # their nominal head pose (the strays come with the scenario's acting person's cap)
        others = [p for p in self.knowledge.persons if p.name != self.person.name]
        self.synths = {self.person.name: self.markers} | {
            p.name: MarkerSynth(p, marker_noise_mm, marker_dropout, 0, seed=self.seed + 1 + i)
            for i, p in enumerate(others)
        }
        self.image_noise, self.image_blur = image_noise, image_blur
        self.faces = faces  # a photographic face on each head (sim/face_texture.py)
        self._renderer = None
        ts = self.world.truth
        self.oracle = TruthOracle(self.knowledge, ts.mu, ts.width, ts.height, ts.dwell_s)
        self.statements = statements(self.player, ts.dwell_s)
        self.expectations = Expectations(self.statements)
        rtg = self.world.responds_to_gaze
        self.responder = GazeResponder(rtg, self.seed) if rtg is not None else None
        self.responses: list[Response] = []
        self.frame_number = 0
        self._last_markers: tuple | None = None  # (now_ns, t_s, entries, points) of the last marker frame
        # NatNet as Motive streams it: its own tick clock (counted from here), Y up by default; the cap
        # as unlabelled markers ("markers": no Motive asset) or as a Motive rigid body ("rigid-body")
        self.natnet_clock = nn.TickClock(nn.SIM_CLOCK_HZ, start_ns)
        self.natnet_up_axis, self.natnet_cap = natnet_up_axis, natnet_cap
        self.markers_occluded_until_ns = 0
        self.camera_paused_until_ns = 0

    # --- time -----------------------------------------------------------------------------------

    def t_s(self, now_ns: int) -> float:
        """Scenario time; held at 0 until the timeline is started (``start``)."""
        return max(0.0, (now_ns - self.start_ns) / 1e9)

    def start(self, now_ns: int) -> None:
        self.start_ns = now_ns

    @property
    def started(self) -> bool:
        return self.start_ns < 2**62

    def state(self, now_ns: int) -> WorldState:
        return self.player.state(self.t_s(now_ns))

    # --- neck -----------------------------------------------------------------------------------

    def command(self, msg: JointCommand) -> str | None:
        with self._neck_lock:
            return self.neck.command(list(msg.names), list(msg.position_rad), list(msg.velocity_rad_s))

    def neck_step(self, now_ns: int) -> JointState:
        with self._neck_lock:
            dt = 0.0 if self._last_neck_ns is None else min(0.05, max(0.0, (now_ns - self._last_neck_ns) / 1e9))
            self._last_neck_ns = now_ns
            self.neck.step(dt, now_ns)
            q, v = self.neck.q.copy(), self.neck.v.copy()
        return JointState(
            stamp_ns=now_ns,
            names=list(JOINT_NAMES),
            position_rad=[float(x) for x in q],
            velocity_rad_s=[float(x) for x in v],
        )

    def joints_at(self, now_ns: int) -> np.ndarray:
        with self._neck_lock:
            return self.neck.position_at(now_ns)

    # --- mocap ----------------------------------------------------------------------------------

    def natnet_model(self) -> bytes:
        """Every person's cap (with ``natnet_cap="rigid-body"``: rigid body k+1 for the knowledge's k-th)."""
        return natnet_models(list(self.knowledge.persons), up_axis=self.natnet_up_axis, cap=self.natnet_cap)

    def marker_frame(self, now_ns: int) -> MarkerFrame:
        """The marker frame: every person's markers in one cloud, unlabelled, shuffled.
        ``occlude_markers`` hides the scenario's acting person's cap."""
        t = self.t_s(now_ns)
        heads = self.player.heads_at(t)  # the world's heads only: the state's objects and gazes are not used
        entries = []
        for p in self.knowledge.persons:
            T_world_head, acting = heads[p.name]
            occluded = p.name == self.person.name and now_ns < self.markers_occluded_until_ns
            # the hands only where the cap has hand markers (without, a frame draws nothing for them)
            hands = acting and bool(p.wrist_markers or p.hand_clusters)
            posture = self.player.posture(t, p.name) if hands else None
            entries.append(
                (p, self.synths[p.name].frame(T_world_head, occluded=occluded, posture=posture), T_world_head)
            )
        self.frame_number += 1
        cloud = [s.unlabelled_m for _, s, _ in entries]
        points = np.vstack(cloud)
        if len(cloud) > 1:
            points = points[self.markers.rng.permutation(len(points))]
        self._last_markers = (now_ns, t, entries, points)
        return MarkerFrame(
            stamp_ns=now_ns, frame_number=self.frame_number, positions_m=list(map(tuple, points.tolist()))
        )

    def natnet_packet(self) -> bytes:
        """The last ``marker_frame`` as a NatNet frame-of-data packet (the same markers, each cap
        also as a rigid body): built only where a NatNet server sends it, after the Zenoh frame
        went out (it costs as much again as the frame)."""
        if self._last_markers is None:
            raise RuntimeError("natnet_packet() before any marker_frame()")
        now_ns, t, entries, points = self._last_markers
        return nn.frame_of_data(
            natnet_frame_persons(
                self.frame_number,
                entries,
                self.natnet_clock.ticks(now_ns),
                t,
                up_axis=self.natnet_up_axis,
                cap=self.natnet_cap,
                cloud_m=points,
            )
        )

    def mocap(self, now_ns: int) -> tuple[MarkerFrame, bytes]:
        """``marker_frame(now_ns)`` and its ``natnet_packet()``."""
        msg = self.marker_frame(now_ns)
        return msg, self.natnet_packet()

    # --- camera ---------------------------------------------------------------------------------

    def camera_infos(self) -> dict[str, CameraInfo]:
        out = {}
        for name, cam in self.knowledge.robot.cameras.items():
            out[name] = CameraInfo(
                camera=name,
                width=cam.width,
                height=cam.height,
                K=tuple(float(x) for x in cam.K.reshape(-1)),
                D=[float(x) for x in cam.D],
                T_head_camera=pose(cam.T_head_camera),
            )
        return out

    def _ensure_renderer(self) -> None:
        if self._renderer is None:
            from shared_attention.sim.camera_render import StereoRenderer  # pyrender: only in the process that renders

            self._renderer = StereoRenderer(
                self.knowledge,
                noise_sigma=self.image_noise,
                blur_px=self.image_blur,
                seed=self.seed,
                faces=self.faces,
            )
            self._infos = self.camera_infos()

    def warm_up(self) -> None:
        """Build the cameras' scene and draw it once (shaders, tag textures), so that the first
        image of the timeline comes on time rather than seconds late. Publishes nothing."""
        self._ensure_renderer()
        st = self.player.state(0.0)
        self._renderer.render_stereo(
            st.T_world_objects,
            self.world.pan_rad,
            self.world.tilt_rad,
            self.player.T_world_heads(st),
            self.player.postures(st),
        )

    def camera(self, now_ns: int) -> StereoImages | None:
        """Both images of the world at ``now_ns`` with the neck as it was then; None while paused."""
        if now_ns < self.camera_paused_until_ns:
            return None
        self._ensure_renderer()
        st = self.state(now_ns)
        pan, tilt = self.joints_at(now_ns)
        left, right = self._renderer.render_stereo(
            st.T_world_objects,
            float(pan),
            float(tilt),
            self.player.T_world_heads(st),
            self.player.postures(st),
        )
        imgs = [
            Image(
                camera=n,
                width=int(a.shape[1]),
                height=int(a.shape[0]),
                encoding="rgb8",
                data=np.ascontiguousarray(a).tobytes(),
            )
            for n, a in (("left", left), ("right", right))
        ]
        return StereoImages(
            stamp_ns=now_ns,
            left=imgs[0],
            right=imgs[1],
            left_info=self._infos["left"],
            right_info=self._infos["right"],
        )

    def person_cameras(self, now_ns: int) -> CameraImages | None:
        """The knowledge's person cameras (fixed to the base or the world) at ``now_ns``, the world
        as the stereo pair sees it then; None while the cameras are paused or none is declared. A
        base camera sits in the body's shell: the body is not drawn in it."""
        cams = self.knowledge.person_cameras
        if now_ns < self.camera_paused_until_ns or not cams:
            return None
        self._ensure_renderer()
        st = self.state(now_ns)
        pan, tilt = self.joints_at(now_ns)
        heads, postures = self.player.T_world_heads(st), self.player.postures(st)
        T_world_base = self.knowledge.robot.T_world_base
        images = []
        for k, cam in enumerate(cams):
            a = self._renderer.render_view(
                (cam.K, cam.width, cam.height),
                cam.T_world_camera(T_world_base),
                st.T_world_objects if k == 0 else None,
                float(pan),
                float(tilt),
                heads,
                postures,
                hide=("robot/body",) if cam.mount == "base" else (),
                sensor=True,
            )
            images.append(
                Image(
                    camera=cam.name,
                    width=int(a.shape[1]),
                    height=int(a.shape[0]),
                    encoding="rgb8",
                    data=np.ascontiguousarray(a).tobytes(),
                )
            )
        return CameraImages(stamp_ns=now_ns, images=images)

    # --- truth ----------------------------------------------------------------------------------

    def truth(self, now_ns: int) -> tuple[GroundTruth, TruthTick, WorldState]:
        """One tick of the truth at ``now_ns`` for the scenario's acting person (``truths``: all)."""
        return self.truths(now_ns)[0]

    def truths(self, now_ns: int) -> list[tuple[GroundTruth, TruthTick, WorldState]]:
        """One tick of the truth at ``now_ns`` (the truth task's period is its clock) for every
        acting person, the scenario's acting one first: the true world seen from each one's true
        eyes, the others' true heads and hands in it, the robot's head at the neck's true angles."""
        world = self.player.state(self.t_s(now_ns))
        pan, tilt = self.joints_at(now_ns)
        objects = [
            ObjectPose(
                object_id=o.object_id,
                name=o.name,
                T_world_object=pose(world.T_world_objects[o.name]),
                last_seen_ns=now_ns,
                confidence=1.0,
                tags_seen=len(o.tags),
            )
            for o in self.knowledge.objects
        ]
        out = []
        worlds: dict[float, WorldState] = {}  # the instants between casts, shared by every person's tick
        for name in world.acting:
            st = world.of(name)
            tick = self.oracle.tick(st, float(pan), float(tilt), self._state_of(name, worlds))
            if self.responder is not None and name == self.person.name:
                n = len(self.responses)
                self._respond(st, float(pan), float(tilt))
                if len(self.responses) != n:
                    worlds.clear()  # the person's plan changed: the next ticks see it
            out.append((self._truth_msg(now_ns, st, tick, objects), tick, st))
        return out

    def _state_of(self, person: str, worlds: dict[float, WorldState] | None = None):
        """The true world at a time as ``person`` acts in it (the truth's steps between ray casts),
        each instant's world computed once in ``worlds`` for all the persons judged at one tick."""

        def world_at(t_s: float) -> WorldState:
            w = worlds.get(t_s) if worlds is not None else None
            if w is None:
                w = self.player.state(t_s)
                if worlds is not None:
                    worlds[t_s] = w
            return w.of(person)

        return world_at

    def _truth_msg(self, now_ns: int, st: WorldState, tick: TruthTick, objects: list[ObjectPose]) -> GroundTruth:
        expect = self.expectations.at(st.person, st.t_s)
        return GroundTruth(
            stamp_ns=now_ns,
            person=st.person,
            T_world_head=pose(st.T_world_head),
            objects=objects,
            attended=tick.attended,
            phase=st.phase,
            looking_at=st.looking_at,
            instant=tick.instant,
            t_s=st.t_s,
            watch=[
                TruthWatch(
                    name=w.name, watch=w.watch, pr_visible=w.pr_visible, pr_desired=w.pr_desired, angle_rad=w.angle_rad
                )
                for w in tick.watches
            ],
            expect="?" if expect is None else expect,
            robot_watch=tick.robot_watch,
            robot_hidden=tick.robot_hidden,
            attended_between=list(tick.attended_between),
        )

    def visible_if_looked_at(self, st: WorldState, name: str, pan_rad: float, tilt_rad: float) -> bool:
        return visible_if_looked_at(self.oracle, self.person, st, name, pan_rad, tilt_rad)

    def _respond(self, st: WorldState, pan_rad: float, tilt_rad: float) -> None:
        """The person's response to a referential gaze of the robot (``responds_to_gaze``)."""
        T_view = self.knowledge.robot.T_world_view(pan_rad, tilt_rad)
        p_eyes = (st.T_world_head @ np.append(self.person.p_head_eyes, 1.0))[:3]
        objects = {n: T[:3, 3] for n, T in st.T_world_objects.items()}
        r = self.responder.update(
            st.t_s,
            T_view[:3, 3],
            T_view[:3, 2],
            p_eyes,
            objects,
            lambda n: self.visible_if_looked_at(st, n, pan_rad, tilt_rad),
        )
        if r is None:
            return
        self.responses.append(r)
        if r.target:
            self.player.respond(r.start_s, r.target, self.world.responds_to_gaze.hold_s, 1000 + len(self.responses))

    # --- faults ---------------------------------------------------------------------------------

    def occlude_markers(self, now_ns: int, duration_s: float) -> None:
        self.markers_occluded_until_ns = now_ns + int(duration_s * 1e9)

    def pause_camera(self, now_ns: int, duration_s: float) -> None:
        self.camera_paused_until_ns = now_ns + int(duration_s * 1e9)

    def describe(self, now_ns: int) -> dict:
        return {
            "name": self.scenario.name,
            "description": self.scenario.description,
            "file": self.scenario.file,
            "duration_s": self.world.duration_s,
            "seed": self.seed,
            "t_s": self.t_s(now_ns),
            "person": self.world.person,
            "persons": list(self.player.acting),
            "objects": [o.name for o in self.knowledge.objects],
            "gazes": [
                {
                    "at_s": g.at_s,
                    "look_at": g.target_name,
                    "hold_s": g.hold_s,
                    "expect": g.expect,
                    "offset_deg": list(g.offset_deg),
                    "person": g.person or self.world.person,
                }
                for g in self.world.gazes
            ],
            "expect": [
                {"person": s.person, "from_s": s.from_s, "to_s": s.to_s, "attended": s.attended, "source": s.source}
                for s in self.statements
            ],
        }
