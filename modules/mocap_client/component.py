"""The mocap_client component shell: marker source -> tracker codels -> ``head_pose`` port.

Sources (``--source``): ``zenoh`` (the simulator's ``markers`` in port, default), ``natnet``,
``motioncapture`` (libmotioncapture rigid bodies) or ``c3d`` (a recording, ``--c3d-rate recorded|fast``).
The non-Zenoh sources run in the ``source`` task, which reconnects on its own and never blocks the
``track`` task or the services. One cap per person of the scenario (its knowledge), replaced by the
``calibrate`` activity.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from interfaces.components import MOCAP_CLIENT
from modules.mocap_client.cap_model import CapModelError, calibrate_looking_at, from_person
from modules.mocap_client.head_pose import head_pose_message, persons_present_message
from modules.mocap_client.presence import Presence
from modules.mocap_client.sources.frame import SourceFrame
from modules.mocap_client.tracker import MultiTracker, TrackerConfig, TrackOutput, clean_points
from modules.mocap_client.wrists import WristTracker
from runtime.component import ComponentShell, ServiceError


class MocapClient(ComponentShell):
    declaration = MOCAP_CLIENT

    def setup(self) -> None:
        self._lock = threading.Lock()
        self._frames = 0
        self.config = TrackerConfig()
        self.caps = {p.name: from_person(p) for p in self.knowledge.persons}
        if self.args.source == "c3d" and self.args.c3d and self.args.c3d_markers:
            self.caps = {self.knowledge.persons[0].name: self._c3d_cap()}
        self.tracker = MultiTracker(list(self.caps.values()), self.config)
        self.presence = Presence(list(self.caps))
        self.wrists = {p.name: WristTracker(p.wrist_markers, p.wrist_markers_world())
                       for p in self.knowledge.persons if p.wrist_markers and p.name in self.caps}
        self.bodies = dict(s.split("=", 1) for s in self.args.rigid_body if "=" in s)
        self.src = None
        self._recent: list[SourceFrame] = []
        self.info["source"] = self.args.source
        self.info["persons"] = ",".join(self.caps)

    def _c3d_cap(self):
        """A recording's own cap model (see cli.py) for the scenario's first person."""
        from modules.mocap_client.cli import calibrate_from_recording, front_back
        from modules.mocap_client.sources.c3d import read_c3d

        markers = self.args.c3d_markers.split(",")
        rec = read_c3d(self.args.c3d, self.args.up_axis)
        f, b = front_back(markers, None, None)
        return calibrate_from_recording(rec.select(markers), markers, f, b, self.knowledge.persons[0].name)

    # --- inputs -------------------------------------------------------------------------------------

    def task_track(self) -> None:
        msgs = self.drain("markers") or []
        if self.args.source != "zenoh":
            return  # another source feeds the tracker: two sources would double (and mask) its frames
        for msg in msgs:
            labels = list(msg.labels) if msg.labels else None
            self.process(SourceFrame(msg.stamp_ns, msg.frame_number,
                                     np.array(msg.positions_m, dtype=float).reshape(-1, 3), labels))

    def task_source(self) -> None:
        a = self.args
        if a.source == "zenoh":
            return
        try:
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
            from modules.mocap_client.sources.natnet import NatNetSource

            return NatNetSource(a.natnet_server, a.natnet_local, a.natnet_multicast,
                                command_port=a.natnet_command_port, data_port=a.natnet_data_port,
                                markers=a.natnet_markers, up_axis=a.up_axis or "z")
        if a.source == "motioncapture":
            from modules.mocap_client.sources.libmotioncapture import LibMotionCaptureSource

            return LibMotionCaptureSource(a.mc_type, a.mc_host, up_axis=a.up_axis or "z")
        from modules.mocap_client.sources.c3d import C3DSource

        if not a.c3d:
            raise ValueError("--source c3d needs --c3d FILE")
        markers = a.c3d_markers.split(",") if a.c3d_markers else None
        return C3DSource(a.c3d, markers, realtime=a.c3d_rate == "recorded", up_axis=a.up_axis)

    # --- the codel call -----------------------------------------------------------------------------

    def process(self, f: SourceFrame) -> None:
        with self._lock:
            outs = self.tracker.step(f.stamp_ns, f.positions_m, f.labels)
            self._recent.append(f)
            del self._recent[:-2000]
        by_person = {o.person: o for o in outs}
        for person, body in self.bodies.items():
            T = f.rigid_bodies.get(body)
            if T is not None and person in self.caps:
                cap = self.caps[person]
                eyes = T[:3, :3] @ cap.p_head_eyes + T[:3, 3]
                by_person[person] = TrackOutput(person, f.stamp_ns, T, eyes, T[:3, 0],
                                                f.rigid_body_errors_m.get(body, 0.0) * 1000.0, 0, False, 0.0)
        self._frames += 1
        hands = self._hands(f, outs, by_person)
        log = self.args.rr_every > 0 and self._frames % self.args.rr_every == 0
        for o in by_person.values():
            self.publish("head_pose", head_pose_message(o, hands.get(o.person)))
            if log:
                self._log_rerun(f, o)
        with self._lock:
            publish = self.presence.update(int(f.stamp_ns), list(by_person.values()))
        if publish:
            msg = persons_present_message(int(f.stamp_ns), self.presence)
            self.publish("persons", msg)
            self.info["present"] = ",".join(s.person for s in msg.persons if s.tracked)

    def _hands(self, f: SourceFrame, outs, by_person) -> dict:
        """Each person's wrist markers among the points that no cap took."""
        if not self.wrists:
            return {}
        p, valid = clean_points(f.positions_m)
        free = valid.copy()
        for o in outs:
            a = np.asarray(o.assignment, dtype=int)
            free[a[(a >= 0) & (a < len(free))]] = False
        out = {}
        for person, wt in self.wrists.items():
            o = by_person.get(person)
            out[person] = wt.step(int(f.stamp_ns), p, free, None if o is None else o.T_world_head[:3, 3])
        return out

    def _log_rerun(self, f: SourceFrame, o: TrackOutput) -> None:
        if self.rr is None:
            return
        import rerun as rr

        self.log_time(f.stamp_ns)
        p = np.asarray(f.positions_m, dtype=float).reshape(-1, 3)
        p = p[np.all(np.isfinite(p), axis=1)]
        self.rr.log("world/mocap/markers", rr.Points3D(p, radii=0.006))
        T = o.T_world_head
        self.rr.log(f"world/{o.person}/head", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
                    rr.TransformAxes3D(0.15))
        self.rr.log(f"mocap_client/{o.person}/rms_mm", rr.Scalars(float(o.rms_mm)))
        self.rr.log(f"mocap_client/{o.person}/stale", rr.Scalars(float(o.stale)))
        for i, r in enumerate(o.residuals_mm):
            if np.isfinite(r):
                self.rr.log(f"mocap_client/{o.person}/residual_mm/{i}", rr.Scalars(float(r)))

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
        self.wrists = {p.name: WristTracker(p.wrist_markers, p.wrist_markers_world())
                       for p in self.knowledge.persons if p.wrist_markers and p.name in self.caps}
        return {"person": person, "frames": len(obs), "spread_mm": round(spread_mm, 2), **cap.to_dict()}
