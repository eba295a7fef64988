"""One live session of the system: the launch mechanics, nothing about scoring or the world.

``LiveSession`` checks the scenario's knowledge, launches the components on it
(runtime/launcher.py, which registers the launch for ``ps`` and ``call``), starts the simulator's timeline once every
component is alive, and on exit stops and reaps every process and merges the recording. What
watches or drives the session (the progress line and the scores of evaluation/session.py, the
fault schedule of evaluation/faults.py) runs inside its ``with`` block.
"""

from __future__ import annotations

import argparse
import math
import threading
import time
from pathlib import Path

from shared_attention.interfaces import knobs
from shared_attention.runtime.client import Client
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.launcher import Launch, LaunchCancelled, LaunchError
from shared_attention.runtime.recording import DEFAULT_SEGMENT_S, RR_MODES, recording_files
from shared_attention.runtime.registry import LAUNCH_ORDER
from shared_attention.runtime.zenoh_session import free_tcp_port
from shared_attention.scene.scenario import load_knowledge


def add_launch_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", nargs="?", default="face_to_face", help="built-in name, a YAML file, or random:SEED[:N_OBJECTS]"
    )
    p.add_argument(
        "--duration", type=_positive_seconds, default=None, metavar="S", help="seconds (default: the scenario's)"
    )
    p.add_argument("--out", type=Path, default=Path("runs"), help="where run directories go")
    p.add_argument("--seed", type=int, default=0, help="the simulator's random seed (noise, jitter)")
    p.add_argument("--record", action="store_true", help="keep the raw sensor inputs in the recording")
    p.add_argument("--time-scale", type=_positive_scale, default=1.0, help="system time per wall second (<1: slower)")
    p.add_argument(
        "--router",
        default=None,
        help="router endpoint to open, e.g. tcp/0.0.0.0:7447 (default: a Unix socket private to this user)",
    )
    p.add_argument(
        "--components",
        default=",".join(LAUNCH_ORDER),
        metavar="NAME[=MODULE:CLASS],...",
        help="the components to start; NAME=package.module:Class runs a component of your own",
    )
    p.add_argument("--natnet", action="store_true", help="mocap over the simulator's NatNet stream")
    p.add_argument(
        "--persons-from",
        choices=PERSON_SOURCES,
        default="mocap",
        help="where the persons' heads come from: mocap (mocap_client, the default), camera (face_tracker: "
        "faces in the robot's cameras; the simulator draws faces) or ros4hri (ros4hri_persons: ROS4HRI faces "
        "on /humans/faces/tracked and /tf; needs --robot ros2, the simulator publishes them)",
    )
    p.add_argument(
        "--ros2",
        action="store_true",
        help="also run the ros2 component: ROS 2 topics on rmw_zenoh's keys (docs/ROS2.md)",
    )
    add_robot_arguments(p, domain=True)
    add_viewer_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress line, no summary")
    add_recording_level_arguments(p)
    p.add_argument(
        "--segment", type=float, default=DEFAULT_SEGMENT_S, metavar="S", help="recording segment length (seconds)"
    )
    p.add_argument("--keep-parts", action="store_true", help="keep the per-component recording parts")
    p.add_argument("--deployment", type=Path, default=None, help="several machines: the deployment file (YAML)")
    p.add_argument("--host", default=None, help="with --deployment: which host's share this launch starts")
    p.add_argument(
        "--clock-sync",
        choices=("on", "off"),
        default="on",
        help="with --deployment: correct each clock to the router host's (off: trust the clocks as they are)",
    )


def recording_args(rr_images: str | None = None, rr_levels: list[str] | None = None) -> dict[str, list[str]]:
    """Component arguments of ``--rr-images`` and ``--rr-level [COMPONENT=]LEVEL`` ('*': every one)."""
    extra: dict[str, list[str]] = {}
    if rr_images:
        extra["*"] = ["--rr-images", rr_images]
    for spec in rr_levels or []:
        comp, _, level = spec.rpartition("=")
        if level not in RR_MODES:
            raise ValueError(f"--rr-level {spec!r}: the level must be one of {', '.join(RR_MODES)}")
        extra.setdefault(comp or "*", []).extend(["--rr-level", level])
    return extra


