"""The robot's stereo camera images, rendered with pyrender (headless EGL), tags as real textures.

``StereoRenderer`` builds one pyrender scene of the whole world once (obstacles, the robot's body
and head, each person's body and head, each object with its AprilTags as textured quads) and, per
frame, only moves nodes: objects, heads and the camera. Every ``StereoRenderer`` of a process draws
through one shared ``OffscreenRenderer`` (creating one costs ~250 ms, and a second one in the same
process cannot draw meshes bound to the first); rendering (state and draws) is serialised by one
lock and the EGL context is released after each frame, so any thread may render. Several
``StereoRenderer`` in one process work, but switching between their scenes re-uploads meshes.

Camera frames: a camera pose is given as ``T_world_camera`` of the OpenCV optical frame (X right,
Y down, Z forward). pyrender's camera looks along its -Z with +Y up and X right, so its pose is
``T_world_camera @ T_OPTICAL_GL`` with ``T_OPTICAL_GL = diag(1, -1, -1, 1)`` (a half turn about
X). Pixel convention: OpenCV's, pixel (u, v) centred at integer coordinates; OpenGL's window
coordinates put pixel centres at +0.5, so the principal point given to pyrender is ``c + 0.5``.

Shading: Lambert (ambient plus directional lights) baked per face into vertex colours and drawn
with pyrender's FLAT shader; on llvmpipe this is 2 to 3 times faster than pyrender's PBR shader
at 640x480. Moving bodies are re-shaded when they turn by more than ``RESHADE_RAD``. Only the
colour buffer is read back (pyrender would also read and linearise depth).

Elements (names used by ``hide``): ``obstacle/<name>``, ``robot/body``, ``robot/head``,
``person/<name>/body``, ``person/<name>/head``, ``object/<name>``. The robot's own head is never
drawn in its own cameras (the cameras sit inside the head's box).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np
import trimesh
from PIL import Image as PILImage
from shared_attention.scene.gl import GL_LOCK, release_context, shared_renderer
from shared_attention.scene.gl import pyrender as _import_pyrender
from shared_attention.scene.meshes import box, person_body_meshes
from shared_attention.scene.objects import ObjectModel, TagModel
from shared_attention.scene.person import PersonModel, Posture
from shared_attention.scene.robot import CameraModel
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import checked_transform, transform_points
from shared_attention.sim import face_texture
from shared_attention.sim.gl_flat import render_flat
from shared_attention.sim.tag_texture import quad_size_m, tag_texture_rgb

pyrender = _import_pyrender()

#: pyrender's camera frame (X right, Y up, looking along -Z) in the optical frame (X right, Y down,
#: Z forward).
T_OPTICAL_GL = np.diag([1.0, -1.0, -1.0, 1.0])

ZNEAR_M = 0.02
ZFAR_M = 30.0
RESHADE_RAD = math.radians(1.0)
BACKGROUND = (0.62, 0.66, 0.72)
ROBOT_COLOUR = (0.78, 0.80, 0.84)
BODY_COLOUR = (0.25, 0.45, 0.55)
SKIN_COLOUR = (0.85, 0.68, 0.55)


# --- shading and geometry ----------------------------------------------------------------------


@dataclass(frozen=True)
class Lighting:
    """Ambient plus directional lights; ``shade`` is the Lambert factor of surfaces by normal."""

    ambient: float = 0.38
    #: (direction the light travels in the world, intensity): a key light from above and behind
    #: the robot (onto the tags facing it and the person), a weaker fill from the person's side.
    lights: tuple[tuple[tuple[float, float, float], float], ...] = (
        ((1.0, 0.3, -1.2), 0.62),
        ((-1.0, -0.5, -0.8), 0.28),
    )

    def shade(self, normals_world: np.ndarray) -> np.ndarray:
        n = np.atleast_2d(normals_world)
        s = np.full(len(n), self.ambient)
        for direction, intensity in self.lights:
            d = np.asarray(direction, dtype=float)
            s += intensity * np.clip(n @ (-d / np.linalg.norm(d)), 0.0, None)
        return np.clip(s, 0.0, 1.0)


_PLAIN = pyrender.MetallicRoughnessMaterial(
    baseColorFactor=(1.0, 1.0, 1.0, 1.0), metallicFactor=0.0, roughnessFactor=1.0, alphaMode="OPAQUE"
)


def _flat_primitive(
    m: trimesh.Trimesh,
    colour: tuple[float, float, float],
    R_world_local: np.ndarray,
    lighting: Lighting,
    smooth: bool = False,
) -> pyrender.Primitive:
    """Triangles of ``m`` (local frame) with Lambert colours for the rotation: per face (sharp
    edges, un-indexed vertices) or, ``smooth``, per vertex from the vertex normals (curved bodies)."""
    if smooth:
        shade = lighting.shade(m.vertex_normals @ R_world_local.T)
        rgba = np.ones((len(m.vertices), 4), dtype=np.float32)
        rgba[:, :3] = shade[:, None] * np.asarray(colour)[None, :]
        return pyrender.Primitive(
            positions=m.vertices, normals=m.vertex_normals, color_0=rgba, indices=m.faces, material=_PLAIN
        )
    return _flat_faces_primitive([(m, colour)], R_world_local, lighting)


def _flat_faces_primitive(
    parts: list[tuple[trimesh.Trimesh, tuple[float, float, float]]], R_world_local: np.ndarray, lighting: Lighting
) -> pyrender.Primitive:
    """The parts' triangles, in order, as one un-indexed primitive with Lambert colours per face:
    one draw rasterises the same triangles in the same order as one draw a part."""
    positions, normals, colours = [], [], []
    for m, colour in parts:
        shade = lighting.shade(m.face_normals @ R_world_local.T)
        rgba = np.ones((len(m.faces), 4), dtype=np.float32)
        rgba[:, :3] = shade[:, None] * np.asarray(colour)[None, :]
        positions.append(m.vertices[m.faces].reshape(-1, 3))
        normals.append(np.repeat(m.face_normals, 3, axis=0))
        colours.append(np.repeat(rgba, 3, axis=0))
    return pyrender.Primitive(
        positions=np.concatenate(positions),
        normals=np.concatenate(normals),
        color_0=np.concatenate(colours),
        material=_PLAIN,
    )


def tag_quad(tag: TagModel, min_px: int = 256) -> trimesh.Trimesh:
    """The tag as a textured quad in the object frame, white border included, facing out of the face.

    In the tag frame (X right, Y down, Z into the tag) the quad spans +-h in X and Y at Z = 0 and
    faces -Z. UV (0, 0) is the texture's bottom-left, which is the tag's (-h, +h) corner.
    """
    h = quad_size_m(tag.family, tag.size_m) / 2.0
    v_tag = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])  # TL, TR, BR, BL
    uv = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    faces = np.array([[0, 2, 1], [0, 3, 2]])  # normals along the tag's -Z: out of the face
    image = PILImage.fromarray(tag_texture_rgb(tag.family, tag.tag_id, min_px))
    material = trimesh.visual.material.SimpleMaterial(image=image)
    visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    return trimesh.Trimesh(transform_points(tag.T_object_tag, v_tag), faces, visual=visual, process=False)


@dataclass
class _TagQuad:
    quad: trimesh.Trimesh
    texture: pyrender.Texture  # shared by every rebuild, so it is uploaded once

    @classmethod
    def of(cls, tag: TagModel, min_px: int) -> _TagQuad:
        quad = tag_quad(tag, min_px)
        gltf = pyrender.GLTF
        sampler = pyrender.Sampler(
            magFilter=gltf.LINEAR,
            minFilter=gltf.LINEAR_MIPMAP_LINEAR,
            wrapS=gltf.CLAMP_TO_EDGE,
            wrapT=gltf.CLAMP_TO_EDGE,
        )
        rgb = np.asarray(quad.visual.material.image.convert("RGB"))
        return cls(quad, pyrender.Texture(source=rgb, source_channels="RGB", sampler=sampler))

    def primitive(self, R_world_local: np.ndarray, lighting: Lighting) -> pyrender.Primitive:
        m = self.quad
        s = float(lighting.shade(m.face_normals[:1] @ R_world_local.T)[0])
        material = pyrender.MetallicRoughnessMaterial(
            baseColorTexture=self.texture,
            baseColorFactor=(s, s, s, 1.0),
            metallicFactor=0.0,
            roughnessFactor=1.0,
            alphaMode="OPAQUE",
        )
        return pyrender.Primitive(
            positions=m.vertices[m.faces].reshape(-1, 3),
            normals=np.repeat(m.face_normals, 3, axis=0),
            texcoord_0=m.visual.uv[m.faces].reshape(-1, 2),
            material=material,
        )


@dataclass
class _Body:
    """A rigid element in its own frame: coloured meshes and tag quads, shaded for a rotation."""

    parts: list[tuple[trimesh.Trimesh, tuple[float, float, float]]]
    tags: list[_TagQuad] = field(default_factory=list)
    smooth: bool = False

    def mesh(self, R_world_local: np.ndarray, lighting: Lighting, merged: bool = True) -> pyrender.Mesh:
        """``merged``: the flat parts as one primitive (one draw, the same image), else one each."""
        if merged and not self.smooth and len(self.parts) > 1:
            prims = [_flat_faces_primitive(self.parts, R_world_local, lighting)]
        else:
            prims = [_flat_primitive(m, c, R_world_local, lighting, self.smooth) for m, c in self.parts]
        prims += [t.primitive(R_world_local, lighting) for t in self.tags]
        return pyrender.Mesh(primitives=prims)


def _face_quad(person, head: trimesh.Trimesh) -> _TagQuad:
    """The person's photographic face as a textured element of the head (sim/face_texture.py)."""
    mesh = face_texture.face_mesh(person.p_head_eyes, head_extents_m=person.head_extents_m())
    gltf = pyrender.GLTF
    sampler = pyrender.Sampler(
        magFilter=gltf.LINEAR, minFilter=gltf.LINEAR_MIPMAP_LINEAR, wrapS=gltf.CLAMP_TO_EDGE, wrapT=gltf.CLAMP_TO_EDGE
    )
    rgb = face_texture.textured_photo()
    return _TagQuad(mesh, pyrender.Texture(source=rgb, source_channels="RGB", sampler=sampler))


