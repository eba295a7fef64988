"""ViMan's pipeline replayed offline along a launch's neck path: its processor per stereo pair and
the objects it publishes.

A launch's run directory keeps, in ``scoring_record.msgpack.gz``, the neck's joint states and the
simulator's truth (with its scenario time). ``render_pairs`` draws the simulator's stereo images
(the same renderer, noise and blur as ``sim``) at the cameras' 15 Hz along that path: the neck
interpolated from the recorded joint states, the persons and objects from the scenario's timeline.
``replay`` feeds the pairs to a ``StereoPipeline`` as the component's detect task does (the joint
history drained up to the image's stamp), and returns the thread processor time of each pair, the
detector's calls and every pair's tracked objects, so that a change meant to keep the objects can
be held against another (``--compare``).
"""

from __future__ import annotations

import argparse
import gzip
import json
import resource
import sys
import time
from pathlib import Path

import cv2
import msgspec
import numpy as np
from shared_attention.interfaces.messages import JointState
from shared_attention.modules.viman.detect import DetectorOptions
from shared_attention.modules.viman.joint_history import JointHistory
from shared_attention.modules.viman.pipeline import RoiSettings, StereoPipeline
from shared_attention.scene.calibration import Calibration
from shared_attention.scene.robot import JOINT_NAMES

CAMERA_HZ = 15.0  # the simulator's stereo rate


def load_path(run_dir: Path) -> tuple[str, int, list[JointState]]:
    """The scenario's name, the timeline's start (ns, from the truth's scenario time) and the
    recorded joint states in stamp order."""
    run_dir = Path(run_dir)
    scenario = msgspec.json.decode((run_dir / "launch.json").read_bytes()).get("scenario")
    rec = msgspec.msgpack.decode(gzip.open(run_dir / "scoring_record.msgpack.gz").read())
    start_ns = next(int(m["stamp_ns"] - m["t_s"] * 1e9) for _, m in rec["truth"] if m.get("t_s", 0.0) > 0.0)
    joints = [msgspec.convert({k: v for k, v in m.items() if k != "schema"}, JointState) for _, m in rec["joints"]]
    joints.sort(key=lambda j: j.stamp_ns)
    return scenario, start_ns, joints


def render_pairs(run_dir: Path, seconds: float, images: Path | None = None) -> dict:
    """The stereo pairs (RGB arrays) at 15 Hz along the record's first ``seconds`` of neck path;
    ``images``: an ``.npz`` of them written by an earlier call (read when present, else written)."""
    from shared_attention.sim.core import SimCore
    from shared_attention.sim.world import load_scenario

    scenario, start_ns, joints = load_path(run_dir)
    sc = load_scenario(scenario)
    core = SimCore(sc, start_ns, seed=0)
    cached = images is not None and images.exists()
    if not cached:
        core._ensure_renderer()
    stamps = np.array([j.stamp_ns for j in joints], dtype=np.int64)
    q = np.array([j.position_rad for j in joints], dtype=float)
    t0 = max(int(stamps[0]), start_ns)
    pairs = []
    for k in range(0 if cached else int(seconds * CAMERA_HZ)):
        t = t0 + int(k * 1e9 / CAMERA_HZ)
        if t > stamps[-1]:
            break
        pan, tilt = (float(np.interp(t, stamps, q[:, i])) for i in range(2))
        st = core.state(t)
        left, right = core._renderer.render_stereo(
            st.T_world_objects, pan, tilt, core.player.T_world_heads(st), core.player.postures(st)
        )
        pairs.append((t, {"left": left, "right": right}))
    if cached:
        z = np.load(images)
        stamps, left, right = z["stamps_ns"], z["left"], z["right"]
        pairs = [(int(t), {"left": a, "right": b}) for t, a, b in zip(stamps, left, right, strict=True)]
    elif images is not None:
        np.savez(
            images,
            stamps_ns=np.array([t for t, _ in pairs], dtype=np.int64),
            left=np.stack([p["left"] for _, p in pairs]),
            right=np.stack([p["right"] for _, p in pairs]),
        )
    cals = {
        c: Calibration(c, m.width, m.height, m.K, np.zeros(5), "plumb_bob", m.T_head_camera)
        for c, m in sc.knowledge.robot.cameras.items()
    }
    return {"scenario": scenario, "joints": joints, "pairs": pairs, "cals": cals}


