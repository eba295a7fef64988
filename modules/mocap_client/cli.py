"""``shared-attention mocap c3d FILE --markers A,B,C[,D...] [--json OUT]``: head pose per frame.

Without ``--cap`` the cap model is calibrated from the recording itself: the markers' median layout
over the first 30 frames where all are valid (``cap_model.robust_layout``), in a head frame with its
origin at their centroid, X from the back markers toward the front ones (levelled), Z up
(``cap_model.from_static_markers``). Front and back markers come from ``--front``/``--back``, else
from known names (Plug-in Gait LFHD RFHD / LBHD RBHD, Motion Analysis FHEA / RHEA). A 3-marker set
with other names is refused: which marker is in front cannot be guessed (the first and last listed
gave a gaze 70 deg off on a real skin set): give ``--front``/``--back`` or ``--cap``. With 4 or more
unknown names the first and the last listed are taken, with a warning.

The up axis comes from ``--up``, else from the data (sources/c3d.py: where the head markers stand
highest above the others), with a warning whenever ``POINT:Y_SCREEN`` is missing or overruled. A
file with fewer frames than it declares is an error (exit 1) unless ``--allow-truncated``.
``--unlabelled`` drops the labels and shuffles the points, to check the identification on real data.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from shared_attention.modules.mocap_client.cap_model import CapModel, CapModelError
from shared_attention.modules.mocap_client.recording_cap import calibrate_from_recording, front_back, load_cap
from shared_attention.modules.mocap_client.sources.c3d import C3DError, read_c3d
from shared_attention.modules.mocap_client.tracker import PersonTracker, TrackerConfig
from shared_attention.runtime.cli_args import STDOUT, CommandParser, JsonOut, add_json_argument
from shared_attention.scene.transforms import pose_from_T


def track_recording(
    points: np.ndarray,
    markers: list[str],
    cap: CapModel,
    stamps_ns: list[int],
    frame_numbers: list[int],
    unlabelled: bool = False,
    seed: int = 0,
    config: TrackerConfig | None = None,
) -> list[dict]:
    """One entry per frame: the head pose, gaze and quality (stale frames keep the last pose)."""
    tr = PersonTracker(cap, config)
    rng = np.random.default_rng(seed)
    entries = []
    for i in range(points.shape[0]):
        p = points[i]
        labels: list[str] | None = list(markers)
        if unlabelled:
            p = p[rng.permutation(len(p))]
            labels = None
        out = tr.step(stamps_ns[i], p, labels)
        e: dict = {"frame": int(frame_numbers[i]), "stamp_ns": int(stamps_ns[i])}
        if out is None:
            e.update(position=None, quat_xyzw=None, gaze_dir=None, stale=True, rms_mm=None, markers_used=0, age_s=None)
        else:
            pos, q = pose_from_T(out.T_world_head)
            e.update(
                position=list(pos),
                quat_xyzw=list(q),
                gaze_dir=[float(x) for x in out.gaze_dir],
                stale=bool(out.stale),
                rms_mm=round(float(out.rms_mm), 4),
                markers_used=int(out.markers_used),
                age_s=round(float(out.age_s), 6),
            )
        entries.append(e)
    return entries


def cmd_c3d(a: argparse.Namespace) -> int:
    markers = [m.strip() for m in a.markers.split(",") if m.strip()]
    if len(markers) < 3:
        print("error: --markers needs 3 or more names", file=sys.stderr)
        return 2

    def warn(text: str) -> None:
        print(f"warning: {text}", file=sys.stderr)

    try:
        rec = read_c3d(a.file, a.up, markers)
        for w in rec.warnings:
            if not (rec.truncated and not a.allow_truncated and "truncated" in w):
                warn(w)
        if rec.truncated and not a.allow_truncated:
            print(
                f"error: {a.file}: truncated: {rec.n_frames} of {rec.frames_declared} frames read "
                f"(--allow-truncated uses what is there)",
                file=sys.stderr,
            )
            return 1
        pts = rec.select(markers)
        if a.cap:
            cap = load_cap(a.cap, markers)
            pts = rec.select(list(cap.labels))
            markers = list(cap.labels)
        else:
            f, b = front_back(
                markers, a.front.split(",") if a.front else None, a.back.split(",") if a.back else None, warn
            )
            cap = calibrate_from_recording(pts, markers, f, b)
    except (C3DError, CapModelError, OSError, KeyError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    stamps = [rec.stamp_ns(i) for i in range(rec.n_frames)]
    frames = [rec.first_frame + i for i in range(rec.n_frames)]
    entries = track_recording(pts, markers, cap, stamps, frames, a.unlabelled)
    if a.json:
        JsonOut(a.json).write(
            {
                "file": str(a.file),
                "rate_hz": rec.rate_hz,
                "units": rec.units,
                "up_axis": rec.up_axis,
                "cap": cap.to_dict(),
                "frames": entries,
            }
        )
    else:
        print(
            f"{'frame':>6} {'x_m':>8} {'y_m':>8} {'z_m':>8} {'yaw_deg':>8} {'pitch_deg':>9} "
            f"{'rms_mm':>7} {'used':>4} stale"
        )
        for e in entries:
            if e["position"] is None:
                print(f"{e['frame']:>6} {'-':>8} {'-':>8} {'-':>8} {'-':>8} {'-':>9} {'-':>7} {0:>4} yes")
                continue
            g = e["gaze_dir"]
            yaw, pitch = np.degrees(np.arctan2(g[1], g[0])), np.degrees(np.arcsin(np.clip(g[2], -1, 1)))
            x, y, z = e["position"]
            print(
                f"{e['frame']:>6} {x:8.3f} {y:8.3f} {z:8.3f} {yaw:8.1f} {pitch:9.1f} {e['rms_mm']:7.2f} "
                f"{e['markers_used']:>4} {'yes' if e['stale'] else 'no'}"
            )
    posed = [e for e in entries if e["position"] is not None]
    z = [e["position"][2] for e in posed]
    if z and not 0.3 <= float(np.median(z)) <= 2.5:
        warn(
            f"the head is {np.median(z):.2f} m above the floor (median), outside [0.3, 2.5] m: "
            f"is the up axis ({rec.up_axis}) right? --up overrides"
        )
    rms = [e["rms_mm"] for e in posed if not e["stale"]]
    mean, worst = (np.mean(rms), np.max(rms)) if rms else (float("nan"), float("nan"))
    n_stale = sum(e["stale"] for e in entries)
    print(
        f"{a.file}: {len(entries)} frames, {len(posed)} with a pose, {n_stale} stale, "
        f"rms {mean:.2f} mm mean, {worst:.2f} max",
        file=sys.stdout if a.json and a.json != STDOUT else sys.stderr,
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = CommandParser(
        prog="shared-attention mocap", description="Motion-capture tools: head poses from a C3D recording."
    )
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="TOOL", help="c3d")
    c = sub.add_parser(
        "c3d", help="head pose per frame of a C3D recording", description="Head pose per frame of a C3D recording."
    )
    c.add_argument("file", metavar="FILE", help="the C3D recording")
    c.add_argument("--markers", required=True, help="head markers, comma separated (3 or more)")
    add_json_argument(c, "the per-frame poses, the cap model and the file's axes (instead of the table)")
    c.add_argument("--cap", help="a cap model JSON (else calibrated from the recording)")
    c.add_argument("--front", help="front markers, comma separated")
    c.add_argument("--back", help="back markers, comma separated")
    c.add_argument(
        "--up",
        choices=("x", "y", "z", "-x", "-y", "-z"),
        help="the file's up axis (default: from the data, see sources/c3d.py; use --up=-z for a sign)",
    )
    c.add_argument(
        "--allow-truncated", action="store_true", help="use a file with fewer frames than it declares (else: error)"
    )
    c.add_argument("--unlabelled", action="store_true", help="ignore labels, shuffle: test identification")
    a = ap.parse_args(argv)
    try:
        return cmd_c3d(a)
    except BrokenPipeError:  # | head: the reader went away
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
