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
            # scoring's rows: the truth's change caused at cause_s (older rows: shift_s); a missed one has no reaction
            t_cause = r.get("cause_s", r.get("shift_s"))
            if r.get("target") in level and t_cause is not None and r.get("reaction_s") is not None:
                y = level[r["target"]]
                ax.axvline(t_cause, color="tab:orange", ls="--", lw=0.8)
                ax.annotate(
                    "",
                    xy=(t_cause + r["reaction_s"], y + 0.3),
                    xytext=(t_cause, y + 0.3),
                    arrowprops={"arrowstyle": "->", "color": "tab:orange"},
                )
                ax.text(t_cause, y + 0.4, f"react {r['reaction_s']:.2f} s", fontsize=8, color="tab:orange")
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


#: The robot's behaviours as they are drawn (plot_gaze).
BEHAVIOUR_COLOURS = {"eye_contact": "tab:red", "object": "tab:orange", "follow": "tab:blue", "rest": "grey"}


def _phase_of(switches: list, t_ns: int) -> str:
    """The behaviour (direct's phase for direct) active at ``t_ns``: the last switch before it."""
    cur = ""
    for m in switches:
        if m.stamp_ns > t_ns:
            break
        cur = m.phase if m.behaviour == "direct" else m.behaviour
    return cur


def plot_gaze(rec, summary: dict, knowledge, out: Path) -> Path:
    """The robot's gaze from a run's own data, seen from above and from the side: the table and
    the objects where the truth had them, the person's eyes, and the robot's line of sight (from
    the measured neck joints) every 0.1 s, coloured by the behaviour then active (eye contact, a
    referential look at the object, follow, rest); the suggested placements of refused requests
    as green rings. Write ``out`` (PNG) and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from shared_attention.scene.joints import neck_joints
    from shared_attention.scene.transforms import T_from_pose

    truth = sorted((s.msg for s in rec.truth), key=lambda m: m.stamp_ns)
    if not truth:
        raise ValueError("no ground truth was recorded: nothing to plot")
    switches = sorted((s.msg for s in getattr(rec, "behaviour", [])), key=lambda m: m.stamp_ns)
    last = truth[-1]
    objects = {o.name: np.array(o.T_world_object.position_m) for o in last.objects}
    eyes = {}
    for m in truth:
        p = knowledge.person(m.person)
        T = T_from_pose(m.T_world_head.position_m, m.T_world_head.quat_xyzw)
        eyes[m.person] = T[:3, :3] @ np.asarray(p.p_head_eyes) + T[:3, 3]
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5.2))
    for ob in knowledge.obstacles:
        if ob.name != "table":
            continue
        size = ob.parts[0].size_m
        c = ob.T_world_obstacle[:3, 3]
        top.add_patch(plt.Rectangle((c[0] - size[0] / 2, c[1] - size[1] / 2), size[0], size[1], color="burlywood"))
        side.add_patch(plt.Rectangle((c[0] - size[0] / 2, c[2] - size[2] / 2), size[0], size[2], color="burlywood"))
    colours = {o.name: o.colour for o in knowledge.objects}
    for name, p in objects.items():
        for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
            ax.scatter(p[i], p[j], s=120, color=colours.get(name, "k"), edgecolor="k", zorder=3)
            ax.annotate(name, (p[i], p[j]), xytext=(4, 6), textcoords="offset points", fontsize=8)
    for name, p in eyes.items():
        for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
            ax.scatter(p[i], p[j], s=90, marker="o", color="peachpuff", edgecolor="k", zorder=3)
            ax.annotate(f"{name}'s eyes", (p[i], p[j]), xytext=(4, -12), textcoords="offset points", fontsize=8)
    robot = knowledge.robot
    drawn: set[str] = set()
    last_t = -1e18
    for s in sorted(rec.joints, key=lambda s: s.msg.stamp_ns):
        js = s.msg
        if js.stamp_ns - last_t < 1e8:
            continue
        last_t = js.stamp_ns
        beh = _phase_of(switches, js.stamp_ns)
        if beh not in BEHAVIOUR_COLOURS:
            continue
        try:
            (pan, tilt), _ = neck_joints(js)
        except ValueError:
            continue
        T = robot.T_world_view(float(pan), float(tilt))
        o, d = T[:3, 3], T[:3, 2]
        e = o + 1.5 * d
        label = {"eye_contact": "eye contact", "object": "referential look at the object"}.get(beh, beh)
        for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
            ax.plot(
                [o[i], e[i]],
                [o[j], e[j]],
                color=BEHAVIOUR_COLOURS[beh],
                lw=0.8,
                alpha=0.6,
                label=None if beh in drawn else f"robot's line of sight: {label}",
            )
        drawn.add(beh)
    o = robot.T_world_view(0.0, 0.0)[:3, 3]
    for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
        ax.scatter(o[i], o[j], s=140, marker="s", color="silver", edgecolor="k", zorder=4)
        ax.annotate("robot's eyes", (o[i], o[j]), xytext=(4, 6), textcoords="offset points", fontsize=8)
    for q in summary.get("requests", []):
        sug = q.get("suggestion") or {}
        if sug.get("p_world") is None:
            continue
        p = np.asarray(sug["p_world"])
        ring = np.linspace(0, 2 * np.pi, 40)
        top.plot(p[0] + 0.05 * np.cos(ring), p[1] + 0.05 * np.sin(ring), color="green", lw=2, label="suggested spot")
        side.plot([p[0] - 0.05, p[0] + 0.05], [p[2], p[2]], color="green", lw=3)
    top.set_xlabel("x m (world)")
    top.set_ylabel("y m")
    top.set_aspect("equal")
    top.set_title("from above")
    side.set_xlabel("x m")
    side.set_ylabel("z m")
    side.set_aspect("equal")
    side.set_title("from the side")
    top.legend(loc="lower left", fontsize=7)
    for ax in (top, side):
        ax.grid(alpha=0.3)
        ax.autoscale_view()
    req = "; ".join(
        f"{q['request']}: {q['outcome']}"
        + (f" ({q['reason']})" if q.get("reason") else "")
        + (f", joint attention {q['time_to_joint_attention_s']:.2f} s" if q.get("time_to_joint_attention_s") else "")
        for q in summary.get("requests", [])
    )
    fig.suptitle(f"{summary.get('scenario', '?')}: the robot's gaze from the run's joint states. {req}", fontsize=9)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
