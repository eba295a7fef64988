"""Benchmark: marker frames per second through identification, fit and filter, and head orientation
error against the truth, for marker noise 0.5 / 1 / 2 mm and dropout 0 / 20 / 40 %.

Truth: the face_to_face person's cap (scene knowledge), random smooth head motion (sums of sinusoids,
yaw +-35 deg, pitch +-15 deg, roll +-5 deg, sway +-3 cm, up to ~1.5 rad/s), 120 Hz. Each frame: Gaussian
noise on every marker, each marker dropped with the dropout probability, 2 stray markers, shuffled,
unlabelled. ``shared-attention bench mocap [--seconds S] [--seed N]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench.timing import Goal, goal_cells
from modules.mocap_client.cap_model import from_person
from modules.mocap_client.pose_filter import rot_exp, rot_log
from modules.mocap_client.tracker import PersonTracker, TrackerConfig
from scene.scenario import load_knowledge

RATE_HZ = 120.0
#: The budget of ../shared/DESIGN.md: at least 1000 marker frames per second through the head fit.
GOAL_FPS = Goal(1000, at_most=False)


def head_motion(T0: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 4, 4) smooth random head poses around ``T0``."""
    t = np.arange(n) / RATE_HZ
    amp = np.array([np.radians(5), np.radians(15), np.radians(35)])
    ang = np.zeros((n, 3))
    pos = np.zeros((n, 3))
    for k in range(3):
        for f in rng.uniform(0.05, 0.5, 3):
            ang[:, k] += amp[k] / 3 * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
            pos[:, k] += 0.01 * np.sin(2 * np.pi * f * 0.7 * t + rng.uniform(0, 2 * np.pi))
    T = np.repeat(T0[None], n, axis=0)
    for i in range(n):
        T[i, :3, :3] = T0[:3, :3] @ rot_exp(ang[i])
        T[i, :3, 3] += pos[i]
    return T


def run_case(
    cap,
    truth: np.ndarray,
    noise_m: float,
    dropout: float,
    rng: np.random.Generator,
    config: TrackerConfig | None = None,
    strays: int = 2,
) -> dict:
    n = len(truth)
    frames = []
    for i in range(n):
        m = cap.p_head_markers @ truth[i, :3, :3].T + truth[i, :3, 3] + rng.normal(0, noise_m, (cap.n, 3))
        m = m[rng.random(cap.n) >= dropout]
        m = np.vstack([m, truth[i, :3, 3] + rng.uniform(-0.6, 0.6, (strays, 3))])
        frames.append(m[rng.permutation(len(m))])
    tr = PersonTracker(cap, config)
    outs = []
    t0 = time.perf_counter()
    for i, m in enumerate(frames):
        outs.append(tr.step(int(i * 1e9 / RATE_HZ), m))
    dt = time.perf_counter() - t0
    err, raw, perr, stale = [], [], [], 0
    for i, o in enumerate(outs):
        if o is None:
            continue
        stale += o.stale
        if i < RATE_HZ * 0.5 or o.stale:
            continue
        err.append(np.linalg.norm(rot_log(truth[i, :3, :3].T @ o.T_world_head[:3, :3])))
        raw.append(np.linalg.norm(rot_log(truth[i, :3, :3].T @ o.T_fit[:3, :3])))
        perr.append(np.linalg.norm(truth[i, :3, 3] - o.T_world_head[:3, 3]))
    rms = lambda x: float(np.degrees(np.sqrt(np.mean(np.square(x))))) if x else float("nan")  # noqa: E731
    p95 = float(np.degrees(np.percentile(err, 95))) if err else float("nan")
    pos = float(np.sqrt(np.mean(np.square(perr))) * 1000) if perr else float("nan")
    return {
        "fps": n / dt,
        "rms_deg": rms(err),
        "raw_rms_deg": rms(raw),
        "p95_deg": p95,
        "pos_rms_mm": pos,
        "stale_pct": 100.0 * stale / n,
        "searches": tr.searches,
    }


def lag_ms(cap, T0: np.ndarray, rate_rad_s: float, config: TrackerConfig | None = None) -> float:
    """Steady-state lag of the filter for a constant yaw rate, noise-free (ms)."""
    n = int(RATE_HZ * 2)
    tr = PersonTracker(cap, config)
    errs = []
    for i in range(n):
        T = T0.copy()
        T[:3, :3] = T0[:3, :3] @ rot_exp(np.array([0, 0, rate_rad_s * i / RATE_HZ]))
        o = tr.step(int(i * 1e9 / RATE_HZ), cap.p_head_markers @ T[:3, :3].T + T[:3, 3])
        if i > n // 2:
            errs.append(np.linalg.norm(rot_log(T[:3, :3].T @ o.T_world_head[:3, :3])))
    return float(np.mean(errs) / rate_rad_s * 1000)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="shared-attention bench mocap", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per case (120 Hz)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scenario", default="face_to_face")
    a = ap.parse_args(argv)
    person = load_knowledge(a.scenario).persons[0]
    cap = from_person(person)
    T0 = person.T_world_head_nominal()
    n = int(a.seconds * RATE_HZ)
    print(
        f"mocap_client: {a.scenario} cap ({cap.n} markers), {n} frames per case at {RATE_HZ:g} Hz, "
        "unlabelled, shuffled, 2 strays"
    )
    print(
        f"{'noise_mm':>8} {'dropout':>7} {'frames/s':>9} {'orient_rms_deg':>14} {'p95_deg':>7} "
        f"{'unfiltered_deg':>14} {'pos_rms_mm':>10} {'stale_%':>7} {'goal':>8} {'meets':>5}"
    )
    for noise in (0.5, 1.0, 2.0):
        for drop in (0.0, 0.2, 0.4):
            rng = np.random.default_rng(a.seed)
            truth = head_motion(T0, n, rng)
            r = run_case(cap, truth, noise * 1e-3, drop, rng)
            goal, meets = goal_cells(GOAL_FPS, r["fps"])
            print(
                f"{noise:8.1f} {drop * 100:6.0f}% {r['fps']:9.0f} {r['rms_deg']:14.3f} {r['p95_deg']:7.3f} "
                f"{r['raw_rms_deg']:14.3f} {r['pos_rms_mm']:10.2f} {r['stale_pct']:7.1f} {goal:>8} {meets:>5}"
            )
    lags = ", ".join(f"{w:g} rad/s: {lag_ms(cap, T0, w):.1f} ms" for w in (0.25, 1.0, 3.0))
    print(f"filter lag (steady yaw, noise-free): {lags}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
