"""Benchmark: what the ``ros2`` component costs per message (our message -> ROS 2 messages -> CDR)
and in all at the ports' nominal rates, on the face_to_face scene.

``shared-attention bench ros2 [--repeat N] [--json FILE]``. One row per input port: median and
p99 of ``RosBridge.convert`` plus ``serialize`` (ms), the port's nominal rate, and the share of one
core it takes at that rate. The goal: the whole bridge takes at most 15 % of one core, so that
``launch --ros2`` fits beside the robot's loop on the 2-core machine.
"""

from __future__ import annotations

import argparse

import numpy as np
from shared_attention.bench.timing import Goal, goal_cells, goal_fields, median, percentile, times_ms
from shared_attention.interfaces.components import ROS2
from shared_attention.interfaces.messages import (
    Attention,
    AttentionEvent,
    CameraInfo,
    Candidate,
    HeadPose,
    Image,
    JointState,
    ObjectPose,
    ObjectPoses,
    Pose,
    StereoImages,
)
from shared_attention.modules.ros2.convert import RosBridge
from shared_attention.modules.ros2.types import serialize
from shared_attention.runtime.cli_args import CommandParser, JsonOut, add_json_argument
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import pose_from_T

GOAL_CORE_SHARE = Goal(15.0, unit=" %")


def sample_messages(knowledge) -> dict[str, object]:
    """One realistic message per input port of the component."""
    stamp = 1_765_000_000_000_000_000
    person = knowledge.persons[0]
    p, q = pose_from_T(person.T_world_head_nominal())
    head = HeadPose(
        stamp_ns=stamp,
        person=person.name,
        T_world_head=Pose(position_m=p, quat_xyzw=q),
        gaze_origin_m=p,
        gaze_dir=(1.0, 0.0, -0.3),
        rms_mm=0.8,
        markers_used=5,
    )
    objs = ObjectPoses(
        stamp_ns=stamp,
        objects=[
            ObjectPose(
                object_id=o.object_id,
                name=o.name,
                T_world_object=Pose(position_m=(0.8, 0.1 * i, 0.8), quat_xyzw=(0.0, 0.0, 0.0, 1.0)),
                last_seen_ns=stamp,
                confidence=0.9,
            )
            for i, o in enumerate(knowledge.objects)
        ],
    )
    o = knowledge.objects[0]
    cands = [
        Candidate(
            element_id=x.object_id,
            name=x.name,
            watch=0.8,
            pr_visible=800,
            pr_desired=1000,
            angle_rad=0.1,
            dwell_progress=1.0,
        )
        for x in knowledge.objects
    ]
    att = Attention(
        stamp_ns=stamp, person=person.name, element_id=o.object_id, name=o.name, candidates=cands, shared=True
    )
    imgs, infos = [], []
    for name, cam in list(knowledge.robot.cameras.items())[:2]:
        imgs.append(
            Image(
                camera=name, width=cam.width, height=cam.height, encoding="rgb8", data=bytes(cam.width * cam.height * 3)
            )
        )
        p_c, q_c = pose_from_T(cam.T_head_camera)
        infos.append(
            CameraInfo(
                camera=name,
                width=cam.width,
                height=cam.height,
                K=tuple(float(v) for v in np.asarray(cam.K).ravel()),
                T_head_camera=Pose(position_m=p_c, quat_xyzw=q_c),
            )
        )
    stereo = StereoImages(stamp_ns=stamp, left=imgs[0], right=imgs[1], left_info=infos[0], right_info=infos[1])
    return {
        "head_pose": head,
        "joint_state": JointState(
            stamp_ns=stamp, names=["pan", "tilt"], position_rad=[0.1, 0.3], velocity_rad_s=[0.0, 0.0]
        ),
        "objects": objs,
        "attention": att,
        "events": AttentionEvent(stamp_ns=stamp, person=person.name, kind="start", element_id=o.object_id, name=o.name),
        "stereo": stereo,
    }


def run(repeat: int) -> list[dict]:
    knowledge = load_knowledge("face_to_face")
    bridge = RosBridge(knowledge)
    msgs = sample_messages(knowledge)
    bridge.convert(msgs["head_pose"])  # the markers need a head and objects
    bridge.convert(msgs["objects"])
    rows = []
    for port in ROS2.inputs:
        msg = msgs[port.name]

        def once(msg=msg):
            return [serialize(m.msg, m.typename) for m in bridge.convert(msg)]

        n = repeat if port.name != "stereo" else max(5, repeat // 50)
        ts = times_ms(once, n, warm=2)
        rate = port.rate_hz or 1.0
        med = median(ts)
        rows.append(
            {
                "port": port.name,
                "rate_hz": rate,
                "median_ms": med,
                "p99_ms": percentile(ts, 99),
                "core_share_pct": med * rate / 10.0,
                "bytes": sum(len(b) for b in once()),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    p = CommandParser(
        prog="shared-attention bench ros2",
        description="What the ros2 component costs per message and at the ports' nominal rates.",
    )
    p.add_argument("--repeat", type=int, default=500, help="conversions timed per port (median, p99)")
    add_json_argument(p, "the rows and the total core share")
    args = p.parse_args(argv)
    with JsonOut(args.json) as out:
        return _main(args, p, out)


def _main(args: argparse.Namespace, p: argparse.ArgumentParser, out: JsonOut) -> int:
    rows = run(args.repeat)
    total = sum(r["core_share_pct"] for r in rows)
    print(f"{'port':<12}{'rate Hz':>9}{'median ms':>11}{'p99 ms':>9}{'CDR bytes':>11}{'core %':>8}")
    for r in rows:
        print(
            f"{r['port']:<12}{r['rate_hz']:>9g}{r['median_ms']:>11.3f}{r['p99_ms']:>9.3f}{r['bytes']:>11}"
            f"{r['core_share_pct']:>8.2f}"
        )
    goal, meets = goal_cells(GOAL_CORE_SHARE, total)
    print(f"{'all':<12}{'':>9}{'':>11}{'':>9}{'':>11}{total:>8.2f}   goal {goal}: {meets}")
    out.write({"rows": rows, "core_share_pct": total, **goal_fields(GOAL_CORE_SHARE, total)})
    return 0