def replay(data: dict, roi: RoiSettings | None = None, options: DetectorOptions | None = None) -> dict:
    """Every pair through a fresh pipeline, as the detect task runs it."""
    from shared_attention.scene.scenario import load_knowledge

    cv2.setNumThreads(1)  # as the component runs OpenCV
    k = load_knowledge(data["scenario"])
    p = StereoPipeline(k.robot, k.objects, options or DetectorOptions(sigma=0.8), roi=roi)
    calls = {"n": 0}
    for det in p.detectors.values():
        inner = det.detect

        def counted(image, _inner=inner):
            calls["n"] += 1
            return _inner(image)

        det.detect = counted
    history = JointHistory(max_gap_s=0.1)
    joints, j = data["joints"], 0
    cpu_ms, objects = [], []
    for stamp, images in data["pairs"]:
        while j < len(joints) and joints[j].stamp_ns <= stamp + 50_000_000:  # what the task has drained
            history.add(joints[j].stamp_ns, list(JOINT_NAMES), list(joints[j].position_rad))
            j += 1
        qs = history.at(stamp)
        t0 = time.thread_time()
        c0 = resource.getrusage(resource.RUSAGE_SELF)
        p.process(stamp, images, data["cals"], float(qs[0]), float(qs[1]))
        c1 = resource.getrusage(resource.RUSAGE_SELF)
        proc_ms = (c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime) * 1e3
        cpu_ms.append(max(proc_ms, (time.thread_time() - t0) * 1e3))
        objects.append(
            {
                t.name: [round(float(x), 6) for x in t.T_world_object[:3, 3]] + [round(float(c), 4)]
                for t, c in p.tracker.snapshot(stamp)
            }
        )
    a = np.array(cpu_ms)
    return {
        "pairs": len(a),
        "cpu_ms_mean": float(a.mean()),
        "cpu_ms_median": float(np.median(a)),
        "detector_calls": calls["n"],
        "searches": dict(p.searches),
        "objects": objects,
    }


def compare(a: list[dict], b: list[dict]) -> dict:
    """The largest difference of the objects' positions (m) between two replays, pair by pair, and
    the pairs whose tracked objects differ."""
    worst, differ = 0.0, 0
    for x, y in zip(a, b, strict=False):
        if set(x) != set(y):
            differ += 1
            continue
        for name in x:
            worst = max(worst, float(np.max(np.abs(np.subtract(x[name][:3], y[name][:3])))))
    return {"max_position_diff_m": worst, "pairs_with_other_objects": differ}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="shared-attention bench viman_replay", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path, help="a launch's run directory (its scoring_record.msgpack.gz)")
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of the record's neck path to render")
    ap.add_argument("--cache", type=Path, help="rendered pairs kept in this .npz file (read when present)")
    ap.add_argument("--repeat", type=int, default=1, help="replays of the pairs (the processor's median of each)")
    ap.add_argument("--json", type=Path, help="write the result (objects of every pair included) here")
    ap.add_argument("--compare", type=Path, help="a --json of another replay: the objects' differences")
    args = ap.parse_args(argv)
    data = render_pairs(args.run_dir, args.seconds, args.cache)
    runs = [replay(data) for _ in range(args.repeat)]
    res = runs[-1]
    res["cpu_ms_mean_runs"] = [round(r["cpu_ms_mean"], 3) for r in runs]
    print(
        f"{res['pairs']} pairs: processor {res['cpu_ms_mean']:.2f} ms a pair (median {res['cpu_ms_median']:.2f};"
        f" runs {res['cpu_ms_mean_runs']}), detector calls {res['detector_calls']}, searches {res['searches']}"
    )
    if args.compare:
        other = json.loads(args.compare.read_text())
        print("against", args.compare.name, compare(other["objects"], res["objects"]))
    if args.json:
        args.json.write_text(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
