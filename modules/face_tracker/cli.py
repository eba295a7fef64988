"""``shared-attention faces detect IMAGE_OR_VIDEO... [--camera CALIB.yaml] [--eye-span M] [--json FILE]``:
faces of photographs or videos, offline.

Prints, per image (per frame of a video), each face's box (pixels, OpenCV's convention), its
landmark count, the head's yaw, pitch and roll (deg, relative to facing the camera along the line
of sight; yaw to the person's left +, pitch down +, roll with the person's left side up +), the
pose's error estimate and, with a calibration, the head's position in the camera's optical frame
(m; without one, the position is not printed: an unknown focal length leaves the distance unknown).
``--json FILE`` writes a list with one object per image or frame (``-``: to stdout, instead of the
text). Each unreadable file is one line on stderr; exit status 1 if any failed, 2 on bad options.
"""

from __future__ import annotations

import argparse
import os
import sys

from shared_attention.modules.face_tracker.camera import Camera, CameraError, load_camera
from shared_attention.modules.face_tracker.faces import Face, faces_in_image
from shared_attention.modules.face_tracker.head_pose import DEFAULT_EYE_SPAN_M, FaceModel, default_K
from shared_attention.modules.face_tracker.networks import FaceNetworks, ModelMissing
from shared_attention.modules.face_tracker.sources import check_source, frames
from shared_attention.runtime.cli_args import STDOUT, CommandParser, JsonOut, add_json_argument
from shared_attention.scene.transforms import pose_from_T

#: a video's frames beyond this are not read (``--max-frames`` changes it)
MAX_FRAMES = 300


def _parser() -> argparse.ArgumentParser:
    p = CommandParser(prog="shared-attention faces", description="Face tools: head poses in photos or videos.")
    sub = p.add_subparsers(dest="command", required=True, metavar="TOOL", help="detect")
    d = sub.add_parser(
        "detect",
        help="detect faces and their head poses in images or videos",
        description="Detect faces (MediaPipe's BlazeFace and face mesh, run by LiteRT) and estimate each "
        "head's yaw, pitch and roll from the 468 landmarks (solvePnP against the face model).",
    )
    d.add_argument("inputs", nargs="+", metavar="IMAGE_OR_VIDEO", help="image files or video files")
    d.add_argument("--camera", metavar="CALIB.yaml", help="ROS camera_info YAML: adds each head's position")
    d.add_argument(
        "--eye-span",
        type=float,
        default=DEFAULT_EYE_SPAN_M,
        metavar="M",
        help=f"distance between the outer eye corners (m; default {DEFAULT_EYE_SPAN_M}, an adult's)",
    )
    d.add_argument("--max-frames", type=int, default=MAX_FRAMES, help=f"frames read per video (default {MAX_FRAMES})")
    add_json_argument(d, "one object per image or video frame (its faces, or its error)")
    return p


def face_json(f: Face, with_position: bool) -> dict:
    x0, y0, x1, y1 = (round(float(v), 1) for v in f.box.box_px)
    out: dict = {"box_px": [x0, y0, x1, y1], "score": round(f.box.score, 3)}
    out["landmarks"] = 0 if f.mesh is None else len(f.mesh.points_px)
    if f.ypr_deg is not None and f.pose is not None:
        out["yaw_deg"], out["pitch_deg"], out["roll_deg"] = (round(v, 2) for v in f.ypr_deg)
        out["err_deg"] = round(f.pose.err_deg, 2)
        if with_position:
            pos, q = pose_from_T(f.pose.T_camera_head)
            out["T_camera_head"] = {"position_m": [round(v, 4) for v in pos], "quat_xyzw": [round(v, 6) for v in q]}
            out["err_m"] = round(f.pose.err_m, 4)
    out["stale_reason"] = f.reason
    return out


def frames_of(path: str, max_frames: int):
    """``(frame index or None, RGB image)`` of an image file or a video file; ``ValueError`` naming
    the file when it is missing or unreadable."""
    kind = check_source(path)
    if kind not in ("image", "video"):
        raise ValueError(f"{path}: a {kind}, not an image or video file")
    for i, (_, image) in enumerate(frames(path)):
        if i >= max_frames:
            return
        yield (None if kind == "image" else i), image


def detect_inputs(paths: list[str], nets: FaceNetworks, model: FaceModel, cam: Camera | None, max_frames: int):
    results = []
    for path in paths:
        try:
            for frame, image in frames_of(path, max_frames):
                h, w = image.shape[:2]
                if cam is not None and (w, h) != (cam.width, cam.height):
                    raise ValueError(f"{path}: image is {w}x{h}, the calibration {cam.width}x{cam.height}")
                K, D = (cam.K, cam.D) if cam is not None else (default_K(w, h), None)
                faces = faces_in_image(nets, image, model, K, D)
                r = {"image": path} | ({} if frame is None else {"frame": frame})
                results.append(r | {"faces": [face_json(f, cam is not None) for f in faces]})
        except ValueError as e:
            results.append({"image": path, "error": str(e)})
    return results


def _print_text(results: list[dict]) -> None:
    for r in results:
        if "error" in r:
            continue
        where = r["image"] + (f" frame {r['frame']}" if "frame" in r else "")
        print(f"{where}: {len(r['faces'])} face(s)")
        for f in r["faces"]:
            x0, y0, x1, y1 = f["box_px"]
            line = f"  box ({x0:.0f},{y0:.0f})-({x1:.0f},{y1:.0f})  {f['landmarks']} landmarks"
            if "yaw_deg" in f:
                line += f"  yaw {f['yaw_deg']:+.1f}  pitch {f['pitch_deg']:+.1f}  roll {f['roll_deg']:+.1f} deg"
                line += f"  err {f['err_deg']:.1f} deg"
            if "T_camera_head" in f:
                x, y, z = f["T_camera_head"]["position_m"]
                line += f"  p_cam ({x:.3f},{y:.3f},{z:.3f}) m"
            if f["stale_reason"]:
                line += f"  ({f['stale_reason']})"
            print(line)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.max_frames < 1:
        print(f"error: --max-frames {args.max_frames} must be >= 1", file=sys.stderr)
        return 2
    try:
        model = FaceModel.for_person(eye_span_m=args.eye_span)
        cam = load_camera(args.camera) if args.camera else None
        nets = FaceNetworks()
    except (ValueError, CameraError, ModelMissing) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    results = detect_inputs(args.inputs, nets, model, cam, args.max_frames)
    try:
        if args.json != STDOUT:
            _print_text(results)
        JsonOut(args.json).write(results)
        sys.stdout.flush()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    for r in results:
        if "error" in r:
            print(f"error: {r['error']}", file=sys.stderr)
    return 1 if any("error" in r for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
