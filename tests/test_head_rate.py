"""head_ctrl's move rate: commands every MOVE_PERIOD_S, leading the plan, keep the neck's path."""

from __future__ import annotations

import numpy as np
from shared_attention.bench.head_rate import CASES, run
from shared_attention.modules.head_ctrl.component import COMMAND_LEAD_S, CONTROL_PERIOD_S, MOVE_PERIOD_S
from shared_attention.scene.scenario import load_knowledge


def test_a_move_commanded_at_the_move_period_keeps_the_100_hz_path_with_fewer_ticks() -> None:
    assert MOVE_PERIOD_S > CONTROL_PERIOD_S and 0.0 < COMMAND_LEAD_S < MOVE_PERIOD_S
    robot = load_knowledge("face_to_face").robot
    for name in ("pan 30 deg", "retargeted"):
        base, n_base = run(robot, CASES[name], CONTROL_PERIOD_S, 0.0)
        q, n = run(robot, CASES[name], MOVE_PERIOD_S, COMMAND_LEAD_S)
        no_lead, _ = run(robot, CASES[name], MOVE_PERIOD_S, 0.0)
        off = np.degrees(np.max(np.abs(q - base)))
        assert off < 0.25, (name, off)  # the plant's phase against the ticks alone moves it ~0.8 deg
        assert np.degrees(np.max(np.abs(no_lead - base))) > 2.0 * off, name  # the lead is what keeps it
        assert np.degrees(np.max(np.abs(q[-1] - base[-1]))) < 1e-4, name  # the same goal, reached
        assert n < 0.65 * n_base, (name, n, n_base)
