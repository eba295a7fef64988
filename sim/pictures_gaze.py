"""A picture of the robot's referential gaze for the docs: the scene from an observer beside the
table, the robot's head turned to the object, a line from its eyes to the object, and (optionally)
a suggested placement drawn as a ring on the table.

    python -m sim.pictures_gaze [--scenario direct_visible] [--object cup] [--spot X Y Z] [--out docs/img]

writes ``referential_gaze.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from scene.transforms import R_BODY_OPTICAL, invert, look_rotation, make_T, transform_points
from sim.camera_render import StereoRenderer
from sim.pictures import eyes_camera
from sim.world import load_scenario

OBSERVER_M = np.array([0.55, -1.75, 1.75])
LOOK_AT_M = np.array([0.65, 0.0, 0.95])


def neck_to(robot, p_world: np.ndarray) -> tuple[float, float]:
    """Pan and tilt (rad) that point the view axis near ``p_world`` (two fixed-point passes)."""
    pan = tilt = 0.0
    for _ in range(4):
        T = robot.T_world_view(pan, tilt)
        d = transform_points(invert(robot.T_world_head(0.0, 0.0)), p_world[None])[0]
        pan = float(np.arctan2(d[1], d[0]))
        o = T[:3, 3]
        v = p_world - o
        tilt += float(np.arctan2(-v[2], np.hypot(v[0], v[1]))) - float(np.arcsin(np.clip(-T[2, 2], -1, 1)))
    lim = robot.limits
    return float(np.clip(pan, *lim.pan_rad)), float(np.clip(tilt, *lim.tilt_rad))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.pictures_gaze", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="direct_visible")
    ap.add_argument("--object", default="cup")
    ap.add_argument("--spot", type=float, nargs=3, default=None, help="a suggested placement to draw (world m)")
    ap.add_argument("--out", type=Path, default=Path("docs/img"))
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    k, w = sc.knowledge, sc.world
    if args.object not in w.T_world_objects:
        print(f"--object: {args.object!r} is not an object of {sc.name}", file=sys.stderr)
        return 2
    p_obj = w.T_world_objects[args.object][:3, 3]
    pan, tilt = neck_to(k.robot, p_obj)
    r = StereoRenderer(k)
    cam = eyes_camera(800, 600, 60.0)
    T_eyes = make_T(look_rotation(LOOK_AT_M - OBSERVER_M) @ R_BODY_OPTICAL, OBSERVER_M)
    img = np.ascontiguousarray(r.render_view(cam, T_eyes, w.T_world_objects, pan, tilt))

    def px(p: np.ndarray) -> tuple[int, int]:
        q = transform_points(invert(T_eyes), np.asarray(p, dtype=float)[None])[0]
        u = cam.K @ (q / q[2])
        return int(round(u[0])), int(round(u[1]))

    p_eyes = k.robot.T_world_view(pan, tilt)[:3, 3]
    cv2.line(img, px(p_eyes), px(p_obj), (255, 160, 0), 3, cv2.LINE_AA)
    cv2.putText(
        img,
        f"referential gaze -> {args.object}",
        (20, 40),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.9,
        (255, 255, 255),
        2,
        cv2.LINE_AA,
    )
    if args.spot is not None:
        spot = np.array(args.spot)
        ring = [px(spot + 0.05 * np.array([np.cos(a), np.sin(a), 0.0])) for a in np.linspace(0, 2 * np.pi, 40)]
        cv2.polylines(img, [np.array(ring, dtype=np.int32)], True, (0, 255, 0), 2, cv2.LINE_AA)
        cv2.putText(
            img, "suggested spot", px(spot + [0, 0.07, 0]), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 255, 0), 2, cv2.LINE_AA
        )
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "referential_gaze.png"
    if not cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
        print(f"cannot write {path}", file=sys.stderr)
        return 1
    print(path, f"pan {np.degrees(pan):.1f} deg, tilt {np.degrees(tilt):.1f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
