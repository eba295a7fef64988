"""GEO's rerun images: every rr_every-th cycle of a person, at most the image rate a person when
images are reduced (modules/geo/component.py, ``images_due``)."""

from __future__ import annotations

from shared_attention.modules.geo.component import images_due
from shared_attention.runtime.recording import ImageRate


def _logged(rate: ImageRate, every: int, persons: tuple[str, ...], hz: float, seconds: float) -> dict[str, int]:
    """Cycles of ``persons`` interleaved, each at ``hz``: the image cycles of each."""
    cycles = dict.fromkeys(persons, 0)
    logged = dict.fromkeys(persons, 0)
    n = int(seconds * hz)
    for i in range(n):
        for k, name in enumerate(persons):
            stamp = int((i + k / len(persons)) * 1e9 / hz)
            cycles[name] += 1
            if images_due(rate, every, cycles, [name], {name: stamp}):
                logged[name] += 1
    return logged


def test_reduced_images_keep_the_cameras_rate_a_person():
    logged = _logged(ImageRate("reduced", 2.0), 6, ("alice", "bob", "carol"), 20.0, 30.0)
    assert all(45 <= n <= 60 for n in logged.values()), logged  # <= 2 Hz each, not 20 / 6


def test_full_images_follow_rr_every_alone_and_zero_logs_none():
    assert _logged(ImageRate("full"), 6, ("alice",), 30.0, 6.0) == {"alice": 30}
    assert _logged(ImageRate("full"), 0, ("alice",), 30.0, 6.0) == {"alice": 0}
