"""The world simulator as a component: the shell that wires sim/core.py to its ports.

Tasks: ``neck`` (100 Hz, joint state), ``mocap`` (120 Hz, marker frames on Zenoh and, with
``--natnet-port``, NatNet over UDP loopback), ``camera`` (15 Hz, stereo images, rendered only while
a subscriber matches the port or the inputs are recorded: Zenoh's matching status; the state's
``stereo_rendered`` counts the pairs; the knowledge's person cameras likewise on ``person_cameras``), ``truth``
(12 Hz: the truth's clock, a fixed grid of instants judged in order however late the task runs,
sim/truth_clock.py; ground truth and the true scene to rerun). Services: fault injection
(``occlude_markers``, ``pause_camera``, ``drop_natnet``) and ``scenario``. The launcher stops the
process after the scenario's ``duration_s`` (given by ``scenario``).
"""

from __future__ import annotations

import time

import numpy as np
import rerun as rr  # already loaded by the shell (runtime/component.py): no cost at import
from shared_attention.interfaces.components import SIM
from shared_attention.runtime.component import ComponentShell, ServiceError
from shared_attention.runtime.config_error import ConfigError
from shared_attention.runtime.rerun_blueprint import AttentionLanes
from shared_attention.sim.core import SimCore
from shared_attention.sim.truth_clock import TruthClock
from shared_attention.sim.world import load_scenario


