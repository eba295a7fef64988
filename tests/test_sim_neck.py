"""The neck plant respects its position, velocity and acceleration limits."""

from __future__ import annotations

import numpy as np
from shared_attention.scene.robot import NeckLimits
from shared_attention.sim.neck import NeckPlant

LIMITS = NeckLimits((-0.78, 0.78), (-0.52, 0.78), 2.0, 8.0)


def _run(plant, seconds, dt=0.01):
    qs, vs = [plant.q.copy()], [plant.v.copy()]
    for i in range(int(seconds / dt)):
        plant.step(dt, stamp_ns=int((i + 1) * dt * 1e9))
        qs.append(plant.q.copy())
        vs.append(plant.v.copy())
    return np.array(qs), np.array(vs)


def test_large_step_respects_velocity_and_acceleration_and_arrives():
    plant = NeckPlant(LIMITS, -0.7, 0.0)
    assert plant.command(["pan", "tilt"], [0.7, 0.5], [0.0, 0.0]) is None
    qs, vs = _run(plant, 2.0)
    assert np.abs(vs).max() <= LIMITS.velocity_rad_s + 1e-9
    assert np.abs(vs).max() > 0.95 * LIMITS.velocity_rad_s  # it does use its speed
    acc = np.diff(vs, axis=0) / 0.01
    assert np.abs(acc).max() <= LIMITS.acceleration_rad_s2 + 1e-6
    assert np.allclose(qs[-1], [0.7, 0.5], atol=1e-3)
    assert np.abs(vs[-1]).max() < 1e-2


def test_commands_outside_limits_are_clamped_and_limits_hold():
    plant = NeckPlant(LIMITS, 0.0, 0.0)
    assert plant.command(["tilt", "pan"], [5.0, -5.0], []) is None
    assert plant.clamped_commands == 2
    qs, _ = _run(plant, 3.0)
    assert qs[:, 0].min() >= LIMITS.pan_rad[0] - 1e-12 and qs[:, 1].max() <= LIMITS.tilt_rad[1] + 1e-12
    assert np.allclose(qs[-1], [LIMITS.pan_rad[0], LIMITS.tilt_rad[1]], atol=1e-3)


def test_bad_commands_are_refused_without_effect():
    plant = NeckPlant(LIMITS, 0.1, 0.2)
    assert "unknown joints" in plant.command(["yaw"], [0.3], [])
    assert "differ in length" in plant.command(["pan", "tilt"], [0.3], [])
    qs, _ = _run(plant, 0.5)
    assert np.allclose(qs[-1], [0.1, 0.2])


def test_position_at_interpolates_history():
    plant = NeckPlant(LIMITS, 0.0, 0.0)
    plant.command(["pan"], [0.5], [])
    qs, _ = _run(plant, 0.5)
    mid = plant.position_at(int(0.255 * 1e9))
    assert np.allclose(mid, (qs[25] + qs[26]) / 2, atol=1e-9)
    assert np.allclose(plant.position_at(10**12), qs[-1])
