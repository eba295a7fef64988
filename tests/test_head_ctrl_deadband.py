"""head_ctrl pays only for work. The follow dead-band: a followed point within half the tolerance
of the point aimed at is no new target (no re-plan, no wake-up); one beyond it, or a slow drift
that adds up to it, is. The plots: a value that did not move is not logged again. Unit tests,
without transport."""

from __future__ import annotations

import logging
import math

import numpy as np
from shared_attention.modules.head_ctrl.component import (
    FOLLOW_DEADBAND_OF_TOLERANCE,
    RR_KEEP_S,
    RR_STEP_DEG,
    HeadCtrl,
    plot_news,
)
from shared_attention.modules.head_ctrl.controller import HeadController
from shared_attention.modules.head_ctrl.look_at import aim_world, within_deadband
from shared_attention.modules.head_ctrl.selector import Pick
from shared_attention.scene.scenario import load_knowledge

ROBOT = load_knowledge("face_to_face").robot
TOLERANCE_DEG = 0.2
FACE = np.array([1.5, 0.0, 1.2])


def test_within_deadband_compares_the_chord_with_the_range() -> None:
    origin = (0.0, 0.0, 1.0)
    aimed = (2.0, 0.0, 1.0)  # 2 m away
    assert within_deadband((2.0, 0.002, 1.0), aimed, origin, 1e-3)  # 1 mrad: on the edge
    assert not within_deadband((2.0, 0.0021, 1.0), aimed, origin, 1e-3)
    assert within_deadband(aimed, aimed, origin, 0.0)


def _shell() -> HeadCtrl:
    """The component's follow logic on a real controller, with no session (nothing published)."""
    shell = HeadCtrl.__new__(HeadCtrl)
    shell.ctrl = HeadController(ROBOT)
    shell.ctrl.measure([0.0, math.radians(8.0)], [0.0, 0.0])
    shell.ctrl.tick(0.0)
    shell.mode, shell.target_key, shell.followed, shell.target_name = "follow", None, None, ""
    shell.last_clamped, shell.info, shell.log = None, {}, logging.getLogger("test_head_ctrl_deadband")
    shell.deadband_rad = FOLLOW_DEADBAND_OF_TOLERANCE * math.radians(TOLERANCE_DEG)
    shell.aim_origin = tuple(float(x) for x in aim_world(ROBOT, shell.ctrl.aim, 0.0, 0.0)[0])
    return shell


def _pick(seq: int, p_world, name: str = "alice") -> Pick:
    return Pick(("attention_behaviour", "attention_behaviour", seq, seq), "attention_behaviour", name, p_world, seq)


def test_a_face_swaying_inside_the_deadband_is_aimed_at_once() -> None:
    shell = _shell()
    shell._follow(_pick(1, tuple(FACE)))
    aimed = shell.ctrl.target.copy()
    shell.ctrl.tick(0.01)  # takes the re-plan
    rng = np.random.default_rng(0)
    step_m = 0.4 * shell.deadband_rad * float(np.linalg.norm(FACE - shell.aim_origin))
    for seq in range(2, 60):  # a face's sway and noise: within 0.4 of the dead-band of the first point
        p = FACE + rng.uniform(-1.0, 1.0, 3) * step_m / math.sqrt(3.0)
        pick = _pick(seq, tuple(p))
        assert not shell._is_news(pick)
        shell._follow(pick)
        assert np.array_equal(shell.ctrl.target, aimed)
        assert not shell.ctrl._replan  # no new plan: the neck can rest


def test_a_jump_or_a_slow_drift_beyond_the_deadband_is_a_new_target() -> None:
    shell = _shell()
    shell._follow(_pick(1, tuple(FACE)))
    rng_m = float(np.linalg.norm(FACE - shell.aim_origin))
    jump = FACE + [0.0, 3.0 * shell.deadband_rad * rng_m, 0.0]
    assert shell._is_news(_pick(2, tuple(jump)))
    shell._follow(_pick(2, tuple(jump)))
    assert np.allclose(shell.ctrl.target, jump)
    # a drift of a fifth of the dead-band a step: re-aimed before the aimed point is a dead-band off
    p, aims = jump.copy(), 0
    for seq in range(3, 40):
        p = p + [0.0, 0.2 * shell.deadband_rad * rng_m, 0.0]
        before = shell.ctrl.target.copy()
        shell._follow(_pick(seq, tuple(p)))
        aims += int(not np.array_equal(before, shell.ctrl.target))
        assert within_deadband(p, shell.ctrl.target, shell.aim_origin, shell.deadband_rad * 1.0001)
    assert 5 <= aims <= 8  # 37 steps of a fifth: re-aimed every fifth or sixth step


def test_another_target_name_is_new_however_near() -> None:
    shell = _shell()
    shell._follow(_pick(1, tuple(FACE)))
    assert shell._is_news(_pick(2, tuple(FACE), name="bob"))
    assert shell._is_news(_pick(3, None))  # nothing to look at any more: hold, a change too


def test_a_plot_gets_a_point_when_it_moves_or_once_a_keep_period() -> None:
    t0 = 1_000_000_000
    nan = float("nan")
    last = (t0, (5.0, 1.0, nan))
    assert plot_news(None, (5.0, 1.0, nan), t0)  # the first point
    assert not plot_news(last, (5.0 + 0.5 * RR_STEP_DEG, 1.0, nan), t0 + 10_000_000)  # a resting neck
    assert plot_news(last, (5.0, 1.0 - RR_STEP_DEG, nan), t0 + 10_000_000)  # a move, of one series
    assert plot_news(last, (5.0, 1.0, 0.2), t0 + 10_000_000)  # a value known now (the gaze error)
    assert plot_news(last, (5.0, 1.0, nan), t0 + int(RR_KEEP_S * 1e9))  # the plot reaches the present
