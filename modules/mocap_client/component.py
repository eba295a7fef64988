"""The mocap_client component shell: marker source -> tracker codels -> ``head_pose`` port.

Sources (``--source``): ``zenoh`` (the simulator's ``markers`` in port, default: each frame tracked in
the port's callback), ``natnet``,
``motioncapture`` (libmotioncapture rigid bodies) or ``c3d`` (a recording, ``--c3d-rate recorded|fast``).
The non-Zenoh sources run in the ``source`` task, which reconnects on its own and never blocks the
services. One cap per person of the scenario (its knowledge), replaced by the
``calibrate`` activity. A frame's head poses go out before anything of it is logged to rerun
(every ``--rr-every``th frame; its cloud and poses sent as columns once a second, rr_columns.py):
the recording is off the marker-to-head-target path. Every ``FACES_PERIOD_S`` a frame's head poses
also go out on the ``faces`` port, for the readers that need faces, not every frame.
"""

from __future__ import annotations

import threading
import time

import msgspec
import numpy as np
import rerun as rr  # already loaded by the shell (runtime/component.py): no cost at import
from shared_attention.interfaces.components import MOCAP_CLIENT
from shared_attention.interfaces.messages import MarkerFrame
from shared_attention.modules.mocap_client.cap_model import CapModelError, calibrate_looking_at, from_person
from shared_attention.modules.mocap_client.head_pose import head_pose_message, persons_present_message
from shared_attention.modules.mocap_client.identify import MAX_SEARCH_POINTS
from shared_attention.modules.mocap_client.presence import Presence
from shared_attention.modules.mocap_client.rr_columns import FrameColumns, head_path, warm_up
from shared_attention.modules.mocap_client.sources.frame import SourceFrame
from shared_attention.modules.mocap_client.tracker import MultiTracker, TrackerConfig, TrackOutput, clean_points
from shared_attention.modules.mocap_client.wrists import hand_trackers
from shared_attention.runtime.component import ComponentShell, ServiceError
from shared_attention.runtime.config_error import ConfigError
from shared_attention.runtime.recording import log_every

#: A head outside this height range (m above the floor) is worth a warning: usually a wrong up axis.
HEAD_Z_RANGE_M = (0.3, 2.5)
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")
#: Frames with rigid bodies but never the one ``--rigid-body`` names before it is worth a warning.
RB_MISSING_WARN_FRAMES = 120
#: The ``faces`` port's period (s of frame stamps): a frame's head poses go out there too when this
#: long has passed since the last that did (less half a 120 Hz frame's jitter). A reader that wants
#: the faces, not every frame (attention_behaviour's eye contact takes one every 0.1 s), receives a
#: twelfth of the messages: each one costs its receiver's Zenoh threads a wake-up, the sender a link.
FACES_PERIOD_S = 0.1
_FACES_PERIOD_NS = int((FACES_PERIOD_S - 0.004) * 1e9)


def rigid_body_name(spec: str, bodies: dict, ids: dict[int, str]) -> str | None:
    """The rigid body that ``--rigid-body PERSON=spec`` names: by name first, else by id."""
    if spec in bodies:
        return spec
    try:
        name = ids.get(int(spec))
    except ValueError:
        return None
    return name if name in bodies else None