def object_body(obj: ObjectModel, tag_px: int = 256) -> _Body:
    return _Body([(p.mesh(), obj.colour) for p in obj.parts], [_TagQuad.of(t, tag_px) for t in obj.tags])


# --- checks ------------------------------------------------------------------------------------


def _check_angle(a: float, what: str) -> float:
    a = float(a)
    if not math.isfinite(a):
        raise ValueError(f"{what} must be finite, got {a}")
    return a


def _camera_triplet(camera: CameraModel | tuple[np.ndarray, int, int]) -> tuple[np.ndarray, int, int]:
    if isinstance(camera, tuple):
        if len(camera) != 3:
            raise ValueError(f"camera: expected (K, width, height), got {len(camera)} items")
        K, w, h = camera
    else:
        K, w, h = camera.K, camera.width, camera.height
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"camera: K must be a finite 3x3 matrix with positive focal lengths, got {K.tolist()}")
    if not (isinstance(w, int | np.integer) and isinstance(h, int | np.integer)) or not (
        16 <= w <= 4096 and 16 <= h <= 4096
    ):
        raise ValueError(f"camera: width and height must be integers in [16, 4096], got {w!r} x {h!r}")
    return K, int(w), int(h)


def _turn_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    c = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


# --- the renderer ------------------------------------------------------------------------------


