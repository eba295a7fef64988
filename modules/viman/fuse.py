"""Tags -> object poses in the head frame: every corner of every tag of an object, in every camera
that sees it, fitted as one rigid body (stereo where a tag is seen by both cameras).

The object catalogue comes from the scenario's knowledge: which (family, id) belongs to which
object and each tag's ``T_object_tag``. Unknown ids are counted and ignored.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shared_attention.modules.viman.detect import TagDetection
from shared_attention.modules.viman.tag_pose import (
    Observation,
    mono_tag_pose,
    normalize,
    refine_pose,
    rotation_angle_rad,
    stereo_tag_pose,
)
from shared_attention.scene.calibration import Calibration
from shared_attention.scene.objects import ObjectModel, TagModel, tag_corners_tag
from shared_attention.scene.transforms import invert, transform_points


@dataclass(frozen=True)
class CameraView:
    """One camera's detections with its calibration (``T_head_camera`` required) and ``uv`` of
    each detection's corners, normalised (filled by ``make_view``)."""

    cal: Calibration
    detections: list[TagDetection]
    uv: dict[tuple[str, int], np.ndarray] = field(default_factory=dict)


#: a tag with a corner closer than this to the image's edge (px) is not fitted: its edge is cut
#: there, so that corner is extrapolated from a clipped edge, and one such tag alone can fit on the
#: wrong side of IPPE's ambiguity (rendered three_people neck grid, 2277 fits: every fit off by over
#: 5 cm or 10 deg had a corner within 1 px of the edge, 12 cm / 120 deg at worst; orientation p95
#: 1.8 deg within 1-2 px, 0.4-0.9 deg from 2 px on, as deep inside). OpenCV's ArUco detector keeps
#: 3 px as well (``minDistanceToBorder``)
BORDER_PX = 3.0


def inside_image(d: TagDetection, width: int, height: int, border_px: float = BORDER_PX) -> bool:
    """Whether every corner of ``d`` lies at least ``border_px`` inside a ``width`` x ``height``
    image (pixel centres at integer coordinates: the last pixel is ``width - 1``)."""
    c = d.corners_px
    return bool(
        c[:, 0].min() >= border_px
        and c[:, 1].min() >= border_px
        and c[:, 0].max() <= width - 1 - border_px
        and c[:, 1].max() <= height - 1 - border_px
    )


def make_view(cal: Calibration, detections: list[TagDetection]) -> CameraView:
    """One camera's detections ready to fit: one per id (the most confident), none cut by the
    image's edge (``BORDER_PX``)."""
    if cal.T_head_camera is None:
        raise ValueError(f"camera {cal.camera!r} has no T_head_camera")
    best: dict[tuple[str, int], TagDetection] = {}
    for d in detections:  # one detection per id: the most confident
        if not inside_image(d, cal.width, cal.height):
            continue
        k = (d.family, d.tag_id)
        if k not in best or d.decision_margin > best[k].decision_margin:
            best[k] = d
    dets = list(best.values())
    if not dets:
        return CameraView(cal, dets)
    uv = normalize(np.concatenate([d.corners_px for d in dets]), cal)  # every corner at once
    return CameraView(cal, dets, {(d.family, d.tag_id): uv[4 * i : 4 * i + 4] for i, d in enumerate(dets)})


@dataclass(frozen=True)
class ObjectEstimate:
    object_id: int
    name: str
    T_head_object: np.ndarray
    rms_px: float
    tags_seen: int
    stereo: bool
    ambiguous: bool


class Catalogue:
    """Which tag belongs to which object (from the scenario's knowledge)."""

    def __init__(self, objects: tuple[ObjectModel, ...] | list[ObjectModel]):
        self.objects = {o.object_id: o for o in objects}
        self.by_tag: dict[tuple[str, int], tuple[ObjectModel, TagModel]] = {
            (t.family, t.tag_id): (o, t) for o in objects for t in o.tags
        }

    def families(self) -> set[str]:
        return {f for f, _ in self.by_tag}


def estimate_objects(
    views: list[CameraView], catalogue: Catalogue, priors: dict[int, np.ndarray] | None = None, max_rms_px: float = 4.0
) -> tuple[list[ObjectEstimate], int]:
    """Object poses in the head frame from the views, and the number of unknown tag detections.

    ``priors`` (object id -> previous ``T_head_object``) resolve IPPE's ambiguity consistently
    over time. A fit whose reprojection RMS exceeds ``max_rms_px`` is dropped (bad detection or a
    tag that moved on its object).
    """
    priors = priors or {}
    unknown = 0
    seen: dict[int, dict[tuple[str, int], list[int]]] = {}
    for ci, v in enumerate(views):
        for k in v.uv:
            if k not in catalogue.by_tag:
                unknown += 1
                continue
            obj, _ = catalogue.by_tag[k]
            seen.setdefault(obj.object_id, {}).setdefault(k, []).append(ci)
    out = []
    for oid, tags in sorted(seen.items()):
        est = _estimate_one(catalogue.objects[oid], tags, views, catalogue, priors.get(oid), max_rms_px)
        if est is not None:
            out.append(est)
    return out, unknown


