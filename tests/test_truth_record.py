"""The simulator's truth is the recorded one (tests/truth_record.py): every pixel count, choice and
flag as recorded over six built-in scenarios with the neck turning to the attended element, the
angles within float rounding. A faster truth must not change what GEO is scored against."""

from __future__ import annotations

import gzip
import json

import pytest
from shared_attention.sim.truth import EyeCamera

from tests.truth_record import RECORD, SCENARIOS, replay


@pytest.fixture(scope="module")
def record() -> dict:
    with gzip.open(RECORD, "rt") as f:
        return json.load(f)


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_truth_is_the_recorded_one(record, name) -> None:
    want, got = record[name], replay(name)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g[:4] == w[:4] and g[5:7] == w[5:7], (g[:7], w[:7])
        assert g[4] == pytest.approx(w[4], abs=1e-12)
        assert [x[:3] for x in g[7]] == [x[:3] for x in w[7]], (g[0], g[1])
        assert [x[3] for x in g[7]] == pytest.approx([x[3] for x in w[7]], abs=1e-12)


def test_a_truth_off_by_a_hundredth_of_a_pixel_is_caught(record, monkeypatch) -> None:
    """The comparison can fail: the eye camera's rays through points 0.01 px off the pixel centres
    change some pixel counts of face_to_face's first two seconds."""
    rays = EyeCamera.rays
    monkeypatch.setattr(EyeCamera, "rays", lambda self, pixels: rays(self, pixels + 0.01))
    got = replay("face_to_face", ticks=24)
    want = record["face_to_face"][: len(got)]
    assert any([x[:3] for x in g[7]] != [x[:3] for x in w[7]] for g, w in zip(got, want, strict=True))