class Simulator(ComponentShell):
    declaration = SIM

    @classmethod
    def preload(cls) -> None:
        from shared_attention.scene.gl import pyrender

        pyrender()

    def setup(self) -> None:
        a = self.args
        scenario = load_scenario(a.scenario)
        self.core = SimCore(
            scenario,
            self.clock.now_ns(),
            seed=a.seed,
            marker_noise_mm=a.marker_noise_mm,
            marker_dropout=a.marker_dropout,
            marker_strays=a.marker_strays,
            image_noise=a.image_noise,
            image_blur=a.image_blur,
            faces=a.faces,
            natnet_up_axis=a.natnet_up_axis,
            natnet_cap=a.natnet_cap,
        )
        if a.start_ns:
            self.core.start(a.start_ns)
        elif a.wait_start:
            self.core.start_ns = 2**62
        self.natnet = None
        if a.natnet_port:
            from shared_attention.sim.natnet_server import NatNetServer

            self.natnet = NatNetServer(
                "127.0.0.1",
                a.natnet_port,
                model_definitions=self.core.natnet_model(),
                clock=self.core.natnet_clock,
                now_ns=self.clock.now_ns,
            ).start()
            self.info["natnet"] = f"udp 127.0.0.1:{self.natnet.port}"
        self.info["scenario"] = scenario.name
        self.info["duration_s"] = f"{scenario.world.duration_s:g}"
        self._attended: dict[str, str] = {}
        self._attention_lanes = AttentionLanes()  # the truth's lane of each person's attention timeline
        self.truth_clock = TruthClock(round(SIM.task("truth").period_s * 1e9))
        self._log_static()
        t0 = time.monotonic()
        self.core.warm_up()  # before the liveliness token: alive means the cameras are ready
        self.info["warm_up_s"] = f"{time.monotonic() - t0:.2f}"
        self.stereo_rendered = 0
        self.info["stereo_rendered"] = "0"
        self.ros_robot = self._ros_robot() if getattr(a, "as") == "ros2-robot" else None
        self.hri_faces = self._hri_faces() if a.hri_faces else None

    def _ros_robot(self):
        """``--as ros2-robot``: the cameras, joints and neck on ROS 2 (sim/ros2_robot.py)."""
        from shared_attention.runtime import ros2_codec, ros2_wire
        from shared_attention.sim.ros2_robot import Ros2Robot

        a = self.args
        try:
            domain = ros2_wire.domain_of(a.ros_domain)
            joints = ros2_codec.ros_joint_names(a.ros_joints)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        robot = Ros2Robot(
            self.session,
            domain,
            self.core.knowledge,
            self.clock.now_ns,
            lambda kind, detail: self.reject("joint_command", detail, f"ros2_{kind}"),
            camera_prefix=a.ros_cameras,
            controller=a.ros_controller,
            ros_joints=joints,
            compressed=a.ros_compressed,
            publish_clock=a.ros_clock,
            neck_action=a.neck_action,
        )
        self.info["as"] = f"ros2-robot (domain {domain}, {robot.trajectory_topic})"
        return robot

    def _hri_faces(self):
        """``--hri-faces``: the true heads in view as ROS4HRI faces on the robot's node (sim/hri_faces.py)."""
        from shared_attention.sim.hri_faces import HriFacePublisher

        if self.ros_robot is None:
            raise ConfigError("--hri-faces needs --as ros2-robot (the faces are on the ROS 2 robot's cameras)")
        ros_ns = getattr(self.ros_robot, "ros_ns", lambda stamp_ns: stamp_ns)
        return HriFacePublisher(self.ros_robot.node, self.core.knowledge, self.clock.now_ns, self.core.seed, ros_ns)

    def teardown(self) -> None:
        if self.natnet is not None:
            self.natnet.stop()
        if self.ros_robot is not None:
            self.ros_robot.close()

    # --- ports ----------------------------------------------------------------------------------

    def on_joint_command(self, msg) -> None:
        if self.ros_robot is not None:
            return  # a ROS 2 robot takes its neck commands from its JointTrajectory topic only
        err = self.core.command(msg)
        if err:
            self.reject("joint_command", err)

    def task_neck(self) -> None:
        if self.ros_robot is not None:
            cmd = self.ros_robot.due(self.clock.now_ns())
            err = self.core.command(cmd) if cmd is not None else None
            if err:
                self.reject("joint_command", f"ros2 trajectory: {err}", "ros2_trajectory")
        msg = self.core.neck_step(self.clock.now_ns())
        if self.ros_robot is not None:
            self.ros_robot.publish_joints(msg)
        self.publish("joint_state", msg)
        self._record_input("joint_state", msg)

    def task_mocap(self) -> None:
        msg = self.core.marker_frame(self.clock.now_ns())
        self.publish("markers", msg)
        if self.natnet is not None:
            self.natnet.send_frame(self.core.natnet_packet())
        self._record_input("markers", msg)

    def task_camera(self) -> None:
        # nobody watches the cameras (a launch without viman): no image is rendered or sent; the
        # first frame period after a subscriber appears renders again (the check costs ~2 us)
        now_ns = self.clock.now_ns()
        if self.hri_faces is not None and now_ns >= self.core.camera_paused_until_ns:
            # a face detector's faces of this instant's images, sent before they are rendered: the render's
            # delay is the simulator's, a detector's own delay is not modelled (sim/hri_faces.py)
            pan, tilt = self.core.joints_at(now_ns)
            heads = self.core.player.T_world_heads(self.core.state(now_ns))
            self.hri_faces.publish(now_ns, heads, float(pan), float(tilt))
        if self.core.knowledge.person_cameras and self.subscribed("person_cameras"):
            fixed = self.core.person_cameras(now_ns)  # the person cameras: the same instant as the pair
            if fixed is not None:
                self.publish("person_cameras", fixed)
                self.info["person_cameras_rendered"] = str(int(self.info.get("person_cameras_rendered", "0")) + 1)
        if not (self.args.record_inputs or self.ros_robot is not None or self.subscribed("stereo")):
            self.info["stereo"] = "idle: no subscriber"
            return
        msg = self.core.camera(now_ns)
        if msg is not None:
            self.stereo_rendered += 1
            self.info["stereo"] = "rendering"
            self.info["stereo_rendered"] = str(self.stereo_rendered)
            if self.ros_robot is not None:
                self.ros_robot.publish_stereo(msg)  # the robot's cameras are on ROS 2 only
            else:
                self.publish("stereo", msg)
            self._record_input("stereo", msg)

    def task_truth(self) -> None:
        if not self.core.started:
            return  # held at t=0 (--wait-start) until every host is alive: nothing is true yet
        # every instant of the truth's grid since the last cycle, stamped with its own time, so a
        # cycle that starts late (low priority, a loaded machine) does not lower the truth's rate
        for instant_ns in self.truth_clock.due(self.clock.now_ns(), self.core.start_ns):
            out = self.core.truths(instant_ns)  # one per acting person, the scenario's acting one first
            for msg, _, _ in out:
                self.publish("ground_truth", msg)
            self.info["t_s"] = f"{self.core.t_s(instant_ns):.1f}"
            self.info["attended"] = ",".join(truth.attended or "none" for _, truth, _ in out)
            for k, (_, truth, st) in enumerate(out):
                self._log_truth(instant_ns, truth, st, many=len(out) > 1, first=k == 0)
        self.info["truth_skipped"] = str(self.truth_clock.skipped)

    # --- services -------------------------------------------------------------------------------

    # (arguments arrive validated against interfaces/components.py: types, ranges, finite values)

    def srv_occlude_markers(self, duration_s: float) -> dict:
        d = duration_s
        self.core.occlude_markers(self.clock.now_ns(), d)
        return {"occluded_s": d}

    def srv_pause_camera(self, duration_s: float) -> dict:
        d = duration_s
        self.core.pause_camera(self.clock.now_ns(), d)
        return {"paused_s": d}

    def srv_drop_natnet(self, duration_s: float) -> dict:
        d = duration_s
        if self.natnet is None:
            raise ServiceError("no NatNet server: start the simulator with --natnet-port")
        scale = float(getattr(self.clock, "scale", 1.0) or 1.0)
        self.natnet.drop(d / scale)  # the server keeps wall time
        return {"dropped_s": d}

    def srv_start(self, start_ns: int | None) -> dict:
        """Start the timeline now (the launcher calls it once every component is alive), or at
        ``start_ns`` (system ns): a restarted simulator resumes its session's timeline there."""
        now = self.clock.now_ns()
        if start_ns is not None:
            if start_ns > now:  # a moving bound: checked here, not in the contract
                raise ServiceError(f"start_ns={start_ns} is in the future (now {now}): it must be a past time")
            self.core.start(start_ns)
        elif not self.core.started:
            self.core.start(now)
        return {"start_ns": self.core.start_ns}

    def srv_scenario(self) -> dict:
        out = self.core.describe(self.clock.now_ns())
        out["natnet_port"] = self.natnet.port if self.natnet is not None else 0
        out["clock_scale"] = float(getattr(self.clock, "scale", 1.0) or 1.0)
        return out

    # --- rerun ----------------------------------------------------------------------------------

    def _record_input(self, port: str, msg) -> None:
        """With --record-inputs: the published message to rerun (sim/input_record.py)."""
        if self.args.record_inputs:
            from shared_attention.runtime.recording import ImageRate
            from shared_attention.sim.input_record import log_input

            if not hasattr(self, "_input_images"):
                self._input_images = ImageRate.from_args(self.args)
            log_input(self.rr, port, msg, self._input_images)

    def _log_static(self) -> None:
        from shared_attention.runtime.rerun_blueprint import attention_path, attention_states
        from shared_attention.scene.meshes import obstacle_mesh

        knowledge = self.core.knowledge
        states = attention_states([o.name for o in knowledge.objects] + [p.name for p in knowledge.persons])
        for p in knowledge.persons:
            self.rr.log(attention_path(p.name, "truth"), states, static=True)
        for ob in self.core.knowledge.obstacles:
            m = obstacle_mesh(ob)
            self.rr.log(
                f"world/truth/obstacles/{ob.name}",
                rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.faces, albedo_factor=[*ob.colour, 1.0]),
                static=True,
            )

    def _log_truth(self, now_ns: int, truth, st, many: bool = False, first: bool = True) -> None:
        """The true scene to rerun; with several acting persons each one's head, gaze and Watch go
        under ``world/truth/<person>/`` (one person: ``world/truth/``, as before)."""
        if first:
            self.log_time(now_ns)
            names = list(st.T_world_objects)
            self.rr.log(
                "world/truth/objects",
                rr.Points3D(np.array([st.T_world_objects[n][:3, 3] for n in names]), labels=names, radii=0.01),
            )
        base = f"world/truth/{st.person}" if many else "world/truth"
        T = st.T_world_head
        self.rr.log(f"{base}/head", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        eyes = self.core.knowledge.person(st.person).eyes_world(T)
        self.rr.log(f"{base}/gaze", rr.Arrows3D(origins=[eyes], vectors=[st.p_target - eyes]))
        for w in truth.watches:
            self.log_scalar(f"{base}/watch/{w.name}", w.watch)
        self._attention_lanes.log(self.rr, st.person, "truth", truth.attended)
        if truth.attended != self._attended.get(st.person):
            self._attended[st.person] = truth.attended
            who = f"{st.person}: " if many else ""
            self.rr.log(
                "events/truth",
                rr.TextLog(
                    f"truth: {who}attended {truth.attended or 'none'} "
                    f"(instant {truth.instant or 'none'}, looking at {truth.looking_at})"
                ),
            )