def _estimate_one(
    obj: ObjectModel,
    tags: dict[tuple[str, int], list[int]],
    views: list[CameraView],
    catalogue: Catalogue,
    prior: np.ndarray | None,
    max_rms_px: float,
) -> ObjectEstimate | None:
    obs: list[Observation] = []
    inits: list[tuple[np.ndarray, float, float]] = []  # pose, error (px), its basin (rad)
    stereo = False
    ambiguous = False
    stereo_only: tuple[np.ndarray, float] | None = None
    for k, cams in tags.items():
        tag = catalogue.by_tag[k][1]
        corners_obj = transform_points(tag.T_object_tag, tag_corners_tag(tag.size_m))
        for ci in cams:
            v = views[ci]
            obs.append(Observation(v.cal.T_head_camera, corners_obj, v.uv[k], float(v.cal.K[0, 0])))
        if len(cams) >= 2:
            a, b = views[cams[0]], views[cams[1]]
            T_left_right = invert(a.cal.T_head_camera) @ b.cal.T_head_camera
            try:
                # one tag in two cameras: its refined fit is the object's; with more, a start of the fit below
                T_a_tag, rms = stereo_tag_pose(
                    a.uv[k],
                    b.uv[k],
                    T_left_right,
                    tag.size_m,
                    float(a.cal.K[0, 0]),
                    float(b.cal.K[0, 0]),
                    refine=len(tags) == 1 and len(cams) == 2,
                )
                inits.append((a.cal.T_head_camera @ T_a_tag @ invert(tag.T_object_tag), rms * 0.5, STEREO_BASIN_RAD))
                if len(tags) == 1 and len(cams) == 2:
                    stereo_only = (inits[-1][0], rms)
                stereo = True
                continue
            except ValueError:
                pass
        v = views[cams[0]]
        prior_R = None
        if prior is not None:
            prior_R = (invert(v.cal.T_head_camera) @ prior @ tag.T_object_tag)[:3, :3]
        m = mono_tag_pose(v.uv[k], tag.size_m, float(v.cal.K[0, 0]), prior_R)
        ambiguous = ambiguous or m.ambiguous
        for T, e in ((m.T_cam_tag, m.error_px), (m.T_cam_tag_alt, m.error_alt_px)):
            inits.append((v.cal.T_head_camera @ T @ invert(tag.T_object_tag), e, MONO_BASIN_RAD))
    if stereo_only is not None:
        # one tag, seen by two cameras: its stereo fit was refined over exactly these corners already
        T, rms = stereo_only
        return _accept(obj, T, rms, max_rms_px, len(tags), True, False)
    # each initial guess refined over every corner; the best fit wins, the prior breaks near-ties.
    # A guess next to a fit already made (the other tags' stereo fits of the same object) is in
    # that fit's basin and would end where it did: it is not refined again
    fits: list[tuple[np.ndarray, float]] = []
    for T0, _, basin_rad in sorted(inits, key=lambda x: x[1])[:4]:
        if any(_same_basin(T0, T, basin_rad) for T, _ in fits):
            continue
        fits.append(refine_pose(T0, obs))
    fits.sort(key=lambda f: f[1])
    T, rms = fits[0]
    if prior is not None and len(fits) > 1:
        near = [f for f in fits if f[1] <= max(1.5 * rms, rms + 0.3)]
        T, rms = min(near, key=lambda f: rotation_angle_rad(f[0][:3, :3], prior[:3, :3]))
    return _accept(obj, T, rms, max_rms_px, len(tags), stereo, ambiguous and not stereo)


#: A guess within this of a refined fit (rotation, translation) starts in its basin and ends where
#: that fit did. A stereo guess (an object's other tags, triangulated and fitted, not refined) is
#: 0.6 to 2 deg and 3 mm from the object's fit on the simulator's face_to_face images, and each
#: refines to the same pose within 0.0001 deg; IPPE's two solutions of a tag seen by one camera are
#: distinct fits a few degrees apart near face-on, where the prior must choose: 1 deg for those
STEREO_BASIN_RAD = np.radians(3.0)
MONO_BASIN_RAD = np.radians(1.0)
SAME_BASIN_M = 0.01


def _same_basin(T_a: np.ndarray, T_b: np.ndarray, basin_rad: float) -> bool:
    return (
        float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])) < SAME_BASIN_M
        and rotation_angle_rad(T_a[:3, :3], T_b[:3, :3]) < basin_rad
    )


def _accept(
    obj: ObjectModel, T: np.ndarray, rms: float, max_rms_px: float, tags_seen: int, stereo: bool, ambiguous: bool
) -> ObjectEstimate | None:
    if rms > max_rms_px:
        return None
    return ObjectEstimate(obj.object_id, obj.name, T, rms, tags_seen, stereo, ambiguous)
