"""Encoding and validating decoding of messages.

``decode`` never lets a library exception escape: every failure is a ``DecodeError`` that says
what was expected, what came, and where in the message.
"""

from __future__ import annotations

import math
import typing
from typing import TypeVar

import msgspec
from shared_attention.interfaces.messages import (
    ALL_MESSAGES,
    STAMP_WINDOW_NS,
    CameraImages,
    HeadPose,
    Image,
    JointCommand,
    JointState,
    MarkerFrame,
    Message,
    Pose,
    StereoImages,
)

M = TypeVar("M", bound=Message)

MAX_PAYLOAD_BYTES = 32 * 1024 * 1024
_CHANNELS = {"mono8": 1, "rgb8": 3, "bgr8": 3}

_encoder = msgspec.msgpack.Encoder()


class _NoSchema(Message, tag="\x00no-schema"):
    """Never sent. Decoding ``expected | _NoSchema`` (a tagged union) makes msgspec require the
    ``schema`` tag: decoded as one Struct type alone, a payload without a tag would be accepted."""


_decoders: dict[type, msgspec.msgpack.Decoder] = {t: msgspec.msgpack.Decoder(t | _NoSchema) for t in ALL_MESSAGES}
SCHEMAS: dict[str, type[Message]] = {t.__struct_config__.tag: t for t in ALL_MESSAGES}


class DecodeError(ValueError):
    """A payload that is not a valid message of the expected type.

    ``kind`` is one of: ``too_large``, ``not_msgpack``, ``unknown_schema``, ``wrong_schema``,
    ``wrong_version``, ``invalid`` (types, shapes, bounds), ``not_finite``, ``bad_stamp`` (check_stamp).
    """

    def __init__(self, kind: str, detail: str):
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


class _Peek(msgspec.Struct):
    schema: str = ""


_peek = msgspec.msgpack.Decoder(_Peek)


def schema_of(msg_type: type[Message]) -> str:
    return msg_type.__struct_config__.tag


def encode(msg: Message) -> bytes:
    return _encoder.encode(msg)


def decode(data: bytes | bytearray | memoryview, expected: type[M]) -> M:
    """Decode and validate ``data`` as a message of type ``expected``."""
    if len(data) > MAX_PAYLOAD_BYTES:
        raise DecodeError("too_large", f"{len(data)} bytes > {MAX_PAYLOAD_BYTES}")
    try:
        msg = _decoders[expected].decode(data)
    except msgspec.ValidationError as e:
        raise _classify(data, expected, str(e)) from None
    except msgspec.DecodeError as e:
        raise DecodeError("not_msgpack", str(e)) from None
    except RecursionError:  # msgspec skips unknown fields recursively: a deeply nested one overflows
        raise DecodeError("invalid", "payload nested too deeply") from None
    if not isinstance(msg, expected):
        raise DecodeError("unknown_schema", f"expected {schema_of(expected)}, got {schema_of(type(msg))!r}")
    validate(msg)
    return msg


def _classify(data, expected: type[Message], detail: str) -> DecodeError:
    want = schema_of(expected)
    try:
        got = _peek.decode(data).schema
    except (msgspec.ValidationError, msgspec.DecodeError, RecursionError):
        return DecodeError("invalid", detail)
    if not got:
        return DecodeError("unknown_schema", f"expected {want}, the payload has no schema tag ({detail})")
    if got == want:
        return DecodeError("invalid", detail)
    name, _, _ = got.partition("@")
    if name == want.partition("@")[0]:
        return DecodeError("wrong_version", f"expected {want}, got {got!r}")
    if got in SCHEMAS:
        return DecodeError("wrong_schema", f"expected {want}, got {got!r}")
    return DecodeError("unknown_schema", f"expected {want}, got {got!r}")


def check_stamp(msg: Message, now_ns: int, window_ns: int = STAMP_WINDOW_NS) -> None:
    """``stamp_ns`` within ``window_ns`` (a day) of the receiver's clock ``now_ns``: a stamp from
    another epoch would poison every latency and dwell computed from it."""
    if abs(msg.stamp_ns - now_ns) > window_ns:
        raise DecodeError(
            "bad_stamp", f"$.stamp_ns = {msg.stamp_ns} is more than {window_ns / 3.6e12:g} h from now ({now_ns})"
        )


def validate(msg: Message) -> None:
    """Checks beyond the types: finite floats, consistent lengths, image sizes (against their
    calibration), unit quaternions."""
    if not _finite_fast(msg):  # the exact check, with the path of what failed, only when needed
        _check_finite(msg, "$")
    if isinstance(msg, JointState | JointCommand):
        if not (len(msg.names) == len(msg.position_rad) == len(msg.velocity_rad_s)):
            raise DecodeError("invalid", "names, position_rad and velocity_rad_s differ in length")
    elif isinstance(msg, MarkerFrame):
        if msg.labels and len(msg.labels) != len(msg.positions_m):
            raise DecodeError("invalid", "labels and positions_m differ in length")
    elif isinstance(msg, StereoImages):
        _check_image(msg.left, "$.left")
        _check_image(msg.right, "$.right")
        for side, img, info in (("left", msg.left, msg.left_info), ("right", msg.right, msg.right_info)):
            if (img.width, img.height) != (info.width, info.height):
                raise DecodeError(
                    "invalid",
                    f"$.{side} is {img.width}x{img.height}, its calibration $.{side}_info {info.width}x{info.height}",
                )
    elif isinstance(msg, CameraImages):
        for i, img in enumerate(msg.images):
            _check_image(img, f"$.images[{i}]")
    elif isinstance(msg, HeadPose):
        if abs(math.hypot(*msg.gaze_dir) - 1.0) > 1e-3:
            raise DecodeError("invalid", "$.gaze_dir is not a unit vector")