class MocapClient(ComponentShell):
    declaration = MOCAP_CLIENT

    @classmethod
    def preload(cls) -> None:
        warm_up()  # rerun's column API loaded once, in the fork server: not at the first send

    def setup(self) -> None:
        self._lock = threading.Lock()
        self._frames = 0
        self.config = TrackerConfig()
        self.caps = {p.name: from_person(p) for p in self.knowledge.persons}
        self.src = None
        if self.args.source == "c3d":
            self.src = self._c3d_source()  # a bad file or marker is a configuration error: exit 2
            if self.args.c3d_markers:
                self.caps = {self.knowledge.persons[0].name: self._c3d_cap()}
        self.tracker = MultiTracker(list(self.caps.values()), self.config)
        self.presence = Presence(list(self.caps))
        self.wrists, self.clusters = hand_trackers(self.knowledge.persons, self.caps)
        self.bodies = {}
        for spec in self.args.rigid_body:
            person, _, body = spec.partition("=")
            if not body or person not in self.caps:
                raise ConfigError(
                    f"--rigid-body {spec!r}: expected PERSON=BODY (name or id) with PERSON one "
                    f"of {', '.join(self.caps)}"
                )
            self.bodies[person] = body
        self._warned: set[str] = set()
        self._rb_missing: dict[str, int] = {}
        self._rb_found: set[str] = set()
        self._recent: list[SourceFrame] = []
        self.info["source"] = self.args.source
        if self.args.source != "zenoh":
            self.unwire("markers")  # the simulator then skips its marker puts (nobody else reads them)
        self.info["persons"] = ",".join(self.caps)
        self._axes_logged: set[str] = set()  # persons whose head axes (static) are in the recording
        self._rr_frames = FrameColumns()
        self._faces_ns: int | None = None  # the stamp of the last frame sent on the faces port

    def _c3d_source(self):
        from shared_attention.modules.mocap_client.sources.c3d import C3DError, C3DSource

        a = self.args
        if not a.c3d:
            raise ConfigError("--source c3d needs --c3d FILE")
        markers = a.c3d_markers.split(",") if a.c3d_markers else None
        try:
            src = C3DSource(
                a.c3d,
                markers,
                realtime=a.c3d_rate == "recorded",
                up_axis=a.up_axis,
                head_markers=markers,
                now_ns=self.clock.now_ns,
            )
        except (C3DError, OSError) as e:
            raise ConfigError(str(e)) from None
        rec = src.rec
        if rec.truncated and not a.c3d_allow_truncated:
            raise ConfigError(
                f"{rec.path}: truncated: {rec.n_frames} of {rec.frames_declared} frames read "
                f"(--c3d-allow-truncated replays what is there)"
            )
        for w in rec.warnings:
            self.log.warning("%s", w)
        return src

    def _c3d_cap(self):
        """A recording's own cap model (see cli.py) for the scenario's first person."""
        from shared_attention.modules.mocap_client.recording_cap import calibrate_from_recording, front_back

        a = self.args
        markers = a.c3d_markers.split(",")
        try:
            f, b = front_back(
                markers, a.c3d_front.split(",") if a.c3d_front else None, a.c3d_back.split(",") if a.c3d_back else None
            )
            return calibrate_from_recording(self.src.points, markers, f, b, self.knowledge.persons[0].name)
        except CapModelError as e:
            raise ConfigError(str(e)) from None

    # --- inputs -------------------------------------------------------------------------------------

    def on_markers(self, msg: MarkerFrame) -> None:
        """A simulator frame tracked in the port's callback thread as it comes: no wake-up of a
        task thread a frame (with the hop, ~1.5 % of a core more at 120 Hz, bench bill)."""
        if self.args.source == "zenoh":  # else another source feeds the tracker: two would double its frames
            self._track(msg)

    def _track(self, msg: MarkerFrame) -> None:
        labels = list(msg.labels) if msg.labels else None
        refused = sum(t.refused for t in self.tracker.trackers.values())
        # the decoded list of (x, y, z) as it is: the tracker reads its floats, no array a frame
        self.process(SourceFrame(msg.stamp_ns, msg.frame_number, msg.positions_m, labels))
        if sum(t.refused for t in self.tracker.trackers.values()) > refused:
            self.reject(
                "markers",
                f"{len(msg.positions_m)} markers: more than {MAX_SEARCH_POINTS} to identify by distances",
                "too_many_markers",
            )

    def task_source(self) -> None:
        a = self.args
        if a.source == "zenoh":
            return
        try:
            if self.src is None:
                self.src = self._make_source()
        except (OSError, ValueError) as e:
            self.info["source_error"] = str(e)
            self.log.error("mocap source %s: %s", a.source, e)
            return
        while not self.stopping.is_set():
            for f in self.src.frames(self.stopping):
                self.process(f)
                self.info["link"] = "up" if self.src.status.get("connected") else "down"
            if a.source == "c3d":
                self.info["link"] = "replay finished"
                return

    def _make_source(self):
        a = self.args
        if a.source == "natnet":
            from shared_attention.modules.mocap_client.sources.natnet import NatNetSource

            return NatNetSource(
                a.natnet_server,
                a.natnet_local,
                a.natnet_multicast,
                command_port=a.natnet_command_port,
                data_port=a.natnet_data_port,
                markers=a.natnet_markers,
                up_axis=a.up_axis or "y",
                now_ns=self.clock.now_ns,
            )
        if a.source == "motioncapture":
            from shared_attention.modules.mocap_client.sources.libmotioncapture import LibMotionCaptureSource

            return LibMotionCaptureSource(a.mc_type, a.mc_host, up_axis=a.up_axis or "z", now_ns=self.clock.now_ns)
        return self._c3d_source()

    # --- the codel call -----------------------------------------------------------------------------

    def process(self, f: SourceFrame) -> None:
        with self._lock:
            outs = self.tracker.step(f.stamp_ns, f.positions_m, f.labels)
            self._recent.append(f)
            del self._recent[:-2]  # the last frame is all calibrate reads: a big cloud is not kept
        by_person = {o.person: o for o in outs}
        for person, spec in self.bodies.items():
            body = rigid_body_name(spec, f.rigid_bodies, f.rigid_body_ids)
            if body is None:
                self._rb_missing[person] = self._rb_missing.get(person, 0) + bool(f.rigid_bodies)
                if self._rb_missing[person] >= RB_MISSING_WARN_FRAMES and person not in self._rb_found:
                    have = ", ".join(f"{n} (id {i})" for i, n in f.rigid_body_ids.items()) or ", ".join(f.rigid_bodies)
                    self._warn_once(
                        f"rb:{spec}",
                        f"--rigid-body {person}={spec}: no rigid body named or "
                        f"numbered {spec!r} in the stream (there are: {have})",
                    )
                continue
            self._rb_found.add(person)
            T = f.rigid_bodies[body]
            if person in self.caps:
                cap = self.caps[person]
                eyes = T[:3, :3] @ cap.p_head_eyes + T[:3, 3]
                by_person[person] = TrackOutput(
                    person, f.stamp_ns, T, eyes, T[:3, 0], f.rigid_body_errors_m.get(body, 0.0) * 1000.0, 0, False, 0.0
                )
        self._frames += 1
        hands = self._hands(f, outs, by_person)
        stamp_ns = int(f.stamp_ns)
        faces = self._faces_ns is None or not 0 <= stamp_ns - self._faces_ns < _FACES_PERIOD_NS
        if faces and by_person:
            self._faces_ns = stamp_ns
        for o in by_person.values():
            z = o.pose_rows[1][2]
            if not o.stale and not HEAD_Z_RANGE_M[0] <= z <= HEAD_Z_RANGE_M[1]:
                self._warn_once(
                    f"z:{o.person}",
                    f"{o.person}'s head is {z:.2f} m above the floor, outside "
                    f"[{HEAD_Z_RANGE_M[0]}, {HEAD_Z_RANGE_M[1]}] m: is the source's up axis right "
                    f"(--up-axis, now {self._up_axis()})? Is the floor at height 0?",
                )
            msg = head_pose_message(o, hands.get(o.person))
            self.publish("head_pose", msg)
            if faces:
                self.publish("faces", msgspec.structs.replace(msg))  # its own header (seq, sent_ns)
        every = log_every(self.args, self.args.rr_every)
        if every > 0 and self._frames % every == 0:  # after every head pose is out: off the loop's path
            self._log_frame(f, by_person)
        with self._lock:
            publish = self.presence.update(int(f.stamp_ns), list(by_person.values()))
        if publish:
            msg = persons_present_message(int(f.stamp_ns), self.presence)
            self.publish("persons", msg)
            self.info["present"] = ",".join(s.person for s in msg.persons if s.tracked)

    def _hands(self, f: SourceFrame, outs, by_person) -> dict:
        """Each person's hand clusters, then wrist markers, among the points that no cap took."""
        if not self.wrists and not self.clusters:
            return {}
        p, valid = clean_points(f.positions_m)
        free = valid.copy()
        for o in outs:
            a = np.asarray(o.assignment, dtype=int)
            free[a[(a >= 0) & (a < len(free))]] = False
        out: dict[str, dict] = {}
        for trackers in (self.clusters, self.wrists):  # clusters first: they take their points
            for person, tr in trackers.items():
                o = by_person.get(person)
                got = tr.step(int(f.stamp_ns), p, free, None if o is None else o.T_world_head[:3, 3])
                out.setdefault(person, {}).update(got)
        return out

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.log.warning("%s", text)
            self.info[f"warning_{len(self._warned)}"] = text

    def _up_axis(self) -> str:
        a = self.args
        if a.up_axis:
            return a.up_axis
        if a.source == "c3d" and self.src is not None:
            return self.src.rec.up_axis
        return {"natnet": "y", "zenoh": "z (our world)"}.get(a.source, "z")

    def _log_frame(self, f: SourceFrame, by_person: dict[str, TrackOutput]) -> None:
        """The frame's marker cloud and each person's head pose (kept, sent as columns every
        ``FRAMES_PER_SEND`` logged frames), each person's fit quality as plots."""
        if self.rr is None:
            return
        self.log_time(f.stamp_ns)
        for person in by_person.keys() - self._axes_logged:  # the axes' length is static: once
            self._axes_logged.add(person)
            self.rr.log(head_path(person), rr.TransformAxes3D(0.15), static=True)
        heads = {o.person: o.T_world_head for o in by_person.values()}
        if self._rr_frames.add(f.stamp_ns, f.positions_m, heads):
            self._rr_frames.send(self.rr)
        for o in by_person.values():
            self.log_scalar(f"mocap_client/{o.person}/rms_mm", float(o.rms_mm))
            self.log_scalar(f"mocap_client/{o.person}/stale", float(o.stale))
            for i, r in enumerate(o.residuals_mm):
                if np.isfinite(r):
                    self.log_scalar(f"mocap_client/{o.person}/residual_mm/{i}", float(r))

    def teardown(self) -> None:
        if self.rr is not None:
            self._rr_frames.send(self.rr)  # the last logged frames, fewer than a send's

    # --- services -----------------------------------------------------------------------------------

    # (arguments arrive validated against interfaces/components.py: types, ranges, finite values)

    def srv_filter_cutoff_hz(self, value: float | None):
        if value is None:
            return self.config.min_cutoff_hz
        for tr in self.tracker.trackers.values():
            tr.filter.set_cutoff(value)
        self.config.min_cutoff_hz = value
        return self.config.min_cutoff_hz

    def srv_source(self):
        if self.args.source == "zenoh":
            return {"kind": "zenoh", "port": "markers", "age_s": self.latest_age_s("markers")}
        if self.src is None:
            return {"kind": self.args.source, "connected": False}
        return dict(self.src.status)

    def act_calibrate(self, activity, person: str, duration_s: float, target: tuple[float, float, float]):
        """Static capture for ``duration_s`` while ``person`` looks at ``target``; installs the new cap."""
        if person not in self.caps:
            raise ServiceError(f"no person {person!r} (persons: {', '.join(self.caps)})")
        target = np.array(target, dtype=float)
        tr = self.tracker.trackers[person]
        obs, fits = [], []
        t_end = time.monotonic() + duration_s
        seen = tr.frames
        while time.monotonic() < t_end and not activity.interrupted.is_set():
            time.sleep(0.01)
            o = tr.last
            if tr.frames != seen and o is not None and not o.stale and o.markers_used == tr.cap.n:
                seen = tr.frames
                with self._lock:
                    f = self._recent[-1]
                p = np.asarray(f.positions_m, dtype=float).reshape(-1, 3)
                obs.append(p[o.assignment])
                fits.append(o.T_fit)
            activity.progress = f"{len(obs)} frames"
        if activity.interrupted.is_set():
            return {"interrupted": True, "frames": len(obs)}
        if len(obs) < 5:
            raise ServiceError(f"only {len(obs)} frames with every marker of {person!r}'s cap were seen")
        obs = np.array(obs)
        spread_mm = float(np.max(np.linalg.norm(obs - obs.mean(axis=0), axis=2)) * 1000)
        if spread_mm > 20.0:
            raise ServiceError(f"the head moved by {spread_mm:.0f} mm during the capture: keep still")
        try:
            cap, T = calibrate_looking_at(tr.cap, fits[len(fits) // 2], obs.mean(axis=0), target)
        except CapModelError as e:
            raise ServiceError(str(e)) from None
        with self._lock:
            self.caps[person] = cap
            self.tracker = MultiTracker(list(self.caps.values()), self.config)
        self.presence = Presence(list(self.caps))
        self.wrists, self.clusters = hand_trackers(self.knowledge.persons, self.caps)
        return {"person": person, "frames": len(obs), "spread_mm": round(spread_mm, 2), **cap.to_dict()}