class StereoRenderer:
    """Renders the robot's left and right images (and any other view) of one scenario's world.

    ``noise_sigma`` is the standard deviation of additive Gaussian pixel noise in grey levels,
    ``blur_px`` the sigma (pixels) of a Gaussian blur applied before the noise (optics, then
    sensor); both apply to ``render_stereo`` and to ``render_view(..., sensor=True)``. The noise
    sequence is reproducible from ``seed``. ``tag_px`` is the tag textures' size in pixels.
    """

    def __init__(
        self,
        knowledge: Knowledge,
        noise_sigma: float = 0.0,
        blur_px: float = 0.0,
        seed: int = 0,
        tag_px: int = 256,
        lighting: Lighting | None = None,
        samples: int = 1,
        faces: bool = False,
        pyrender_pass: bool = False,
    ):
        """``samples`` per pixel: 1 is a point-sampling sensor whose optics are the Gaussian
        ``blur_px`` (half the cost of 4x antialiasing on llvmpipe, and the same tag poses within the
        noise of ``bench viman accuracy``); 4 is pyrender's antialiasing. ``faces``: each person's
        head carries a photographic face (sim/face_texture.py), for the face tracker.
        ``pyrender_pass``: draw through pyrender's own forward pass, one primitive a part (the
        reference that the trimmed pass, sim/gl_flat.py, and the merged parts are compared with)."""
        self.pyrender_pass = bool(pyrender_pass)
        if samples not in (1, 2, 4, 8):
            raise ValueError(f"samples must be 1, 2, 4 or 8, got {samples}")
        self.samples = samples
        if not (math.isfinite(noise_sigma) and noise_sigma >= 0):
            raise ValueError(f"noise_sigma must be a finite number >= 0, got {noise_sigma}")
        if not (math.isfinite(blur_px) and blur_px >= 0):
            raise ValueError(f"blur_px must be a finite number >= 0, got {blur_px}")
        self.knowledge = knowledge
        self.noise_sigma = float(noise_sigma)
        self.blur_px = float(blur_px)
        self.lighting = lighting or Lighting()
        self._rng = np.random.default_rng(seed)
        self._noise_pool: tuple[np.ndarray, np.ndarray] | None = None
        self._robot = knowledge.robot
        self._scene = pyrender.Scene(bg_color=(*BACKGROUND, 1.0), ambient_light=(0.0, 0.0, 0.0))
        self._nodes: dict[str, pyrender.Node] = {}
        self._bodies: dict[str, _Body] = {}
        self._shaded_R: dict[str, np.ndarray] = {}
        self._postures: dict[str, Posture] = {}
        self._camera_nodes: dict[tuple, pyrender.Node] = {}
        self._faces = bool(faces)
        self._build(tag_px)

    # --- scene ----------------------------------------------------------------------------------

    def _place(self, name: str, T_world_local: np.ndarray, visible: bool = True) -> None:
        """Put element ``name`` at ``T_world_local``, re-shading it if it turned since last shaded."""
        R = T_world_local[:3, :3]
        node = self._nodes.get(name)
        if node is None or _turn_rad(self._shaded_R[name], R) > RESHADE_RAD:
            if node is not None:
                self._scene.remove_node(node)
            mesh = self._bodies[name].mesh(R, self.lighting, merged=not self.pyrender_pass)
            node = self._scene.add(mesh, name=name, pose=T_world_local)
            self._nodes[name], self._shaded_R[name] = node, R.copy()
        else:
            self._scene.set_pose(node, T_world_local)
        node.mesh.is_visible = visible

    def _build(self, tag_px: int) -> None:
        k = self.knowledge
        for obs in k.obstacles:
            self._bodies[f"obstacle/{obs.name}"] = _Body([(obs.mesh(), obs.colour)])
            self._place(f"obstacle/{obs.name}", np.eye(4))
        boxes = [(box(ext, T), ROBOT_COLOUR) for _, ext, T in self._robot.body_boxes()]
        self._bodies["robot/body"] = _Body(boxes)
        self._place("robot/body", np.eye(4))
        ext, T_world_headbox = self._robot.head_box(0.0, 0.0)
        T_head_box = np.linalg.inv(self._robot.T_world_head(0.0, 0.0)) @ T_world_headbox
        self._bodies["robot/head"] = _Body([(box(ext, T_head_box), ROBOT_COLOUR)])
        self._place("robot/head", self._robot.T_world_head(0.0, 0.0))
        for person in k.persons:
            self._set_person_body(person, person.posture)
            head = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
            head.apply_scale(person.head_extents_m() / 2.0)
            face = _face_quad(person, head) if self._faces else None
            if face is not None:
                head = face_texture.head_behind_face(head, face.quad)
            parts, faces = [(head, SKIN_COLOUR)], [face] if face is not None else []
            self._bodies[f"person/{person.name}/head"] = _Body(parts, faces, smooth=True)
            self._place(f"person/{person.name}/head", person.T_world_head_nominal())
        for obj in k.objects:
            self._bodies[f"object/{obj.name}"] = object_body(obj, tag_px)
            self._place(f"object/{obj.name}", np.eye(4), visible=False)

    def _set_person_body(self, person: PersonModel, posture: Posture) -> None:
        old = self._postures.get(person.name)
        if (
            old is not None
            and np.array_equal(old.left_hand_m, posture.left_hand_m)
            and np.array_equal(old.right_hand_m, posture.right_hand_m)
        ):
            return
        name = f"person/{person.name}/body"
        if name in self._nodes:
            self._scene.remove_node(self._nodes.pop(name))
        self._bodies[name] = _Body([(m, BODY_COLOUR) for m in person_body_meshes(person, posture).values()])
        self._place(name, np.eye(4))
        self._postures[person.name] = posture

    @property
    def elements(self) -> tuple[str, ...]:
        """Names of the scene's elements, as ``hide`` takes them."""
        return tuple(self._nodes)

    def set_state(
        self,
        T_world_objects: Mapping[str, np.ndarray],
        pan_rad: float,
        tilt_rad: float,
        T_world_heads: Mapping[str, np.ndarray] | None = None,
        postures: Mapping[str, Posture] | None = None,
    ) -> None:
        """Move the scene's nodes: objects absent from ``T_world_objects`` are not drawn, persons
        absent from ``T_world_heads`` keep their nominal head pose, and from ``postures`` their
        scenario posture. Everything is checked before anything moves."""
        pan_rad, tilt_rad = _check_angle(pan_rad, "pan_rad"), _check_angle(tilt_rad, "tilt_rad")
        known = {o.name for o in self.knowledge.objects}
        for name in T_world_objects:
            if name not in known:
                raise ValueError(f"T_world_objects: unknown object {name!r} (known: {', '.join(sorted(known))})")
        objects = {n: checked_transform(T, f"T_world_objects[{n!r}]") for n, T in T_world_objects.items()}
        persons = {p.name: p for p in self.knowledge.persons}
        for what, given in (("T_world_heads", T_world_heads), ("postures", postures)):
            for name in given or {}:
                if name not in persons:
                    raise ValueError(f"{what}: unknown person {name!r} (known: {', '.join(sorted(persons))})")
        heads = {n: checked_transform(T, f"T_world_heads[{n!r}]") for n, T in (T_world_heads or {}).items()}
        for name, p in (postures or {}).items():
            for side in ("left_hand_m", "right_hand_m"):
                v = np.asarray(getattr(p, side), dtype=float)
                if v.shape != (3,) or not np.all(np.isfinite(v)):
                    raise ValueError(f"postures[{name!r}].{side}: expected 3 finite numbers, got {v.tolist()}")

        for obj in self.knowledge.objects:
            T = objects.get(obj.name)
            if T is None:
                self._nodes[f"object/{obj.name}"].mesh.is_visible = False
            else:
                self._place(f"object/{obj.name}", T)
        self._place("robot/head", self._robot.T_world_head(pan_rad, tilt_rad))
        for name, person in persons.items():
            self._place(f"person/{name}/head", heads.get(name, person.T_world_head_nominal()))
            self._set_person_body(person, (postures or {}).get(name, person.posture))

    # --- rendering --------------------------------------------------------------------------------

    def _camera_node(self, K: np.ndarray, width: int, height: int) -> pyrender.Node:
        key = (width, height, *np.round(K.ravel(), 9))
        node = self._camera_nodes.get(key)
        if node is None:
            cam = pyrender.IntrinsicsCamera(K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5, znear=ZNEAR_M, zfar=ZFAR_M)
            node = self._scene.add(cam, name=f"camera/{len(self._camera_nodes)}")
            self._camera_nodes[key] = node
        return node

    def _draw(
        self, K: np.ndarray, width: int, height: int, T_world_camera: np.ndarray, hide: Iterable[str]
    ) -> np.ndarray:
        hidden = [self._nodes[n].mesh for n in hide]
        was = [m.is_visible for m in hidden]
        with GL_LOCK:
            node = self._camera_node(K, width, height)
            self._scene.main_camera_node = node
            self._scene.set_pose(node, T_world_camera @ T_OPTICAL_GL)
            for m in hidden:
                m.is_visible = False
            r = shared_renderer(width, height, samples=self.samples)
            try:
                if self.pyrender_pass:
                    colour, _ = r.render(self._scene, flags=pyrender.RenderFlags.FLAT)
                else:
                    colour = render_flat(r, self._scene)
            finally:
                for m, v in zip(hidden, was, strict=True):
                    m.is_visible = v
                release_context(r)
        return np.ascontiguousarray(colour[:, :, :3])

    def _noise(self, shape: tuple[int, ...]) -> np.ndarray:
        """Gaussian noise (rounded to grey levels, int16) for one image: a window at a random offset
        of a pool of i.i.d. draws four images long, drawn once (numpy's normal draws cost ~12 ms per
        640x480x3 image here, the window ~0 ms)."""
        up, down = self._noise_parts(shape)
        return up.astype(np.int16) - down

    def _noise_parts(self, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """``_noise``'s window as its positive and negative parts, grey levels (uint8): the pool is
        kept so, its two parts as large as the int16 draws, for saturating uint8 arithmetic."""
        n = int(np.prod(shape))
        if self._noise_pool is None or len(self._noise_pool[0]) < 2 * n:
            draws = self._rng.standard_normal(4 * n, dtype=np.float32) * np.float32(self.noise_sigma)
            levels = np.rint(np.clip(draws, -255, 255)).astype(np.int16)
            self._noise_pool = (np.clip(levels, 0, 255).astype(np.uint8), np.clip(-levels, 0, 255).astype(np.uint8))
        start = int(self._rng.integers(0, len(self._noise_pool[0]) - n + 1))
        return tuple(a[start : start + n].reshape(shape) for a in self._noise_pool)

    def _sensor(self, img: np.ndarray) -> np.ndarray:
        if self.blur_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur_px)
        if self.noise_sigma > 0:
            # clip(img + noise, 0, 255) as two saturating uint8 steps: a grey level's noise is either
            # added or taken away (the other part is 0), so neither step saturates what the other needs
            up, down = self._noise_parts(img.shape)
            img = cv2.subtract(cv2.add(img, up), down)
        return img

    def render_stereo(
        self,
        T_world_objects: Mapping[str, np.ndarray],
        pan_rad: float,
        tilt_rad: float,
        T_world_heads: Mapping[str, np.ndarray] | None = None,
        postures: Mapping[str, Posture] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The left and right camera images (H x W x 3 uint8 RGB) with the neck at (pan, tilt)."""
        with GL_LOCK:  # the scene's state and the draws together, so that threads may share it
            self.set_state(T_world_objects, pan_rad, tilt_rad, T_world_heads, postures)
            out = []
            for side in ("left", "right"):
                cam = self._robot.cameras[side]
                T = self._robot.T_world_camera(side, pan_rad, tilt_rad)
                out.append(self._draw(cam.K, cam.width, cam.height, T, ("robot/head",)))
        return self._sensor(out[0]), self._sensor(out[1])

    def render_view(
        self,
        camera: CameraModel | tuple[np.ndarray, int, int],
        T_world_camera: np.ndarray,
        T_world_objects: Mapping[str, np.ndarray] | None = None,
        pan_rad: float = 0.0,
        tilt_rad: float = 0.0,
        T_world_heads: Mapping[str, np.ndarray] | None = None,
        postures: Mapping[str, Posture] | None = None,
        hide: Iterable[str] = (),
        sensor: bool = False,
    ) -> np.ndarray:
        """The world seen by any pinhole camera (``CameraModel`` or ``(K, width, height)``) whose
        optical frame is at ``T_world_camera``, as H x W x 3 uint8 RGB. With ``T_world_objects``
        None the scene keeps the state of the last call; otherwise it is set as ``set_state`` does.
        ``hide`` names elements left out (e.g. ``person/alice/head`` for a view from her eyes)."""
        K, w, h = _camera_triplet(camera)
        T_world_camera = checked_transform(T_world_camera, "T_world_camera")
        hide = tuple(hide)
        unknown = [n for n in hide if n not in self._nodes]
        if unknown:
            raise ValueError(f"hide: unknown elements {unknown} (known: {', '.join(self._nodes)})")
        with GL_LOCK:
            if T_world_objects is not None:
                self.set_state(T_world_objects, pan_rad, tilt_rad, T_world_heads, postures)
            img = self._draw(K, w, h, T_world_camera, hide)
        return self._sensor(img) if sensor else img