def _check_image(img: Image, path: str) -> None:
    ch = _CHANNELS.get(img.encoding)
    if ch is None:
        raise DecodeError("invalid", f"{path}.encoding {img.encoding!r} not in {sorted(_CHANNELS)}")
    if img.width <= 0 or img.height <= 0:
        raise DecodeError("invalid", f"{path} has size {img.width}x{img.height}")
    if len(img.data) != img.width * img.height * ch:
        raise DecodeError("invalid", f"{path}.data has {len(img.data)} bytes, {img.width}x{img.height}x{ch} expected")


def _check_finite(value, path: str) -> None:
    if isinstance(value, float):
        if not math.isfinite(value):
            raise DecodeError("not_finite", f"{path} = {value}")
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _check_finite(v, f"{path}[{i}]")
    elif isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{path}.{k}")
    elif isinstance(value, msgspec.Struct):
        for name in value.__struct_fields__:
            _check_finite(getattr(value, name), f"{path}.{name}")
        if isinstance(value, Pose):
            n = math.sqrt(sum(q * q for q in value.quat_xyzw))
            if abs(n - 1.0) > 1e-3:
                raise DecodeError("invalid", f"{path}.quat_xyzw has norm {n:.4f}, not 1")


# --- the fast path of the finite check ----------------------------------------------------------
# Per struct type, once: which fields hold floats and how (a float, a sequence of floats, a list of
# float sequences, a struct, a list of structs). A sequence of floats is finite when its sum is
# (inf - inf is nan); a sum that overflows sends the message to the exact check above, which then
# accepts it. No Python loop per float, no path string per element: a 2-joint JointState costs
# about 1 us instead of 17.

_FLOAT, _FLOATS, _FLOATSS, _STRUCT, _STRUCTS, _ANY = range(6)
_PLANS: dict[type, tuple[tuple[str, int, type | None], ...]] = {}


def _strip(tp):
    while typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _is_floats(tp) -> bool:
    """tuple[float, ...], tuple[float, float, float], list[float]."""
    tp = _strip(tp)
    if typing.get_origin(tp) not in (list, tuple):
        return False
    args = [a for a in typing.get_args(tp) if a is not Ellipsis]
    return bool(args) and all(_strip(a) is float for a in args)


def _kind(tp) -> tuple[int, type | None] | None:
    tp = _strip(tp)
    if tp is float:
        return _FLOAT, None
    if tp in (int, str, bool, bytes):
        return None
    if isinstance(tp, type) and issubclass(tp, msgspec.Struct):
        return _STRUCT, tp
    if _is_floats(tp):
        return _FLOATS, None
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is list and len(args) == 1:
        inner = _strip(args[0])
        if inner in (int, str, bool, bytes):
            return None
        if _is_floats(inner):
            return _FLOATSS, None
        if isinstance(inner, type) and issubclass(inner, msgspec.Struct):
            return _STRUCTS, inner
    if origin is dict and len(args) == 2 and all(_strip(a) in (int, str, bool) for a in args):
        return None
    return _ANY, None


def _plan(cls: type) -> tuple[tuple[str, int, type | None], ...]:
    plan = _PLANS.get(cls)
    if plan is None:
        hints = typing.get_type_hints(cls, include_extras=True)
        fields = []
        for name in cls.__struct_fields__:
            k = _kind(hints[name])
            if k is not None:
                fields.append((name, *k))
        plan = _PLANS[cls] = tuple(fields)
    return plan


def _finite_fast(value: msgspec.Struct) -> bool:
    """True when every float of the struct is finite and every Pose's quaternion is a unit one
    (False: let the exact check say what and where)."""
    isfinite = math.isfinite
    for name, kind, _sub in _plan(type(value)):
        v = getattr(value, name)
        if kind == _FLOATS:
            if not isfinite(sum(v)):
                return False
        elif kind == _FLOAT:
            if not isfinite(v):
                return False
        elif kind == _STRUCT:
            if not _finite_fast(v):
                return False
        elif kind == _FLOATSS:
            if not isfinite(sum(map(sum, v))):
                return False
        elif kind == _STRUCTS:
            for item in v:
                if not _finite_fast(item):
                    return False
        else:
            try:
                _check_finite(v, "$")
            except DecodeError:
                return False
    if type(value) is Pose:
        q = value.quat_xyzw
        if abs(math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) - 1.0) > 1e-3:
            return False
    return True
