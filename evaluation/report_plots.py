"""The results page's plots (``shared-attention report``), drawn from the commands' JSON alone.

- ``latency_plot``: each eval run's latency distribution (marker frame -> head target), with the
  loop's goal (median and p95) and the pass threshold; from ``latency_samples_ms``
  (evaluation/run_series.py).
- ``attention_plot``: one run's attention against the truth as a state timeline, a lane per person
  and source, each span coloured and labelled by the attended element's name (the viewer's colours,
  runtime/rerun_blueprint.py); from ``attention_timeline``.
- ``soak_plot``: a soak's resident memory per component over time, and each component's processor
  share per window.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from shared_attention.evaluation.plots import LATENCY_BUDGET_MS

#: a span narrower than this share of the timeline carries no text label (its colour says it)
LABEL_MIN_SHARE = 0.04
LANES = (("truth", "truth"), ("geo", "GEO"))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    _pyplot().close(fig)
    return out


def distinct_runs(rows: Sequence[dict]) -> list[dict]:
    """One row per (scenario, seed): a run's person rows share its latency samples."""
    seen, out = set(), []
    for r in rows:
        key = (r.get("spec", r.get("scenario")), r.get("seed"))
        if key not in seen and not r.get("pooled"):
            seen.add(key)
            out.append(r)
    return out


def latency_plot(rows: Sequence[dict], out: Path) -> Path:
    """Histograms (fraction of head targets) of each run's latency, the budget as a line."""
    runs = [r for r in distinct_runs(rows) if r.get("latency_samples_ms")]
    if not runs:
        raise ValueError("no run carries latency samples (latency_samples_ms)")
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4))
    top = max(float(np.percentile(r["latency_samples_ms"], 99.5)) for r in runs)
    bins = np.linspace(0.0, max(top, LATENCY_BUDGET_MS) * 1.05, 60)
    for r in runs:
        lat = np.asarray(r["latency_samples_ms"], dtype=float)
        weights = np.full(lat.size, 1.0 / lat.size)
        p50, p95 = np.percentile(lat, [50, 95])
        ax.hist(
            lat,
            bins=bins,
            weights=weights,
            histtype="step",
            lw=1.4,
            label=f"{r.get('scenario')} seed {r.get('seed', 0)}: median {p50:.1f}, p95 {p95:.1f} ms ({lat.size})",
        )
    ax.axvline(LATENCY_BUDGET_MS, color="red", ls=":", lw=1.2, label=f"pass threshold {LATENCY_BUDGET_MS:g} ms")
    ax.set_xlabel("latency ms (marker frame -> head target)")
    ax.set_ylabel("share of head targets")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    return _save(fig, out)


def timeline_run(rows: Sequence[dict]) -> dict | None:
    """The run whose attention timeline the page shows: the first with one (several persons first)."""
    runs = [r for r in distinct_runs(rows) if r.get("attention_timeline")]
    if not runs:
        return None
    return max(runs, key=lambda r: len(r["attention_timeline"]))


def spans(steps: Sequence[Sequence], end_s: float) -> list[tuple[float, float, str]]:
    """``[t_s, name]`` changes -> ``(start_s, length_s, name)`` spans up to ``end_s``."""
    out = []
    for k, (t, name) in enumerate(steps):
        t_next = steps[k + 1][0] if k + 1 < len(steps) else max(end_s, t)
        if t_next > t:
            out.append((float(t), float(t_next - t), str(name)))
    return out


def attention_plot(row: dict, out: Path) -> Path:
    """One lane per (person, truth | GEO): a span per attended element, named and coloured by name."""
    from shared_attention.runtime.rerun_blueprint import state_colour

    timeline = row.get("attention_timeline") or {}
    if not timeline:
        raise ValueError("the run carries no attention timeline (attention_timeline)")
    last = [s[-1][0] for lanes in timeline.values() for s in lanes.values() if s]
    end_s = max([float(row.get("duration_s") or 0.0), *last])
    lanes = [(p, key, label) for p in timeline for key, label in LANES]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(11, 0.7 * len(lanes) + 1.4))
    names: dict[str, tuple] = {}
    for i, (person, key, _) in enumerate(lanes):
        y = len(lanes) - 1 - i
        for start, length, name in spans(timeline[person].get(key, []), end_s):
            colour = tuple(c / 255 for c in state_colour(name))
            names.setdefault(name, colour)
            ax.broken_barh([(start, length)], (y - 0.35, 0.7), facecolors=colour, edgecolor="white", lw=0.5)
            if length >= LABEL_MIN_SHARE * end_s:
                ax.text(start + length / 2, y, name, ha="center", va="center", fontsize=8, color="white")
    ax.set_yticks(range(len(lanes)), [f"{p}: {label}" for p, _, label in reversed(lanes)])
    ax.set_xlim(0, end_s)
    ax.set_xlabel("scenario time s (from the first ground truth)")
    ax.grid(axis="x", alpha=0.3)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in names.values()]
    ax.legend(handles, list(names), fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.35), ncol=8)
    ax.set_title(
        f"{row.get('scenario')} seed {row.get('seed', 0)}: attended element, the truth against GEO", fontsize=10
    )
    return _save(fig, out)


def soak_plot(report: dict, out: Path) -> Path:
    """Top: each component's resident memory (MB) over time; bottom: its share of a core per window."""
    comps = report.get("components") or {}
    if not comps:
        raise ValueError("the soak report has no components")
    plt = _pyplot()
    fig, (mem, cpu) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for name, c in comps.items():
        trace = np.asarray(c.get("trace") or [], dtype=float).reshape(-1, 2)
        if len(trace):
            mem.plot(trace[:, 0], trace[:, 1], lw=1.2, label=f"{name} ({c.get('slope_mb_h', '-')} MB/h)")
    warmup = report.get("warmup_s")
    if warmup:
        mem.axvline(float(warmup), color="grey", ls="--", lw=0.8, label="end of warm-up")
    mem.set_ylabel("resident memory MB")
    mem.grid(alpha=0.3)
    mem.legend(fontsize=7, ncol=3)
    windows = report.get("windows") or []
    for name in sorted({n for w in windows for n in (w.get("cpu_pct") or {})}):
        xs, ys = [], []
        for w in windows:
            v = (w.get("cpu_pct") or {}).get(name)
            if v is not None:
                xs += [w["from_s"], w["to_s"]]
                ys += [v, v]
        cpu.plot(xs, ys, lw=1.2, label=name)
    cpu.set_ylabel("% of one core (per window)")
    cpu.set_xlabel("session time s")
    cpu.grid(alpha=0.3)
    if windows:
        cpu.legend(fontsize=7, ncol=4)
    fig.suptitle(f"soak {report.get('scenario')}: {report.get('duration_s', 0):.0f} s", fontsize=10)
    return _save(fig, out)
