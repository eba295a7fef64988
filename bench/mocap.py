"""Benchmark: marker frames per second through identification, fit and filter, and head orientation
error against the truth, for marker noise 0.5 / 1 / 2 mm and dropout 0 / 20 / 40 %.

Truth: the face_to_face person's cap (scene knowledge), random smooth head motion (sums of sinusoids,
yaw +-35 deg, pitch +-15 deg, roll +-5 deg, sway +-3 cm, up to ~1.5 rad/s), 120 Hz. Each frame: Gaussian
noise on every marker, each marker dropped with the dropout probability, 2 stray markers, shuffled,
unlabelled. ``shared-attention bench mocap [--duration S] [--seed N]``.

Several persons (``--persons N --markers M``): N random caps (5 markers, distinct distances), heads
0.3 m apart around a table, each with its own random motion, in one unlabelled cloud padded with strays
to M points; the ``MultiTracker`` identifies every cap and the row reports frames/s and, per pose
given, whether it is the right person's: within 5 cm of that person's true head (the next head is
0.3 m away) and within 30 deg of its orientation (a cap labelled wrongly turns the head far more; three
markers 3 cm apart with 2 mm noise legitimately err by up to ~20 deg).
"""

from __future__ import annotations

import time

import numpy as np
from shared_attention.bench.timing import Goal, goal_cells, goal_fields, write_json_rows
from shared_attention.modules.mocap_client.cap_model import CapModel, from_person
from shared_attention.modules.mocap_client.pose_filter import rot_exp, rot_log
from shared_attention.modules.mocap_client.tracker import MultiTracker, PersonTracker, TrackerConfig
from shared_attention.runtime.cli_args import CommandParser, add_json_argument
from shared_attention.scene.scenario import load_knowledge

RATE_HZ = 120.0
#: The design's budget: at least 1000 marker frames per second through
#: the head fit, several persons in a lab's cloud (4 caps in 300 points) included.
GOAL_FPS = Goal(1000, at_most=False)
#: The goal for one 5-marker cap, unlabelled, 2 strays, at 0.5 mm and any dropout.
GOAL_FPS_ONE_CAP = Goal(5000, at_most=False)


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


def random_caps(count: int, rng: np.random.Generator, markers: int = 5, tries: int = 20000) -> list[CapModel]:
    """``count`` caps of ``markers`` markers on the top of a 0.1 m head, each with inter-marker
    distances >= 30 mm that differ by >= 8 mm (unambiguous by themselves)."""
    caps: list[CapModel] = []
    iu = np.triu_indices(markers, 1)
    for _ in range(tries):
        if len(caps) == count:
            break
        az = rng.uniform(-np.pi, np.pi, markers)
        el = rng.uniform(np.radians(25), np.radians(75), markers)
        p = 0.11 * np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        d = np.linalg.norm(p[:, None] - p[None], axis=2)[iu]
        if d.min() < 0.03 or np.diff(np.sort(d)).min() < 0.008:
            continue
        name = f"p{len(caps) + 1}"
        caps.append(CapModel(name, tuple(f"{name}_C{i + 1}" for i in range(markers)), p, np.array([0.085, 0, 0.02])))
    if len(caps) < count:
        raise RuntimeError(f"could not draw {count} distinct caps")
    return caps


def seat_heads(count: int, spacing_m: float = 0.3) -> list[np.ndarray]:
    """Nominal head poses on a line ``spacing_m`` apart (the closest a table allows), facing +X."""
    out = []
    for k in range(count):
        T = np.eye(4)
        T[:3, 3] = [0.0, (k - (count - 1) / 2) * spacing_m, 1.2]
        out.append(T)
    return out


def multi_cloud(
    caps: list[CapModel],
    truths: list[np.ndarray],
    i: int,
    noise_m: float,
    dropout: float,
    strays: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, list[int]]:
    """Frame ``i``: every cap's markers (noise, dropout), ``strays`` points around the heads, shuffled;
    and how many markers of each cap are in it."""
    parts, seen = [], []
    for cap, truth in zip(caps, truths, strict=True):
        m = cap.p_head_markers @ truth[i, :3, :3].T + truth[i, :3, 3] + rng.normal(0, noise_m, (cap.n, 3))
        m = m[rng.random(cap.n) >= dropout]
        parts.append(m)
        seen.append(len(m))
    centre = np.mean([t[i, :3, 3] for t in truths], axis=0)
    half = np.array([0.6, 0.3 * len(caps), 0.4])
    parts.append(centre + rng.uniform(-half, half, (strays, 3)))
    cloud = np.vstack(parts)
    return cloud[rng.permutation(len(cloud))], seen


def run_multi(
    persons: int,
    total_markers: int,
    n_frames: int,
    noise_m: float,
    dropout: float,
    seed: int,
    strays: int | None = None,
) -> dict:
    """Several caps in one cloud through ``MultiTracker``: frames/s and pose correctness per person."""
    rng = np.random.default_rng(seed)
    caps = random_caps(persons, rng)
    truths = [head_motion(T0, n_frames, rng) for T0 in seat_heads(persons)]
    if strays is None:
        strays = max(0, total_markers - sum(c.n for c in caps))
    frames = [multi_cloud(caps, truths, i, noise_m, dropout, strays, rng) for i in range(n_frames)]
    mt = MultiTracker(caps)
    outs = []
    t0 = time.perf_counter()
    for i, (cloud, _) in enumerate(frames):
        outs.append(mt.step(int(i * 1e9 / RATE_HZ), cloud))
    dt = time.perf_counter() - t0
    index = {c.person: k for k, c in enumerate(caps)}
    posed = correct = wrong = visible = posed_visible = 0
    for i, frame_outs in enumerate(outs):
        for o in frame_outs:
            k = index[o.person]
            if frames[i][1][k] >= 3:
                visible += 1
            if o.stale:
                continue
            posed += 1
            T = truths[k][i]
            ok = np.linalg.norm(T[:3, 3] - o.T_world_head[:3, 3]) < 0.05 and np.linalg.norm(
                rot_log(T[:3, :3].T @ o.T_world_head[:3, :3])
            ) < np.radians(30)
            correct += ok
            wrong += not ok
            posed_visible += frames[i][1][k] >= 3
    return {
        "fps": n_frames / dt,
        "posed": posed,
        "correct": correct,
        "wrong": wrong,
        "visible": visible,
        "correct_pct": 100.0 * correct / max(posed, 1),
        "posed_of_visible_pct": 100.0 * posed / max(visible, 1),
        "points": int(np.mean([len(f[0]) for f in frames])),
    }


