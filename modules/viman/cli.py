"""``shared-attention tags detect IMAGE... [--family F] [--decimate D] [--sigma S] [--refine-edges 0|1]
[--camera CALIB.yaml --tag-size M] [--json FILE]``: AprilTag detections of image files, offline.

Prints, per image, each tag's id, its corners in the AprilTag 3 library's order and its centre
(pixels, OpenCV's convention: pixel centres at integer coordinates, i.e. the library's values minus
0.5), and with a calibration its pose in the camera's optical frame (IPPE, refined). Images are
decoded straight to grey, as the library's own tests do. ``--json FILE`` writes a list with one
object per image (``-``: to stdout, instead of the text): ``{"image": PATH, "detections": [...]}``
(``"error"`` instead when the image cannot be used). Each error is printed once, on stderr,
naming the file; exit status 1 if any image failed.
An image that decimation would leave under 16 px a side is refused (the C library crashes on it).
A closed pipe (``| head``) ends the output quietly.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from shared_attention.modules.viman.detect import FAMILIES, DetectorOptions, TagDetector
from shared_attention.modules.viman.sources import read_image
from shared_attention.modules.viman.tag_pose import mono_tag_pose, normalize
from shared_attention.runtime.cli_args import STDOUT, CommandParser, JsonOut, add_json_argument
from shared_attention.scene.calibration import Calibration, CalibrationError, load_calibration
from shared_attention.scene.transforms import pose_from_T


def _parser() -> argparse.ArgumentParser:
    p = CommandParser(prog="shared-attention tags", description="AprilTag tools: detect tags in image files, offline.")
    sub = p.add_subparsers(dest="command", required=True, metavar="TOOL", help="detect")
    d = sub.add_parser(
        "detect",
        help="detect AprilTags in image files",
        description="Detect AprilTags in image files (decoded straight to grey). Corners and centres are in "
        "pixels in OpenCV's convention: the centre of the top-left pixel is (0, 0), so each value "
        "is the AprilTag library's own minus 0.5. Corners come in the library's order.",
    )
    d.add_argument("images", nargs="+", metavar="IMAGE", help="image files (PNG, JPEG, PGM...)")
    d.add_argument("--family", default="tag36h11", choices=FAMILIES, help="the tag family (default tag36h11)")
    d.add_argument(
        "--decimate",
        type=float,
        default=DetectorOptions.decimate,
        help="quad decimation (>= 1); images must keep 16 px a side after it",
    )
    d.add_argument(
        "--sigma", type=float, default=DetectorOptions.sigma, help="Gaussian blur before detection (px; 0: none)"
    )
    d.add_argument("--refine-edges", type=int, choices=(0, 1), default=1, help="1: snap the quads' edges (default)")
    d.add_argument("--camera", metavar="CALIB.yaml", help="ROS camera_info YAML: adds each tag's pose")
    d.add_argument("--tag-size", type=float, metavar="M", help="edge of the tag's black square (m)")
    add_json_argument(d, "one object per image (its detections, or its error)")
    return p


def detect_images(
    paths: list[str], options: DetectorOptions, cal: Calibration | None = None, tag_size_m: float | None = None
) -> list[dict]:
    """One result per image: ``{"image", "detections"}`` or ``{"image", "error"}``."""
    det = TagDetector(options, slot="cli")
    results = []
    for path in paths:
        try:
            img = read_image(path, grey=True)
            if cal is not None and (img.shape[1], img.shape[0]) != (cal.width, cal.height):
                raise ValueError(
                    f"{path}: image is {img.shape[1]}x{img.shape[0]}, the calibration {cal.width}x{cal.height}"
                )
            dets = det.detect(img)
        except ValueError as e:
            msg = str(e)
            results.append({"image": path, "error": msg if msg.startswith(str(path)) else f"{path}: {msg}"})
            continue
        out = []
        for d in dets:
            j = d.to_json()
            if cal is not None and tag_size_m is not None:
                m = mono_tag_pose(normalize(d.corners_px, cal), tag_size_m, float(cal.K[0, 0]))
                pos, q = pose_from_T(m.T_cam_tag)
                j["pose"] = {
                    "T_camera_tag": {"position_m": [round(x, 5) for x in pos], "quat_xyzw": [round(x, 6) for x in q]},
                    "distance_m": round(float(np.linalg.norm(pos)), 4),
                    "error_px": round(m.error_px, 3),
                    "ambiguous": m.ambiguous,
                }
            out.append(j)
        results.append({"image": path, "detections": out})
    return results


def _print_text(results: list[dict]) -> None:
    for r in results:
        if "error" in r:
            continue  # on stderr, once (main)
        print(f"{r['image']}: {len(r['detections'])} tag(s)")
        for d in r["detections"]:
            corners = " ".join(f"({u:.1f},{v:.1f})" for u, v in d["corners"])
            line = f"  id {d['id']:4d}  centre ({d['center'][0]:.1f},{d['center'][1]:.1f})  corners {corners}"
            if "pose" in d:
                p = d["pose"]
                x, y, z = p["T_camera_tag"]["position_m"]
                line += f"  p_cam ({x:.3f},{y:.3f},{z:.3f}) m  err {p['error_px']:.2f} px"
                line += "  (ambiguous)" if p["ambiguous"] else ""
            print(line)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if (args.camera is None) != (args.tag_size is None):
        print("error: --camera and --tag-size go together", file=sys.stderr)
        return 2
    if args.tag_size is not None and not 0.0 < args.tag_size < 10.0:
        print(f"error: --tag-size {args.tag_size} must be in (0, 10) m", file=sys.stderr)
        return 2
    try:
        options = DetectorOptions(args.family, args.decimate, args.sigma, bool(args.refine_edges)).validated()
        cal = load_calibration(args.camera) if args.camera else None
    except (ValueError, CalibrationError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    results = detect_images(args.images, options, cal, args.tag_size)
    try:
        if args.json != STDOUT:
            _print_text(results)
        JsonOut(args.json).write(results)
        sys.stdout.flush()
    except BrokenPipeError:  # the reader went away (| head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 0
    for r in results:
        if "error" in r:
            print(f"error: {r['error']}", file=sys.stderr)
    return 1 if any("error" in r for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
