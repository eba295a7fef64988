"""The scenario file: ``knowledge`` (what the robot knows) and ``world`` (what the world does).

Modules read only ``load_knowledge``; the simulator also reads the ``world`` part (sim/world.py).
The format is documented in docs/SCENARIOS.md. Every error names the file, line and key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shared_attention.scene.objects import FACES, ObjectModel, Obstacle, Part, TagModel, tag_pose_on_face
from shared_attention.scene.person import HAND_CLUSTER_M, PersonModel, Posture
from shared_attention.scene.robot import CAMERA_MOUNTS, NeckLimits, PersonCamera, RobotModel, stereo_pair
from shared_attention.scene.transforms import R_BODY_OPTICAL, look_rotation, make_T, rot_y, rot_z
from shared_attention.scene.yamlread import Node, ScenarioError, load_yaml

BUILTIN_DIR = Path(__file__).resolve().parent.parent / "sim" / "scenarios"
TAG_FAMILIES = ("tag36h11", "tag25h9", "tag16h5", "tagStandard41h12")


@dataclass(frozen=True)
class Knowledge:
    """What the robot knows: the static environment, itself, the persons, the object catalogue."""

    name: str
    obstacles: tuple[Obstacle, ...]
    robot: RobotModel
    persons: tuple[PersonModel, ...]
    objects: tuple[ObjectModel, ...]
    #: cameras fixed to the robot's base or to the world that see the persons (face_tracker)
    person_cameras: tuple[PersonCamera, ...] = ()

    def object_by_tag(self) -> dict[tuple[str, int], tuple[ObjectModel, TagModel]]:
        return {(t.family, t.tag_id): (o, t) for o in self.objects for t in o.tags}

    def object(self, name: str) -> ObjectModel:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)

    def person(self, name: str) -> PersonModel:
        for p in self.persons:
            if p.name == name:
                return p
        raise KeyError(name)


def resolve(scenario: str | Path) -> Path:
    """A built-in scenario name (``face_to_face``) or a path to a YAML file."""
    p = Path(scenario)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    builtin = BUILTIN_DIR / f"{scenario}.yaml"
    if not builtin.exists():
        names = ", ".join(sorted(x.stem for x in BUILTIN_DIR.glob("*.yaml")))
        raise ScenarioError(str(scenario), None, "", f"no such file or built-in scenario ({names})")
    return builtin


def builtin_names() -> list[str]:
    return sorted(x.stem for x in BUILTIN_DIR.glob("*.yaml"))


def load_root(scenario: str | Path) -> Node:
    root = load_yaml(resolve(scenario))
    root.check_keys({"name", "description", "knowledge", "world", "expect"})  # expect: sim/world.py
    return root


def load_knowledge(scenario: str | Path) -> Knowledge:
    return parse_knowledge(load_root(scenario))


def parse_knowledge(root: Node) -> Knowledge:
    k = root.mapping("knowledge")
    k.check_keys({"environment", "robot", "persons", "objects", "person_cameras"})
    env = k.mapping("environment")
    env.check_keys({"obstacles"})
    obstacles = tuple(_obstacle(n) for n in env.items("obstacles"))
    objects = tuple(_object(n) for n in k.items("objects"))
    _unique(k, "objects", [o.name for o in objects], [o.object_id for o in objects])
    tags = [(t.family, t.tag_id) for o in objects for t in o.tags]
    if len(set(tags)) != len(tags):
        raise k.error("a tag (family, id) is used twice", "objects")
    person_nodes = k.items("persons")
    persons = tuple(_person(n) for n in person_nodes)
    if not persons:
        raise k.error("at least one person is needed", "persons")
    _unique(k, "persons", [p.name for p in persons], list(range(len(persons))))
    _caps_separable(person_nodes, persons)
    robot = _robot(k.mapping("robot"))
    cams = tuple(_person_camera(n) for n in k.items("person_cameras", required=False))
    names = [c.name for c in cams]
    if len(set(names)) != len(names) or set(names) & set(robot.cameras):
        raise k.error("camera names must be unique and differ from the head's (left, right)", "person_cameras")
    return Knowledge(root.str("name"), obstacles, robot, persons, objects, cams)


def _person_camera(n: Node) -> PersonCamera:
    """``{name, mount: base|world, position_m, look_at_m, width, height, fx, fy}``: the camera at
    ``position_m`` looking at ``look_at_m`` (both in the mount's frame), its image's up as near the
    mount's +Z as it can be."""
    n.check_keys({"name", "mount", "position_m", "look_at_m", "width", "height", "fx", "fy"})
    p, target = np.array(n.vec("position_m", 3)), np.array(n.vec("look_at_m", 3))
    if np.linalg.norm(target - p) < 0.05:
        raise n.error("look_at_m must be at least 5 cm from position_m", "look_at_m")
    w, h = n.int("width", lo=16, hi=4096), n.int("height", lo=16, hi=4096)
    fx, fy = n.num("fx", lo=1.0), n.num("fy", lo=1.0)
    K = np.array([[fx, 0.0, (w - 1) / 2.0], [0.0, fy, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
    R = look_rotation(target - p) @ R_BODY_OPTICAL
    return PersonCamera(n.str("name"), n.str("mount", choices=CAMERA_MOUNTS), w, h, K, make_T(R, p))


def _unique(node: Node, key: str, names: list[str], ids: list[int]) -> None:
    if len(set(names)) != len(names):
        raise node.error("names must be unique", key)
    if len(set(ids)) != len(ids):
        raise node.error("ids must be unique", key)


#: Two caps' inter-marker distances must differ by more than this (the identification tolerance of
#: mocap_client), so that markers of one cap can never be taken for the other's in an unlabelled cloud.
CAP_SEPARATION_M = 0.008


def _cap_distances(p_markers: np.ndarray) -> np.ndarray:
    iu = np.triu_indices(len(p_markers), 1)
    return np.linalg.norm(p_markers[:, None, :] - p_markers[None, :, :], axis=2)[iu]


def _caps_separable(nodes: list[Node], persons: tuple[PersonModel, ...]) -> None:
    """Refuse two persons whose caps share an inter-marker distance within ``CAP_SEPARATION_M``."""
    dists = [_cap_distances(p.p_head_markers) for p in persons]
    for b in range(len(persons)):
        for a in range(b):
            gap = np.abs(dists[a][:, None] - dists[b][None, :])
            if np.min(gap) <= CAP_SEPARATION_M:
                i, j = np.unravel_index(np.argmin(gap), gap.shape)
                pa, pb = persons[a], persons[b]
                ia, ib = np.triu_indices(len(pa.p_head_markers), 1), np.triu_indices(len(pb.p_head_markers), 1)
                la = f"{pa.marker_labels[ia[0][i]]}-{pa.marker_labels[ia[1][i]]}"
                lb = f"{pb.marker_labels[ib[0][j]]}-{pb.marker_labels[ib[1][j]]}"
                other = nodes[a].mapping("cap_markers_in_head_m")
                other_line = other.child(pa.marker_labels[ia[0][i]]).line
                raise (
                    nodes[b]
                    .mapping("cap_markers_in_head_m")
                    .error(
                        f"the cap of {pb.name!r} is too close to the cap of {pa.name!r} ({other.file}:{other_line}): "
                        f"{pb.name}'s {lb} is {dists[b][j] * 1000:.1f} mm and {pa.name}'s {la} is "
                        f"{dists[a][i] * 1000:.1f} mm, within {CAP_SEPARATION_M * 1000:g} mm, so unlabelled markers "
                        "could be taken for the other's",
                        pb.marker_labels[ib[0][j]],
                    )
                )


def _T_planar(n: Node) -> np.ndarray:
    """A pose given as ``position: [x, y, z]`` and ``yaw_deg``."""
    return make_T(rot_z(np.radians(n.num("yaw_deg", 0.0))), np.array(n.vec("position", 3)))


def _parts(n: Node) -> tuple[Part, ...]:
    shape = n.str("shape", choices=("box", "cylinder", "compound"))
    if shape != "compound":
        size = np.array(n.vec("size", 3))
        if np.any(size <= 0):
            raise n.error("sizes must be positive", "size")
        return (Part(shape, size),)
    parts = []
    for p in n.items("parts"):
        p.check_keys({"shape", "size", "offset", "pitch_deg"})
        size = np.array(p.vec("size", 3))
        if np.any(size <= 0):
            raise p.error("sizes must be positive", "size")
        R = rot_y(np.radians(p.num("pitch_deg", 0.0)))
        parts.append(
            Part(
                p.str("shape", choices=("box", "cylinder")),
                size,
                make_T(R, np.array(p.vec("offset", 3, [0.0, 0.0, 0.0]))),
            )
        )
    if not parts:
        raise n.error("a compound needs parts", "parts")
    return tuple(parts)


def _colour(n: Node) -> tuple[float, float, float]:
    c = n.vec("colour", 3, [0.6, 0.6, 0.6])
    if not all(0.0 <= x <= 1.0 for x in c):
        raise n.error("colour components must be in [0, 1]", "colour")
    return (c[0], c[1], c[2])


def _obstacle(n: Node) -> Obstacle:
    n.check_keys({"name", "shape", "size", "parts", "position", "yaw_deg", "colour"})
    return Obstacle(n.str("name"), _parts(n), _T_planar(n), _colour(n))


def _object(n: Node) -> ObjectModel:
    n.check_keys({"name", "id", "shape", "size", "parts", "colour", "tags", "movable"})
    parts = _parts(n)
    obj = ObjectModel(n.int("id", lo=1, hi=99), n.str("name"), parts, _colour(n))
    extents = obj.extents_m
    tags = []
    for t in n.items("tags", required=False):
        t.check_keys({"family", "id", "size_m", "face", "offset_m", "part"})
        face = t.str("face", choices=FACES)
        offset = t.vec("offset_m", 2, [0.0, 0.0])
        size = t.num("size_m", lo=0.005, hi=1.0)
        if t.has("part"):  # on a face of one part of a compound, in that part's frame
            part = parts[t.int("part", lo=0, hi=len(parts) - 1)]
            T_object_tag = part.T_object_part @ tag_pose_on_face(part.size_m, face, offset)
        else:  # on a face of the object's bounding box
            T_object_tag = tag_pose_on_face(extents, face, offset)
        tags.append(
            TagModel(
                t.str("family", "tag36h11", choices=TAG_FAMILIES),
                t.int("id", lo=0),
                size,
                face,
                (offset[0], offset[1]),
                T_object_tag,
            )
        )
    return ObjectModel(obj.object_id, obj.name, parts, obj.colour, tuple(tags), n.bool("movable", True))


def _robot(n: Node) -> RobotModel:
    n.check_keys({"name", "base", "body", "neck", "cameras"})
    body = n.mapping("body")
    neck = n.mapping("neck")
    cams = n.mapping("cameras")
    pan_lim = np.radians(neck.vec("pan_limits_deg", 2))
    tilt_lim = np.radians(neck.vec("tilt_limits_deg", 2))
    for key, lim in (("pan_limits_deg", pan_lim), ("tilt_limits_deg", tilt_lim)):
        if lim[0] >= lim[1]:
            raise neck.error("the lower limit must be below the upper one", key)
    limits = NeckLimits(
        (float(pan_lim[0]), float(pan_lim[1])),
        (float(tilt_lim[0]), float(tilt_lim[1])),
        neck.num("max_velocity_rad_s", lo=0.01),
        neck.num("max_acceleration_rad_s2", lo=0.01),
    )
    w, h = cams.int("width", lo=16, hi=4096), cams.int("height", lo=16, hi=4096)
    cameras = stereo_pair(
        w,
        h,
        cams.num("fx", lo=1.0),
        cams.num("fy", lo=1.0),
        cams.num("baseline_m", lo=0.0),
        np.array(cams.vec("position_in_head_m", 3)),
    )
    return RobotModel(
        n.str("name", "hrp2"),
        _T_planar(n.mapping("base")),
        body.num("height_m", lo=0.1),
        body.num("width_m", lo=0.1),
        body.num("depth_m", 0.35, lo=0.05),
        np.array(neck.vec("pan_axis_m", 3)),
        np.array(neck.vec("tilt_offset_m", 3)),
        limits,
        cameras,
    )


def _person(n: Node) -> PersonModel:
    n.check_keys(
        {
            "name",
            "seat",
            "head_in_seat_m",
            "eyes_in_head_m",
            "cap_markers_in_head_m",
            "posture",
            "fov_deg",
            "cone_deg",
            "wrist_markers",
            "hand_clusters",
            "hand_cluster_in_hand_m",
        }
    )
    markers = n.mapping("cap_markers_in_head_m")
    labels = tuple(markers.keys())
    if len(labels) < 4:
        raise markers.error("a cap needs 4 or more markers")
    p_markers = np.array([markers.vec(lab, 3) for lab in labels])
    posture = n.mapping("posture")
    posture.check_keys({"left_hand_m", "right_hand_m"})
    fov = n.num("fov_deg", 120.0, lo=10.0, hi=170.0)
    cone = n.num("cone_deg", 30.0, lo=1.0, hi=fov)
    wrists, clusters = _hands(n, "wrist_markers"), _hands(n, "hand_clusters")
    both = [w for w in n.items("hand_clusters") if w.value in wrists] if clusters else []
    if both:
        raise both[0].error(f"the {both[0].value} hand has a wrist marker already: a hand carries one or the other")
    layout = HAND_CLUSTER_M.copy()
    if n.has("hand_cluster_in_hand_m"):  # like the cap: label -> [x, y, z], hand frame
        m = n.mapping("hand_cluster_in_hand_m")
        if len(m.value) != 3:
            raise m.error(f"a hand cluster has exactly 3 markers, got {len(m.value)}")
        layout = np.array([m.vec(lab, 3) for lab in m.value])
        d = np.sort([np.linalg.norm(layout[i] - layout[j]) for i, j in ((0, 1), (0, 2), (1, 2))])
        if d[0] < 0.02 or np.min(np.diff(d)) < 0.004:
            raise m.error(
                f"hand cluster distances {np.round(d * 1000, 1).tolist()} mm: each must be >= 20 mm and differ "
                "from the others by >= 4 mm (each marker is known by its two distances)"
            )
    return PersonModel(
        n.str("name"),
        _T_planar(n.mapping("seat")),
        np.array(n.vec("head_in_seat_m", 3)),
        np.array(n.vec("eyes_in_head_m", 3)),
        labels,
        p_markers,
        Posture(np.array(posture.vec("left_hand_m", 3)), np.array(posture.vec("right_hand_m", 3))),
        fov,
        cone,
        wrist_markers=wrists,
        hand_clusters=clusters,
        p_hand_cluster=layout,
    )


def _hands(n: Node, key: str) -> tuple[str, ...]:
    """A person's list of hands (``left``/``right``, each once) under ``key``; empty when absent."""
    if not n.has(key):
        return ()
    nodes = n.items(key)
    sides = tuple(w.value for w in nodes)
    for k, side in enumerate(sides):
        if side not in ("left", "right") or side in sides[:k]:
            raise nodes[k].error(f"{side!r}: expected left or right, each hand once")
    return sides


__all__ = ["Knowledge", "ScenarioError", "load_knowledge", "parse_knowledge", "resolve", "builtin_names", "load_root"]