def add_recording_level_arguments(p: argparse.ArgumentParser) -> None:
    """``--rr-images`` and ``--rr-level``: what goes into the session recording (read by ``recording_args``)."""
    p.add_argument(
        "--rr-images",
        choices=RR_MODES,
        default=None,
        help="camera images in the recording: full, reduced (JPEG, 2 Hz per camera; default) or off",
    )
    p.add_argument(
        "--rr-level",
        action="append",
        default=[],
        metavar="[COMPONENT=]LEVEL",
        help="what a component (or, without COMPONENT=, every one) logs: full, reduced, off",
    )


def add_viewer_arguments(p: argparse.ArgumentParser) -> None:
    v = p.add_mutually_exclusive_group()
    v.add_argument("--viewer", dest="viewer", action="store_const", const="native", help="open the rerun viewer live")
    v.add_argument(
        "--web",
        dest="viewer",
        action="store_const",
        const="web",
        help="serve the browser rerun viewer live (prints its address)",
    )


#: where the loop meets the robot: the simulator's own ports, or a ROS 2 robot (docs/ROS2.md)
ROBOTS = ("sim", "ros2")


def add_robot_arguments(p: argparse.ArgumentParser, domain: bool = False) -> None:
    """``--robot ros2`` and the names it needs: topics, controller, joints (and ``--ros-domain``)."""
    if domain:
        p.add_argument(
            "--ros-domain",
            type=_ros_domain,
            default=None,
            help="ROS_DOMAIN_ID of --ros2 and --robot ros2 (default: $ROS_DOMAIN_ID or 0)",
        )
    p.add_argument(
        "--robot",
        choices=ROBOTS,
        default="sim",
        help="ros2: viman and head_ctrl talk to a ROS 2 robot (images, /joint_states, JointTrajectory); "
        "the simulator, when launched, plays that robot (sim --as ros2-robot)",
    )
    p.add_argument(
        "--ros-cameras",
        default=None,
        metavar="PREFIX",
        help="with --robot ros2: each camera's topic prefix, {camera} its name (default: /head/{camera})",
    )
    p.add_argument(
        "--ros-controller",
        default=None,
        metavar="NAME",
        help="with --robot ros2: the neck's JointTrajectoryController (default: head_controller)",
    )
    p.add_argument(
        "--ros-joints",
        type=_ros_joints,
        default=None,
        metavar="PAN,TILT",
        help="with --robot ros2: the robot's names of the neck's pan and tilt joints (default: pan,tilt)",
    )
    p.add_argument(
        "--ros-compressed",
        action="store_true",
        help="with --robot ros2: viman reads <prefix>/image_raw/compressed (JPEG), the simulator publishes it",
    )
    p.add_argument(
        "--use-sim-time",
        action="store_true",
        help="with --robot ros2: ROS time from the robot's /clock (use_sim_time); the simulator publishes /clock",
    )
    p.add_argument(
        "--neck-action",
        action="store_true",
        help="with --robot ros2: head_ctrl commands the neck by FollowJointTrajectory goals; the simulator serves them",
    )
    p.add_argument(
        "--frames-from",
        choices=("knowledge", "tf"),
        default="knowledge",
        help="with --robot ros2: tf: viman's camera and head frames from the robot's /tf and /tf_static",
    )


def _ros_domain(text: str) -> int:
    from shared_attention.runtime.ros2_wire import check_domain

    try:
        return check_domain(int(text))
    except ValueError as e:
        why = f"{text!r}: {e}" if "domain" in str(e) else f"{text!r} is not a whole number"
        raise argparse.ArgumentTypeError(why) from None


