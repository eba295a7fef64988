"""ViMan logs an object's pose to rerun only when it moved, turned or its confidence changed."""

import math

import numpy as np
from shared_attention.modules.viman.component import RR_CONFIDENCE_STEP, RR_MOVE_M, RR_TURN_RAD, pose_news

P = np.array([1.0, 0.5, 0.8])
Q = np.array([0.0, 0.0, 0.0, 1.0])


def _yaw(rad: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(rad / 2), math.cos(rad / 2)])


def test_a_never_logged_object_is_news():
    assert pose_news(None, P, Q, 0.9)


def test_a_still_object_is_not_news():
    last = (P, Q, 0.9)
    assert not pose_news(last, P + [RR_MOVE_M / 2, 0, 0], _yaw(RR_TURN_RAD / 2), 0.9 + RR_CONFIDENCE_STEP / 2)


def test_a_move_a_turn_or_a_confidence_change_is_news():
    last = (P, Q, 0.9)
    assert pose_news(last, P + [0, 0, RR_MOVE_M * 1.5], Q, 0.9)
    assert pose_news(last, P, _yaw(RR_TURN_RAD * 1.5), 0.9)
    assert pose_news(last, P, Q, 0.9 - RR_CONFIDENCE_STEP * 1.5)


def test_the_quaternion_sign_does_not_matter():
    assert not pose_news((P, Q, 0.9), P, -Q, 0.9)