def main_multi(persons: list[int], markers: int, seconds: float, seed: int, json_out: str | None = None) -> int:
    n = int(seconds * RATE_HZ)
    rows = []
    for count in persons:
        r = run_multi(count, markers, n, 0.001, 0.2, seed)
        rows.append({"persons": count, "markers": markers, **r, **goal_fields(GOAL_FPS, r["fps"])})
    if _emit_json(rows, json_out):
        return 0
    print(
        f"mocap_client, several persons in one unlabelled cloud ({n} frames per case at {RATE_HZ:g} Hz, "
        f"heads 0.3 m apart, 1 mm noise, 20 % dropout, padded with strays to {markers} points)"
    )
    print(
        f"{'persons':>7} {'points':>6} {'frames/s':>9} {'posed_%':>7} {'correct_%':>9} {'wrong':>5} "
        f"{'goal':>8} {'meets':>5}"
    )
    for r in rows:
        goal, meets = goal_cells(GOAL_FPS, r["fps"])
        print(
            f"{r['persons']:7d} {r['points']:6d} {r['fps']:9.0f} {r['posed_of_visible_pct']:7.1f} "
            f"{r['correct_pct']:9.2f} {r['wrong']:5d} {goal:>8} {meets:>5}"
        )
    return 0


def _emit_json(rows: list[dict], json_out: str | None) -> bool:
    """``write_json_rows`` when asked; whether the table is left out (the rows went to stdout)."""
    if json_out is not None:
        write_json_rows(rows, json_out)
    return json_out == "-"


def main(argv: list[str] | None = None) -> int:
    ap = CommandParser(
        prog="shared-attention bench mocap",
        description="Marker frames a second through identification, fit and filter, and the head orientation error.",
    )
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per case (120 Hz)")
    ap.add_argument("--seed", type=int, default=1, help="the random seed of the motion, noise and dropout")
    ap.add_argument("--scenario", default="face_to_face", help="the scenario whose person's cap is used")
    ap.add_argument(
        "--persons", default=None, help="several caps in one cloud: comma-separated person counts (e.g. 2,4)"
    )
    ap.add_argument("--markers", type=int, default=300, help="points per cloud with --persons (strays pad)")
    add_json_argument(ap, "one row per case (instead of the table with '-')")
    a = ap.parse_args(argv)
    if a.persons:
        try:
            counts = [int(x) for x in a.persons.split(",")]
        except ValueError:
            ap.error(f"--persons {a.persons!r}: expected comma-separated integers")
        if any(c < 1 or c > 8 for c in counts):
            ap.error(f"--persons {a.persons!r}: each count must be 1 to 8")
        return main_multi(counts, a.markers, min(a.duration, 10.0), a.seed, a.json)
    person = load_knowledge(a.scenario).persons[0]
    cap = from_person(person)
    T0 = person.T_world_head_nominal()
    n = int(a.duration * RATE_HZ)
    rows = []
    for noise in (0.5, 1.0, 2.0):
        for drop in (0.0, 0.2, 0.4):
            rng = np.random.default_rng(a.seed)
            truth = head_motion(T0, n, rng)
            r = run_case(cap, truth, noise * 1e-3, drop, rng)
            goal = GOAL_FPS_ONE_CAP if noise == 0.5 else GOAL_FPS
            rows.append({"noise_mm": noise, "dropout": drop, **r, **goal_fields(goal, r["fps"])})
    lags = {w: lag_ms(cap, T0, w) for w in (0.25, 1.0, 3.0)}
    if _emit_json(rows + [{"filter_lag_ms": {str(w): v for w, v in lags.items()}}], a.json):
        return 0
    print(
        f"mocap_client: {a.scenario} cap ({cap.n} markers), {n} frames per case at {RATE_HZ:g} Hz, "
        "unlabelled, shuffled, 2 strays"
    )
    print(
        f"{'noise_mm':>8} {'dropout':>7} {'frames/s':>9} {'orient_rms_deg':>14} {'p95_deg':>7} "
        f"{'unfiltered_deg':>14} {'pos_rms_mm':>10} {'stale_%':>7} {'goal':>8} {'meets':>5}"
    )
    for r in rows:
        goal, meets = goal_cells(GOAL_FPS_ONE_CAP if r["noise_mm"] == 0.5 else GOAL_FPS, r["fps"])
        print(
            f"{r['noise_mm']:8.1f} {r['dropout'] * 100:6.0f}% {r['fps']:9.0f} {r['rms_deg']:14.3f} "
            f"{r['p95_deg']:7.3f} {r['raw_rms_deg']:14.3f} {r['pos_rms_mm']:10.2f} {r['stale_pct']:7.1f} "
            f"{goal:>8} {meets:>5}"
        )
    print("filter lag (steady yaw, noise-free): " + ", ".join(f"{w:g} rad/s: {v:.1f} ms" for w, v in lags.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
