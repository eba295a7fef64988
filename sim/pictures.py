"""Pictures for the docs: the robot's left camera and the person's view at the start of a scenario.

    python -m sim.pictures [--scenario face_to_face] [--out docs/img] [--look-at toolbox]

writes ``<scenario>_left.png`` (the robot's left camera image, as ViMan receives it, noise-free)
and ``<scenario>_person.png`` (from the person's eyes, the head at its nominal seated position
turned toward the looked-at object; the circle is the attentional cone).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
from shared_attention.scene.robot import CameraModel
from shared_attention.scene.transforms import R_BODY_OPTICAL, look_rotation, make_T
from shared_attention.sim.camera_render import StereoRenderer
from shared_attention.sim.world import load_scenario


def eyes_camera(width: int, height: int, hfov_deg: float) -> CameraModel:
    """A pinhole camera for a person's view: square pixels, principal point at the image centre."""
    f = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
    K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    return CameraModel("eyes", width, height, K, np.eye(4))


def person_looking_at(person, p_world_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T_world_head, T_world_eyes)``: the nominal head turned toward a point; eyes as an optical frame."""
    p_head = person.T_world_head_nominal()[:3, 3]
    T_head = make_T(look_rotation(np.asarray(p_world_target) - p_head), p_head)
    return T_head, make_T(T_head[:3, :3] @ R_BODY_OPTICAL, person.eyes_world(T_head))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.pictures", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="face_to_face")
    ap.add_argument("--out", type=Path, default=Path("docs/img"))
    ap.add_argument("--look-at", default=None, help="object the person looks at (default: the first gaze target)")
    ap.add_argument("--fov-deg", type=float, default=90.0, help="horizontal field of view of the person picture")
    args = ap.parse_args(argv)

    sc = load_scenario(args.scenario)
    k, w = sc.knowledge, sc.world
    targets = [g.target for g in w.gazes if isinstance(g.target, str) and g.target != "robot"]
    target = args.look_at or (targets[0] if targets else k.objects[0].name)
    if target not in w.T_world_objects:
        print(f"--look-at: {target!r} is not an object of {sc.name} ({', '.join(w.T_world_objects)})", file=sys.stderr)
        return 2
    r = StereoRenderer(k)
    left, _ = r.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)

    person = k.person(w.person)
    T_head, T_eyes = person_looking_at(person, w.T_world_objects[target][:3, 3])
    cam = eyes_camera(640, 480, args.fov_deg)
    view = r.render_view(
        cam,
        T_eyes,
        w.T_world_objects,
        w.pan_rad,
        w.tilt_rad,
        T_world_heads={person.name: T_head},
        hide=(f"person/{person.name}/head",),
    )
    # The attentional cone around the line of sight (the head's X axis from the eyes).
    radius = int(round(cam.K[0, 0] * np.tan(np.radians(person.cone_deg) / 2.0)))
    centre = (int(round(cam.K[0, 2])), int(round(cam.K[1, 2])))
    view = np.ascontiguousarray(view)
    cv2.circle(view, centre, radius, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.drawMarker(view, centre, (255, 255, 255), cv2.MARKER_CROSS, 12, 1)

    args.out.mkdir(parents=True, exist_ok=True)
    for name, img in (("left", left), ("person", view)):
        path = args.out / f"{sc.name}_{name}.png"
        if not cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
            print(f"cannot write {path}", file=sys.stderr)
            return 1
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
