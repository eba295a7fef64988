"""The simulator's marker frames from the world's heads alone (``WorldPlayer.heads_at``) are those
built from the whole world state, as before: the same clouds, noise, dropout and strays."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.sim.core import SimCore
from shared_attention.sim.world import load_scenario


def _frame_from_state(core: SimCore, now_ns: int) -> np.ndarray:
    """The frame as built from ``player.state`` (every person's head and hands from the state)."""
    st = core.player.state(core.t_s(now_ns))
    clouds = []
    for p in core.knowledge.persons:
        ps = st.persons[p.name]
        sample = core.synths[p.name].frame(ps.T_world_head, posture=ps.posture if ps.acting else None)
        clouds.append(sample.unlabelled_m)
    points = np.vstack(clouds)
    return points[core.markers.rng.permutation(len(points))] if len(clouds) > 1 else points


@pytest.mark.parametrize("name", ["three_people", "moving_hand", "hand_occlusion", "face_to_face"])
def test_marker_frames_are_those_of_the_whole_state(name) -> None:
    sc = load_scenario(name)
    ours = SimCore(sc, 0, marker_dropout=0.1, marker_strays=2)
    theirs = SimCore(sc, 0, marker_dropout=0.1, marker_strays=2)
    for k in range(0, 2400, 13):
        now = k * round(1e9 / 120)
        got = np.array(ours.marker_frame(now).positions_m)
        assert np.array_equal(got, _frame_from_state(theirs, now)), k
