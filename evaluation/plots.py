"""One picture per evaluated run (``eval --plots DIR``): for each person, GEO's attention against
the ground truth over time with the reaction markers, and the end-to-end latency below.

Reads the session's ``Recorder`` (evaluation/monitor.py) and its scores (evaluation/scoring.py);
times are the messages' ``stamp_ns``, in seconds from the first ground truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

LATENCY_BUDGET_MS = 50.0


def _steps(samples, t0_ns: int, value) -> tuple[np.ndarray, list[str]]:
    msgs = sorted((s.msg for s in samples), key=lambda m: m.stamp_ns)
    return np.array([(m.stamp_ns - t0_ns) * 1e-9 for m in msgs]), [value(m) for m in msgs]


def plot_run(rec, summary: dict, out: Path) -> Path:
    """Write ``out`` (PNG) and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    truth_all = [s for s in rec.truth]
    if not truth_all:
        raise ValueError("no ground truth was recorded: nothing to plot")
    t0 = min(s.msg.stamp_ns for s in truth_all)
    persons = sorted({s.msg.person for s in truth_all})
    fig, axes = plt.subplots(
        len(persons) + 1,
        1,
        figsize=(11, 2.6 * len(persons) + 2.4),
        sharex=True,
        gridspec_kw={"height_ratios": [3] * len(persons) + [2]},
    )
    axes = np.atleast_1d(axes)
    for ax, person in zip(axes, persons, strict=False):
        truth = [s for s in truth_all if s.msg.person == person]
        att = [s for s in rec.attention if s.msg.person == person]
        t_truth, v_truth = _steps(truth, t0, lambda m: m.attended or "none")
        t_att, v_att = _steps(att, t0, lambda m: m.name or "none")
        shared = np.array([m.shared for m in sorted((s.msg for s in att), key=lambda m: m.stamp_ns)], dtype=bool)
        names = ["none"] + sorted({*v_truth, *v_att} - {"none"})
        level = {n: i for i, n in enumerate(names)}
        ax.step(
            t_truth,
            [level[v] for v in v_truth],
            where="post",
            color="black",
            lw=2.5,
            alpha=0.5,
            label="ground truth (attended)",
        )
        y_att = np.array([level[v] for v in v_att], dtype=float)
        ax.step(t_att, y_att, where="post", color="tab:blue", lw=1.2, label="GEO attention")
        if len(t_att):
            ax.scatter(t_att[shared], y_att[shared] + 0.12, s=4, color="tab:green", label="shared (robot looks at it)")
        for r in summary.get("reaction_detail", []):
            if r.get("target") in level:
                y = level[r["target"]]
                ax.axvline(r["shift_s"], color="tab:orange", ls="--", lw=0.8)
                ax.annotate(
                    "",
                    xy=(r["shift_s"] + r["reaction_s"], y + 0.3),
                    xytext=(r["shift_s"], y + 0.3),
                    arrowprops={"arrowstyle": "->", "color": "tab:orange"},
                )
                ax.text(r["shift_s"], y + 0.4, f"react {r['reaction_s']:.2f} s", fontsize=8, color="tab:orange")
        ax.set_yticks(range(len(names)), names)
        ax.set_ylim(-0.5, len(names) - 0.2)
        ax.set_ylabel(person)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    ax = axes[-1]
    targets = sorted((s.msg for s in rec.head_targets if s.msg.valid and s.msg.sent_ns), key=lambda m: m.stamp_ns)
    if targets:
        t = np.array([(m.stamp_ns - t0) * 1e-9 for m in targets])
        lat = np.array([(m.sent_ns - m.stamp_ns) * 1e-6 for m in targets])
        ax.plot(t, lat, ".", ms=2, color="tab:purple", label="marker frame -> head target")
        ax.axhline(LATENCY_BUDGET_MS, color="red", ls=":", lw=1, label=f"budget {LATENCY_BUDGET_MS:g} ms")
        ax.set_ylim(0, max(LATENCY_BUDGET_MS * 1.3, float(np.percentile(lat, 99)) * 1.1))
        ax.legend(loc="upper right", fontsize=8)
    ax.set_ylabel("latency ms")
    ax.set_xlabel("scenario time s (source stamps)")
    ax.grid(alpha=0.3)
    title = (
        f"{summary.get('scenario', '?')} seed {summary.get('seed', 0)}: phase accuracy "
        f"{summary.get('phase_accuracy', 0):.3f}, frame agreement {summary.get('frame_agreement', 0):.3f}"
    )
    if summary.get("reaction_median_s") is not None:
        title += f", reaction median {summary['reaction_median_s']:.2f} s"
    if summary.get("latency_p95_ms") is not None:
        title += f", latency p95 {summary['latency_p95_ms']:.1f} ms"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_name(scenario: str, seed: int) -> str:
    safe = "".join(c if c.isalnum() or c in "-_" else "-" for c in scenario)
    return f"{safe}-seed{seed}.png"
