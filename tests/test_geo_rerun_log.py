"""GEO's rerun drawings (modules/geo/rerun_log.py): what goes out each cycle, what goes out once.

The cone and the view's pinhole are static drawings, logged again only when what they are drawn
from changes; the cone's pose when it moved, the id image and the masks when the render or the
candidates changed, the attentional object's box when it changes, each at least once a second
of stamps; the masks only for the candidates."""

from __future__ import annotations

import rerun as rr
from shared_attention.modules.geo.engine import GeoEngine
from shared_attention.modules.geo.rerun_log import BOX_EVERY_NS, LogMemo, log_person_cycle
from shared_attention.scene.scenario import load_knowledge

from tests.test_geo_engine import _head, _objects


class _Rec:
    """Stands in for a RecordingStream: keeps (path, archetype name, static) of every log."""

    def __init__(self) -> None:
        self.logs: list[tuple[str, str, bool]] = []

    def log(self, path, entity, *extra, static: bool = False) -> None:
        self.logs.append((path, type(entity).__name__, static))

    def count(self, path: str, kind: str, static: bool | None = None) -> int:
        return sum(1 for p, k, s in self.logs if p == path and k == kind and (static is None or s == static))


def test_statics_once_poses_every_cycle_box_on_change_and_each_second():
    k = load_knowledge("face_to_face")
    eng = GeoEngine(k, 160, 120, 80, 60)
    try:
        rec, memo = _Rec(), LogMemo()
        stamp = 10**18
        eng.on_objects(_objects(k, stamp))
        cycles = 0
        for target in ("cup", "cup", "cup", "toolbox"):
            for _ in range(12):
                stamp += 100_000_000  # 10 cycles a second of stamps
                eng.on_head_pose(_head(k, target, stamp), stamp)
                for c in eng.decide(stamp):
                    log_person_cycle(rec, rr, c, eng, images=True, memo=memo, scene=True)
                    cycles += 1
        assert cycles == 48
        assert rec.count("world/geo/alice/cone", "LineStrips3D", static=True) == 1
        # a head that holds still: its cone's pose and its (reused) render once a second of stamps,
        # and again when it turns to the toolbox: 0, 1, 2, 3 s on the cup, 3.6 and 4.6 s on the toolbox
        every = BOX_EVERY_NS // 100_000_000
        assert rec.count("world/geo/alice/cone", "Transform3D") == 6 == -(-36 // every) + -(-12 // every)
        assert rec.count("geo/alice/human_view", "Pinhole", static=True) == 1
        assert rec.count("geo/alice/human_view/cone", "LineStrips2D", static=True) == 1
        images = rec.count("geo/alice/human_view/ids", "SegmentationImage")
        assert 6 <= images < cycles  # and when the candidates change (the dwell's start)
        boxes = rec.count("world/geo/alice/attentional_object", "Boxes3D")
        # cup for 3.6 s then toolbox for 1.2 s (after the dwell): once a change, once a second between
        assert 4 <= boxes <= 4.8e9 / BOX_EVERY_NS + 3, boxes
        masks = {p for p, kind, _ in rec.logs if p.startswith("geo/alice/masks/")}
        assert "geo/alice/masks/cup" in masks and "geo/alice/masks/toolbox" in masks
        eng.config.cone_deg = 20.0  # the cone drawn again for a new angle
        stamp += 100_000_000
        eng.on_head_pose(_head(k, "toolbox", stamp), stamp)
        for c in eng.decide(stamp):
            log_person_cycle(rec, rr, c, eng, images=True, memo=memo, scene=True)
        assert rec.count("world/geo/alice/cone", "LineStrips3D", static=True) == 2
        assert rec.count("geo/alice/human_view/cone", "LineStrips2D", static=True) == 2
    finally:
        eng.mr.close()


def test_a_moving_head_logs_its_cone_and_images_each_time():
    k = load_knowledge("face_to_face")
    eng = GeoEngine(k, 160, 120, 80, 60)
    try:
        rec, memo = _Rec(), LogMemo()
        stamp = 10**18
        eng.on_objects(_objects(k, stamp))
        targets = ("cup", "toolbox", "small_box") * 4
        for target in targets:
            stamp += 100_000_000
            eng.on_head_pose(_head(k, target, stamp), stamp)
            for c in eng.decide(stamp):
                log_person_cycle(rec, rr, c, eng, images=True, memo=memo, scene=True)
        assert rec.count("world/geo/alice/cone", "Transform3D") == len(targets)
        assert rec.count("geo/alice/human_view/ids", "SegmentationImage") == len(targets)
    finally:
        eng.mr.close()