def _ros_joints(text: str) -> str:
    from shared_attention.runtime.ros2_codec import ros_joint_names

    try:
        ros_joint_names(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def robot_args(args: argparse.Namespace) -> dict[str, list[str]]:
    """The components' options of ``--robot ros2`` (none for ``--robot sim``)."""
    if getattr(args, "robot", "sim") != "ros2":
        return {}
    common = ["--ros-domain", str(args.ros_domain)] if getattr(args, "ros_domain", None) is not None else []
    if args.ros_joints:
        common += ["--ros-joints", args.ros_joints]
    cameras = ["--ros-cameras", args.ros_cameras] if args.ros_cameras else []
    controller = ["--ros-controller", args.ros_controller] if args.ros_controller else []
    compressed = ["--ros-compressed"] if args.ros_compressed else []
    sim_time = ["--use-sim-time"] if getattr(args, "use_sim_time", False) else []
    tf = ["--frames-from", "tf"] if getattr(args, "frames_from", "knowledge") == "tf" else []
    action = ["--neck-action"] if getattr(args, "neck_action", False) else []
    clock = ["--ros-clock"] if sim_time else []
    return {
        "sim": ["--as", "ros2-robot", *common, *cameras, *controller, *compressed, *clock, *action],
        "viman": ["--robot", "ros2", *common, *cameras, *compressed, *sim_time, *tf],
        "head_ctrl": ["--robot", "ros2", *common, *controller, *sim_time, *action],
        **({"ros2": sim_time} if sim_time else {}),  # with --ros2: our outputs in the robot's time too
    }


#: ``--persons-from``: the component that gives the persons' heads
PERSON_SOURCES = ("mocap", "camera", "ros4hri")
#: the component each ``--persons-from`` puts in mocap_client's place
PERSON_COMPONENTS = {"mocap": "mocap_client", "camera": "face_tracker", "ros4hri": "ros4hri_persons"}


def launched_components(args: argparse.Namespace) -> tuple[str, dict[str, list[str]]]:
    """``--components`` plus ``ros2`` with ``--ros2``, and the arguments of ``--ros2`` and ``--robot``;
    ``--persons-from camera`` puts face_tracker in mocap_client's place and has the simulator draw faces;
    ``--persons-from ros4hri`` puts ros4hri_persons there and has the simulator, as a ROS 2 robot, publish
    ROS4HRI faces (ValueError without ``--robot ros2``)."""
    names = [c for c in args.components.split(",") if c]
    extra: dict[str, list[str]] = {}
    source = getattr(args, "persons_from", "mocap")
    if source == "ros4hri" and getattr(args, "robot", "sim") != "ros2":
        raise ValueError("--persons-from ros4hri reads ROS4HRI faces from a ROS 2 robot: add --robot ros2")
    if source != "mocap":
        names = [PERSON_COMPONENTS[source] if n == "mocap_client" else n for n in names]
        extra["sim"] = ["--faces"] if source == "camera" else ["--hri-faces"]
    if source == "ros4hri" and getattr(args, "ros_domain", None) is not None:
        extra["ros4hri_persons"] = ["--ros-domain", str(args.ros_domain)]
    if getattr(args, "ros2", False):
        if "ros2" not in names:
            names.append("ros2")
        if args.ros_domain is not None:
            extra["ros2"] = ["--ros-domain", str(args.ros_domain)]
    for comp, more in robot_args(args).items():
        extra.setdefault(comp, []).extend(more)
    return ",".join(names), extra


def component_specs(components: str) -> tuple[list[str], dict[str, str]]:
    """``--components`` entries as names, and the class of each ``NAME=package.module:Class`` entry."""
    names: list[str] = []
    spec: dict[str, str] = {}
    for entry in filter(None, components.split(",")):
        name, sep, target = entry.partition("=")
        names.append(name)
        if sep:
            spec[name] = target
    return names, spec


def _positive(text: str, what: str, hi: float) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v) or not 0 < v <= hi:
        raise argparse.ArgumentTypeError(f"{text!r}: {what} must be a finite number in (0, {hi:g}]")
    return v


def _positive_seconds(text: str) -> float:
    return _positive(text, "seconds", 7 * 24 * 3600.0)


def _positive_scale(text: str) -> float:
    return _positive(text, "the time scale", 100.0)


def new_run_dir(out: Path, name: str, seed: int = 0) -> Path:
    """A fresh ``<out>/<name>[-seed<N>]-<time>[-k]`` directory, created."""
    base = (
        f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
        if not seed
        else f"{name}-seed{seed}-{time.strftime('%Y%m%d-%H%M%S')}"
    )
    run_dir, n = Path(out) / base, 1
    while True:
        try:
            run_dir.mkdir(parents=True)
            return run_dir
        except FileExistsError:
            n += 1
            run_dir = Path(out) / f"{base}-{n}"


