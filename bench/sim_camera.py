"""Benchmark of the simulator's camera rendering (sim/camera_render.py): prints a table.

    shared-attention bench sim_camera [--scenario face_to_face] [--frames 50]

Rows: the renderer's creation, one stereo pair at the scenario's resolution (clean; through
pyrender's own forward pass with one primitive a part, the reference that sim/gl_flat.py trims; with
4x multisampling, pyrender's default, for comparison; with noise and blur), a pair while an object
turns (re-shading every frame), and one 320x240 view; each with its time relative to the clean pair.
"""

from __future__ import annotations

import time

import numpy as np
from shared_attention.bench.timing import times_ms
from shared_attention.runtime.cli_args import CommandParser
from shared_attention.scene.transforms import make_T, rot_z
from shared_attention.sim.camera_render import StereoRenderer
from shared_attention.sim.world import load_scenario


def _times_ms(fn, frames: int) -> np.ndarray:
    """Per-frame times; the first, untimed call uploads meshes and textures."""
    frame = iter(range(frames + 1))
    return np.array(times_ms(lambda: fn(next(frame)), frames))


def main(argv: list[str] | None = None) -> int:
    ap = CommandParser(
        prog="shared-attention bench sim_camera",
        description="The simulator's camera rendering: milliseconds per stereo pair.",
    )
    ap.add_argument("--scenario", default="face_to_face", help="the scenario to render")
    ap.add_argument("--frames", type=int, default=50, help="timed renders per case")
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    k, w = sc.knowledge, sc.world
    cam = k.robot.cameras["left"]

    t0 = time.perf_counter()
    clean = StereoRenderer(k)
    clean.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)
    first_ms = (time.perf_counter() - t0) * 1e3
    noisy = StereoRenderer(k, noise_sigma=6.0, blur_px=0.8)
    msaa = StereoRenderer(k, samples=4)
    reference = StereoRenderer(k, pyrender_pass=True)
    name0 = k.objects[0].name

    def turning(i: int = 0) -> None:
        T = dict(w.T_world_objects)
        T[name0] = T[name0] @ make_T(rot_z(np.radians(2.0 * i)))
        clean.render_stereo(T, w.pan_rad, w.tilt_rad)

    K_small = np.array([[250.0, 0.0, 159.5], [0.0, 250.0, 119.5], [0.0, 0.0, 1.0]])
    T_view = k.robot.T_world_camera("left", w.pan_rad, w.tilt_rad)

    def pair(i: int = 0) -> None:
        clean.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)

    def reference_pair(i: int = 0) -> None:
        reference.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)

    def msaa_pair(i: int = 0) -> None:
        msaa.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)

    def noisy_pair(i: int = 0) -> None:
        noisy.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)

    def small_view(i: int = 0) -> None:
        clean.render_view((K_small, 320, 240), T_view)

    size = f"{cam.width}x{cam.height}"
    rows = [
        (f"stereo pair {size}", _times_ms(pair, args.frames)),
        (f"stereo pair {size}, pyrender's own pass", _times_ms(reference_pair, args.frames)),
        (f"stereo pair {size}, 4x multisampling", _times_ms(msaa_pair, args.frames)),
        (f"stereo pair {size}, noise 6 + blur 0.8", _times_ms(noisy_pair, args.frames)),
        (f"stereo pair {size}, object turning", _times_ms(turning, args.frames)),
        ("one view 320x240", _times_ms(small_view, args.frames)),
    ]
    print(f"{'case':44s} {'median ms':>10s} {'p95 ms':>8s} {'per s':>7s} {'ratio':>6s}")
    print(f"{'first pair (renderer + scene + upload)':44s} {first_ms:10.1f}")
    base = float(np.median(rows[0][1]))
    for name, t in rows:
        med = float(np.median(t))
        print(f"{name:44s} {med:10.1f} {float(np.percentile(t, 95)):8.1f} {1e3 / med:7.1f} {med / base:6.2f}")
    print("goal: none (the simulator stands in for the hardware; it is not under test)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
