"""Is the loop correct right now, and how long was it not: the fault schedule's view of a ``Monitor``.

The loop is *correct* at time t when GEO's latest attention (received within ``FRESH_S``) names
the ground truth's attended object and head_ctrl's joint commands are fresh (received within
``FRESH_S``). Times are the monitor's receive times on the system clock, in seconds, except the
truth's: it is true as of its stamp (its clock judges instants on a grid, at times a few ticks
late: sim/truth_clock.py). Only the publishers' own messages count: anything else on their keys
(a garbage storm) is left out.
"""

from __future__ import annotations

import numpy as np
from shared_attention.evaluation.monitor import Monitor

FRESH_S = 0.3
STABLE_S = 0.5
STEP_S = 0.02
#: record -> (its key, the component that publishes it)
STREAMS: dict[str, tuple[str, str]] = {
    "truth": ("sim/ground_truth", "sim"),
    "head_poses": ("mocap_client/head_pose", "mocap_client"),
    "attention": ("geo/attention", "geo"),
    "head_targets": ("geo/head_target", "geo"),
    "joint_commands": ("head_ctrl/joint_command", "head_ctrl"),
}


class LoopHealth:
    def __init__(self, monitor: Monitor):
        self.monitor = monitor

    def now_s(self) -> float:
        return self.monitor.now_s()

    def _own(self, record: str, t0: float = -np.inf, t1: float = np.inf) -> list[tuple[float, object]]:
        """(time s, message) of the publisher's own messages in [t0, t1], in time order: the receive
        time, the stamp for the truth."""
        source = STREAMS[record][1]
        own = [
            ((s.msg.stamp_ns if record == "truth" else s.recv_ns) * 1e-9, s.msg)
            for s in self.monitor.snapshot(record)
            if s.msg.source == source
        ]
        return sorted((x for x in own if t0 <= x[0] <= t1), key=lambda x: x[0])

    def correct(self, ts: np.ndarray) -> np.ndarray:
        """Whether the loop was correct at each time of ``ts`` (s)."""
        att = self._own("attention")
        truth = self._own("truth")
        cmd_t = np.array([t for t, _ in self._own("joint_commands")])
        att_t, truth_t = np.array([t for t, _ in att]), np.array([t for t, _ in truth])
        ok = np.zeros(len(ts), dtype=bool)
        if not (len(att_t) and len(truth_t) and len(cmd_t)):
            return ok
        ia = np.searchsorted(att_t, ts, side="right") - 1
        it = np.searchsorted(truth_t, ts, side="right") - 1
        ic = np.searchsorted(cmd_t, ts, side="right") - 1
        for k, t in enumerate(ts):
            if ia[k] < 0 or it[k] < 0 or ic[k] < 0:
                continue
            attended = truth[it[k]][1].attended
            ok[k] = (
                t - att_t[ia[k]] <= FRESH_S
                and t - cmd_t[ic[k]] <= FRESH_S
                and bool(attended)
                and att[ia[k]][1].name == attended
            )
        return ok

    def correct_at(self, t: float) -> bool:
        return bool(self.correct(np.array([t]))[0])

    def outage(self, t0: float, t_end: float, t_window: float) -> tuple[float, float | None]:
        """(outage_s over [t0, t_window], recovery_s from t_end: the loop correct for ``STABLE_S``)."""
        grid = np.arange(t0, t_window, STEP_S)
        ok = self.correct(grid)
        outage = float(np.sum(~ok) * STEP_S)
        if ok.all():
            return outage, 0.0
        need = int(round(STABLE_S / STEP_S))
        for i in np.flatnonzero(grid >= t_end):
            if ok[i : i + need].size == need and ok[i : i + need].all():
                return outage, max(0.0, float(grid[i] - t_end))
        return outage, None

    def max_gaps(self, t0: float, t1: float) -> dict[str, float]:
        """Longest time without a message of each stream in [t0, t1] (s): says what an outage was."""
        out = {}
        for record, (key, _) in STREAMS.items():
            ts = [t0, *(t for t, _ in self._own(record, t0, t1)), t1]
            out[key] = round(max(b - a for a, b in zip(ts, ts[1:], strict=False)), 3)
        return out

    def attention_names(self, t0: float, t1: float) -> list[str | None]:
        """The element each of GEO's attentions in [t0, t1] named (None: no attention)."""
        return [m.name for _, m in self._own("attention", t0, t1)]

    def names(self, t0: float, t1: float) -> dict[str, int]:
        """How many attentions named each element (``+stale`` when GEO said its input was stale)."""
        out: dict[str, int] = {}
        for _, m in self._own("attention", t0, t1):
            k = (m.name or "none") + ("+stale" if m.input_stale else "")
            out[k] = out.get(k, 0) + 1
        return out

    def truth_names(self, t0: float, t1: float) -> list[str]:
        return sorted({m.attended or "none" for _, m in self._own("truth", t0, t1)})

    def lost(self, t0: float, t1: float) -> int:
        """Valid messages lost in [t0, t1]: sequence gaps within each publisher's run (a restart
        starts ``seq`` at 1 again: what a dead process did not publish is outage, not loss)."""
        n = 0
        for record in STREAMS:
            seqs = [m.seq for _, m in self._own(record, t0, t1)]
            for a, b in zip(seqs, seqs[1:], strict=False):
                if b > a + 1:
                    n += b - a - 1
        return n