def latest_router() -> str | None:
    """``$SA_ROUTER``, else the router of the newest live launch of this user (None: none)."""

    from shared_attention.runtime.live_launches import live_launches

    if knobs.value("SA_ROUTER"):
        return knobs.value("SA_ROUTER")
    launches = live_launches()
    return launches[-1]["router"] if launches else None


def component_args(args: argparse.Namespace, natnet_port: int | None = None) -> dict[str, list[str]]:
    extra: dict[str, list[str]] = {"sim": ["--wait-start"]}
    if getattr(args, "record", False):
        extra["sim"].append("--record-inputs")
        for name in LAUNCH_ORDER[1:]:  # the simulator's outputs are its recorded inputs
            extra.setdefault(name, []).append("--record-ports")
    if natnet_port:
        extra["sim"] += ["--natnet-port", str(natnet_port)]
        extra["mocap_client"] = [
            "--source",
            "natnet",
            "--natnet-server",
            "127.0.0.1",
            "--natnet-command-port",
            str(natnet_port),
        ]
    return extra


class LiveSession:
    """``with LiveSession(scenario_path, run_dir) as s:`` the system runs, ``s.client`` talks to it,
    ``s.clock`` is its clock and ``s.start_ns`` the timeline's start; ``s.result()`` afterwards
    says where the recording is and whether every process was reaped."""

    def __init__(
        self,
        scenario_path: str,
        run_dir: Path,
        *,
        seed: int = 0,
        record: bool = False,
        time_scale: float = 1.0,
        router: str | None = None,
        components: str = ",".join(LAUNCH_ORDER),
        natnet: bool = False,
        extra_args: dict[str, list[str]] | None = None,
        quiet: bool = True,
        startup_timeout_s: float = 180.0,
        viewer: str | None = None,
        segment_s: float = DEFAULT_SEGMENT_S,
        keep_parts: bool = False,
        cancel: threading.Event | None = None,
        deployment=None,
        host: str | None = None,
        clock_sync: str = "on",
    ):
        load_knowledge(scenario_path)  # a ScenarioError (file, line, key) before anything starts
        natnet_port = free_tcp_port() if natnet else None
        extra = component_args(argparse.Namespace(record=record), natnet_port)
        for comp, more in (extra_args or {}).items():
            extra.setdefault(comp, []).extend(more)
        self.run_dir = Path(run_dir)
        self.viewer = None
        if viewer:
            from shared_attention.runtime.viewer import start_viewer

            self.viewer = start_viewer(viewer)
        self.deployment = deployment
        if deployment is not None:
            components = ",".join(deployment.host(host).components)
        names, spec = component_specs(components)
        self.launch = Launch(
            names,
            self.run_dir,
            scenario=scenario_path,
            seed=seed,
            router=router,
            time_scale=time_scale,
            extra_args=extra,
            quiet=quiet,
            viewer_url=self.viewer.url if self.viewer else None,
            segment_s=segment_s,
            keep_parts=keep_parts,
            cancel=cancel,
            deployment=deployment,
            host=host,
            clock_sync=clock_sync,
            spec=spec,
        )
        self.startup_timeout_s = startup_timeout_s
        self.client: Client | None = None
        self.start_ns = 0
        self.startup_s = 0.0
        self.rrd: Path | None = None
        self._procs: list = []

    @property
    def clock(self) -> Clock:
        return self.launch.clock

    def __enter__(self) -> LiveSession:
        t0 = time.monotonic()
        try:
            self.launch.start(self.startup_timeout_s)
            self.startup_s = time.monotonic() - t0
            # on the launcher's own router (this process): the watchers' samples cross no link
            self.client = Client(self.launch.router, session=self.launch.session if self.deployment is None else None)
            if self.deployment is not None:  # the timeline starts once every host's share is up
                everyone = self.deployment.all_components()
                if not self.launch.wait_for_components(everyone, self.startup_timeout_s):
                    if self.launch.cancel.is_set():
                        raise LaunchCancelled("interrupted while waiting for the other hosts")
                    missing = ", ".join(sorted(set(everyone) - self.launch.alive))
                    raise LaunchError(
                        f"components of other hosts not alive after {self.startup_timeout_s:.0f} s: {missing}"
                    )
                self.launch.event("all_hosts_alive", components=sorted(everyone))
            self._persons_from_faces()
            self._joints_from_robot()
            if "sim" in self.launch.children:
                self.start_ns = self.client.call("sim", "start")["start_ns"]
                # a restarted simulator resumes the same timeline instead of waiting at t=0
                self.launch.children["sim"].argv += ["--start-ns", str(self.start_ns)]
            else:
                self.start_ns = self.clock.now_ns()
            self.launch.event("timeline", start_ns=self.start_ns)
        except BaseException:
            self.__exit__()
            raise
        return self

    def _persons_from_faces(self) -> None:
        """With face_tracker or ros4hri_persons in mocap_client's place, every in port wired to a mocap_client
        port that the source also has (``head_pose``, ``persons``) is connected to the source's; one wired
        to mocap_client's ``faces`` (its head poses at 10 Hz) to the source's ``head_pose``."""
        from shared_attention.interfaces.components import ALL_COMPONENTS

        children = self.launch.children
        sources = [c for c in ("face_tracker", "ros4hri_persons") if c in children]
        if len(sources) != 1 or "mocap_client" in children:
            return
        source = sources[0]
        given = {o.name for o in ALL_COMPONENTS[source].outputs}
        for name in children:
            decl = ALL_COMPONENTS.get(name)
            for port in decl.inputs if decl is not None else ():
                comp, _, out = port.default_source.partition("/")
                if comp == "mocap_client" and out == "faces" and "faces" not in given:
                    out = "head_pose"
                if comp == "mocap_client" and out in given:
                    self._rewire(name, port.name, f"{source}/{out}")

    def _joints_from_robot(self) -> None:
        """With head_ctrl on a ROS 2 robot and no simulator, every in port wired to the simulator's
        joint_state is connected to head_ctrl's (the robot's /joint_states as head_ctrl reads them)."""
        from shared_attention.interfaces.components import ALL_COMPONENTS

        children = self.launch.children
        if "sim" in children or "head_ctrl" not in children:
            return
        argv = children["head_ctrl"].argv
        if not any(a == "--robot" and b == "ros2" for a, b in zip(argv, argv[1:], strict=False)):
            return
        for name in children:
            decl = ALL_COMPONENTS.get(name)
            for port in decl.inputs if decl is not None and name != "head_ctrl" else ():
                if port.default_source == "sim/joint_state":
                    self._rewire(name, port.name, "head_ctrl/joint_state")

    def _rewire(self, name: str, port: str, source: str) -> None:
        """Wire ``name``'s in port to ``source`` now, and in its argv for any restart."""
        self.client.call(name, "connect_port", {"port": port, "source": source})
        self.launch.rewire(name, port, source)

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        self._procs = [c.proc for c in self.launch.children.values() if c.proc is not None]
        cancelled_at_start = self.launch.cancel.is_set() and not self.startup_s
        try:
            self.rrd = self.launch.stop(2.0 if cancelled_at_start else 8.0)
        finally:  # the web viewer goes with the session, however its stop ends
            if self.viewer is not None:
                self.viewer.stop()

    def elapsed_s(self) -> float:
        """Seconds of scenario time since the timeline started."""
        return (self.clock.now_ns() - self.start_ns) * 1e-9

    def restarts(self) -> int:
        return sum(max(0, c.starts - 1) for c in self.launch.children.values())

    def result(self) -> dict:
        files = recording_files(self.run_dir)
        return {
            "run_dir": str(self.run_dir),
            "startup_s": round(self.startup_s, 2),
            "restarts": self.restarts(),
            "recording": {"files": [str(f) for f in files], "bytes": sum(f.stat().st_size for f in files)},
            "rrd": str(self.rrd) if self.rrd else None,
            "pids": [p.pid for p in self._procs],
            "reaped": all(p.returncode is not None for p in self._procs),
        }
