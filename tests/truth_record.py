"""The simulator's truth over built-in scenarios, as its truth task computes it (sim/core.py's
``truths`` on the 12 Hz grid, the dwell's steps between casts, the neck moving): recorded once to
``tests/data/truth_record.json.gz`` and replayed by tests/test_truth_record.py, so that a faster
computation of the truth is held to the same values (pixel counts, choices, angles within float
rounding).

    python tests/truth_record.py        # writes the record (only when the truth is meant to change)
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
from shared_attention.interfaces.messages import JointCommand
from shared_attention.scene.robot import JOINT_NAMES
from shared_attention.sim.core import SimCore
from shared_attention.sim.world import load_scenario

RECORD = Path(__file__).parent / "data" / "truth_record.json.gz"
SCENARIOS = ("face_to_face", "three_people", "two_people", "occluded_cup", "moving_hand", "direct_visible")
PERIOD_NS = round(1e9 / 12)
LOOK_EVERY = 6  # ticks between two of the neck's looks at the acting person's attended element


def _look_at(robot, p_world: np.ndarray) -> tuple[float, float]:
    """The neck's (pan, tilt) rad on a 0.02 rad grid whose view axis is closest to ``p_world``."""
    best = (np.inf, 0.0, 0.0)
    for pan in np.arange(robot.limits.pan_rad[0], robot.limits.pan_rad[1], 0.02):
        for tilt in np.arange(robot.limits.tilt_rad[0], robot.limits.tilt_rad[1], 0.02):
            T = robot.T_world_view(pan, tilt)
            d = p_world - T[:3, 3]
            best = min(best, (-float(T[:3, 2] @ d) / float(np.linalg.norm(d)), float(pan), float(tilt)))
    return best[1], best[2]


def replay(name: str, ticks: int | None = None) -> list[list]:
    """Every truth message of scenario ``name`` (of its first ``ticks`` ticks): one row a person a tick."""
    sc = load_scenario(name)
    core = SimCore(sc, 0)
    rows = []
    robot, looked, acting_attended = sc.knowledge.robot, "", ""
    n = int(sc.world.duration_s * 1e9 // PERIOD_NS) + 1
    for k in range(n if ticks is None else min(n, ticks)):
        now = k * PERIOD_NS
        attended = acting_attended if k % LOOK_EVERY == 0 else looked
        if attended != looked:  # the neck turns to what the acting person attends (the robot's side of sharing)
            looked = attended
            objects = core.state(now).T_world_objects
            if attended in objects:
                pan, tilt = _look_at(robot, objects[attended][:3, 3])
                cmd = JointCommand(names=list(JOINT_NAMES), position_rad=[pan, tilt], velocity_rad_s=[0.0, 0.0])
                core.command(cmd)
        for j in range(8):  # the neck at 96 Hz between two truth ticks
            core.neck_step(now - (7 - j) * PERIOD_NS // 8)
        truths = core.truths(now)  # the scenario's acting person first
        acting_attended = truths[0][1].attended
        for msg, tick, _ in truths:
            rows.append(
                [
                    k,
                    msg.person,
                    tick.instant,
                    tick.attended,
                    tick.robot_watch,
                    tick.robot_hidden,
                    list(tick.attended_between),
                    [[w.name, w.pr_visible, w.pr_desired, w.angle_rad] for w in tick.watches],
                ]
            )
    return rows


def main() -> None:
    record = {name: replay(name) for name in SCENARIOS}
    RECORD.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(RECORD, "wt") as f:
        json.dump(record, f, separators=(",", ":"))
    print(f"{RECORD.name}: {sum(len(r) for r in record.values())} rows")


if __name__ == "__main__":
    main()
