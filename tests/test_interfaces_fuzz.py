"""Fuzzing the decoders of interfaces/codec.py with hypothesis, for every message type.

Strategies are derived from each type's msgspec schema (so a new message type is fuzzed without
touching this file), with the codec's semantic rules (unit quaternions, equal lengths, image byte
counts, unit gaze) applied on top. Checks: arbitrary bytes and arbitrary MessagePack never raise
anything but ``DecodeError``; valid messages round-trip; each kind of mutation gives its
``DecodeError.kind``.
"""

from __future__ import annotations

import math

import msgspec
import msgspec.inspect as mi
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shared_attention.interfaces.codec import MAX_PAYLOAD_BYTES, SCHEMAS, DecodeError, decode, encode, schema_of
from shared_attention.interfaces.messages import (
    ALL_MESSAGES,
    CameraInfo,
    HeadPose,
    Image,
    JointCommand,
    JointState,
    MarkerFrame,
    Pose,
    StereoImages,
)

KINDS = {"too_large", "not_msgpack", "unknown_schema", "wrong_schema", "wrong_version", "invalid", "not_finite"}
FAST = settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
TYPES = st.sampled_from(ALL_MESSAGES)
IDENTITY = Pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))

# --- strategies from the schema -----------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
int64 = st.integers(-(2**63), 2**63 - 1)
text = st.text(max_size=12)


@st.composite
def unit_quat(draw) -> tuple[float, float, float, float]:
    q = draw(st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4))
    n = math.sqrt(sum(x * x for x in q))
    assume(n > 0.1)
    return tuple(x / n for x in q)


@st.composite
def unit_vec3(draw) -> tuple[float, float, float]:
    v = draw(st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3))
    n = math.sqrt(sum(x * x for x in v))
    assume(n > 0.1)
    return tuple(x / n for x in v)


@st.composite
def image(draw) -> Image:
    enc = draw(st.sampled_from(["mono8", "rgb8", "bgr8"]))
    w, h = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    ch = 1 if enc == "mono8" else 3
    data = draw(st.binary(min_size=w * h * ch, max_size=w * h * ch))
    return Image(camera=draw(text), width=w, height=h, encoding=enc, data=data)


OVERRIDES: dict[type, st.SearchStrategy] = {
    Pose: st.builds(Pose, st.tuples(finite, finite, finite), unit_quat()),
    Image: image(),
}


def strategy_for(t: mi.Type, min_list: int = 0) -> st.SearchStrategy:
    """A strategy of valid values for one msgspec type (lists of 0 to 3, or ``min_list`` to 3)."""
    if isinstance(t, mi.StructType):
        if t.cls in OVERRIDES:
            return OVERRIDES[t.cls]
        fields = {f.name: strategy_for(f.type, min_list) for f in t.fields}
        return st.builds(t.cls, **fields).map(_make_consistent)
    if isinstance(t, mi.IntType):  # within the declared bounds (interfaces/messages.py)
        lo = -(2**63) if t.ge is None else t.ge
        hi = 2**63 - 1 if t.le is None else t.le
        return st.integers(lo, hi)
    if isinstance(t, mi.FloatType):
        return finite
    if isinstance(t, mi.StrType):
        return text
    if isinstance(t, mi.BoolType):
        return st.booleans()
    if isinstance(t, mi.BytesType):
        return st.binary(max_size=16)
    if isinstance(t, mi.ListType):
        return st.lists(strategy_for(t.item_type, min_list), min_size=min_list, max_size=3)
    if isinstance(t, mi.TupleType):
        return st.tuples(*[strategy_for(i, min_list) for i in t.item_types])
    if isinstance(t, mi.DictType):
        keys, values = strategy_for(t.key_type, min_list), strategy_for(t.value_type, min_list)
        return st.dictionaries(keys, values, max_size=3)
    if isinstance(t, mi.UnionType):  # an optional field (X | None)
        return st.one_of(*[st.none() if isinstance(u, mi.NoneType) else strategy_for(u, min_list) for u in t.types])
    if isinstance(t, mi.NoneType):
        return st.none()
    raise TypeError(f"no strategy for {t!r}: extend tests/test_interfaces_fuzz.py")


def _make_consistent(msg):
    """Apply the codec's cross-field rules so that the generated message is valid."""
    if isinstance(msg, JointState | JointCommand):
        n = min(len(msg.names), len(msg.position_rad), len(msg.velocity_rad_s))
        msg.names, msg.position_rad = msg.names[:n], msg.position_rad[:n]
        msg.velocity_rad_s = msg.velocity_rad_s[:n]
    elif isinstance(msg, MarkerFrame):
        msg.labels = [f"m{i}" for i in range(len(msg.positions_m))] if msg.labels else []
    elif isinstance(msg, StereoImages):  # each image the size of its calibration
        for img, info in ((msg.left, msg.left_info), (msg.right, msg.right_info)):
            info.width, info.height = img.width, img.height
    elif isinstance(msg, HeadPose):
        v = msg.gaze_dir
        n = math.sqrt(sum(x * x for x in v))
        msg.gaze_dir = tuple(x / n for x in v) if n > 1e-3 and math.isfinite(n) else (1.0, 0.0, 0.0)
    return msg


_STRATEGIES = {t: strategy_for(mi.type_info(t)) for t in ALL_MESSAGES}
_STRATEGIES_NONEMPTY = {t: strategy_for(mi.type_info(t), min_list=1) for t in ALL_MESSAGES}


def messages(nonempty: bool = False, types: st.SearchStrategy = TYPES) -> st.SearchStrategy:
    table = _STRATEGIES_NONEMPTY if nonempty else _STRATEGIES
    return types.flatmap(lambda t: table[t])


def _holds_pose(t: mi.Type, seen: frozenset = frozenset()) -> bool:
    """Whether a value of schema ``t`` may carry a ``Pose`` somewhere."""
    if isinstance(t, mi.StructType):
        if t.cls is Pose:
            return True
        if t.cls in seen:
            return False
        return any(_holds_pose(f.type, seen | {t.cls}) for f in t.fields)
    inner = [getattr(t, "item_type", None), getattr(t, "key_type", None), getattr(t, "value_type", None)]
    inner += list(getattr(t, "types", ()) or ())
    return any(x is not None and _holds_pose(x, seen) for x in inner)


#: the message types with a quaternion or a gaze to break
WITH_UNITS = st.sampled_from([m for m in ALL_MESSAGES if m is HeadPose or _holds_pose(mi.type_info(m))])


# --- builtins trees and typed paths ---------------------------------------------------------------


def to_tree(msg) -> dict:
    """The message as plain dicts and lists (bytes kept), ready to mutate and re-encode."""
    return _lists(msgspec.to_builtins(msg, builtin_types=(bytes,)))


def _lists(tree):
    if isinstance(tree, list | tuple):
        return [_lists(v) for v in tree]
    if isinstance(tree, dict):
        return {k: _lists(v) for k, v in tree.items()}
    return tree


def typed_leaves(tree, t: mi.Type, path: tuple = ()):
    """Every (path, type) in ``tree``: the path indexes the builtins tree."""
    yield path, t
    if isinstance(t, mi.StructType):
        for i, f in enumerate(t.fields):
            key = i if t.array_like else f.encode_name
            if (t.array_like and i < len(tree)) or (not t.array_like and key in tree):
                yield from typed_leaves(tree[key], f.type, (*path, key))
    elif isinstance(t, mi.ListType):
        for i, v in enumerate(tree):
            yield from typed_leaves(v, t.item_type, (*path, i))
    elif isinstance(t, mi.TupleType):
        for i, (v, it) in enumerate(zip(tree, t.item_types, strict=True)):
            yield from typed_leaves(v, it, (*path, i))
    elif isinstance(t, mi.DictType):
        for k, v in tree.items():
            yield from typed_leaves(v, t.value_type, (*path, k))


def set_at(tree, path: tuple, value) -> None:
    for k in path[:-1]:
        tree = tree[k]
    tree[path[-1]] = value


def get_at(tree, path: tuple):
    for k in path:
        tree = tree[k]
    return tree


def kind_of(data: bytes, t: type) -> str | None:
    """The DecodeError kind, or None when it decodes; anything else escaping fails the test."""
    try:
        decode(data, t)
    except DecodeError as e:
        assert e.kind in KINDS, e.kind
        assert str(e).startswith(e.kind)
        return e.kind
    return None


# --- robustness -------------------------------------------------------------------------------------


@FAST
@given(data=st.binary(max_size=512), t=TYPES)
def test_random_bytes_only_raise_decode_error(data: bytes, t: type) -> None:
    kind_of(data, t)
    kind_of(bytearray(data), t)
    kind_of(memoryview(data), t)


msgpack_values = st.recursive(
    st.none() | st.booleans() | int64 | st.floats() | text | st.binary(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(text, inner, max_size=4),
    max_leaves=20,
)


@FAST
@given(t=TYPES, tag=st.sampled_from([*SCHEMAS, "", "x@1"]), body=st.dictionaries(text, msgpack_values, max_size=6))
def test_random_msgpack_with_a_schema_tag_only_raises_decode_error(t: type, tag: str, body: dict) -> None:
    body["schema"] = tag
    kind = kind_of(msgspec.msgpack.encode(body), t)
    if tag != schema_of(t):
        assert kind in {"wrong_schema", "wrong_version", "unknown_schema", "invalid"}


@FAST
@given(msg=messages(), data=st.data())
def test_byte_flips_of_valid_messages_only_raise_decode_error(msg, data) -> None:
    raw = bytearray(encode(msg))
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(raw)))
    kind_of(bytes(raw[:cut]), type(msg))


def test_deep_nesting_in_an_unknown_field_is_a_decode_error() -> None:
    # found by this file: msgspec skips unknown fields recursively and raised RecursionError
    head = msgspec.msgpack.encode({"schema": "JointState@1", "names": [], "position_rad": [], "velocity_rad_s": []})
    deep = b"\x85" + head[1:] + b"\xa1x" + b"\x91" * 200_000 + b"\xc0"
    assert kind_of(deep, JointState) == "invalid"
    assert kind_of(b"\x81\xa1x" + b"\x91" * 200_000 + b"\xc0", JointState) == "invalid"


# --- valid messages ------------------------------------------------------------------------------


@FAST
@given(msg=messages())
def test_valid_messages_round_trip(msg) -> None:
    data = encode(msg)
    back = decode(data, type(msg))
    assert back == msg
    assert encode(back) == data


@FAST
@given(msg=messages(), other=TYPES)
def test_a_message_decoded_as_another_type_is_wrong_schema(msg, other: type) -> None:
    assume(other is not type(msg))
    assert kind_of(encode(msg), other) == "wrong_schema"


# --- mutations --------------------------------------------------------------------------------------


@FAST
@given(msg=messages(), version=st.integers(1, 99), junk=st.text(min_size=1, max_size=8))
def test_schema_tag_mutations(msg, version: int, junk: str) -> None:
    t = type(msg)
    name = schema_of(t).partition("@")[0]
    assume(f"{name}@{version}" != schema_of(t))  # any version but the current one
    tree = to_tree(msg)
    tree["schema"] = f"{name}@{version}"
    assert kind_of(msgspec.msgpack.encode(tree), t) == "wrong_version"
    assume(f"{junk}@1" not in SCHEMAS and junk != name)
    tree["schema"] = f"{junk}@1"
    assert kind_of(msgspec.msgpack.encode(tree), t) == "unknown_schema"
    del tree["schema"]
    assert kind_of(msgspec.msgpack.encode(tree), t) == "unknown_schema"


@FAST
@given(msg=messages(nonempty=True), data=st.data(), bad=st.sampled_from([math.nan, math.inf, -math.inf]))
def test_nan_or_inf_anywhere_is_not_finite(msg, data, bad: float) -> None:
    tree = to_tree(msg)
    floats = [p for p, t in typed_leaves(tree, mi.type_info(type(msg))) if isinstance(t, mi.FloatType)]
    assume(floats)
    path = data.draw(st.sampled_from(floats))
    set_at(tree, path, bad)
    with pytest.raises(DecodeError) as e:
        decode(msgspec.msgpack.encode(tree), type(msg))
    assert e.value.kind == "not_finite"
    assert "$" in e.value.detail and str(bad).lstrip("-") in e.value.detail


@FAST
@given(msg=messages(nonempty=True), data=st.data(), longer=st.booleans())
def test_wrong_tuple_lengths_are_invalid(msg, data, longer: bool) -> None:
    tree = to_tree(msg)
    tuples = [
        p
        for p, t in typed_leaves(tree, mi.type_info(type(msg)))
        if isinstance(t, mi.TupleType) or (isinstance(t, mi.StructType) and t.array_like)
    ]
    assume(tuples)
    path = data.draw(st.sampled_from(tuples))
    value = list(get_at(tree, path))
    set_at(tree, path, [*value, 0.5] if longer else value[:-1])
    assert kind_of(msgspec.msgpack.encode(tree), type(msg)) == "invalid"


@FAST
@given(msg=messages(), data=st.data())
def test_wrong_field_types_are_invalid(msg, data) -> None:
    tree = to_tree(msg)
    scalars = [
        p
        for p, t in typed_leaves(tree, mi.type_info(type(msg)))
        if p and isinstance(t, mi.IntType | mi.StrType | mi.BoolType | mi.BytesType | mi.ListType)
    ]
    assume(scalars)
    path = data.draw(st.sampled_from(scalars))
    set_at(tree, path, {"not": "this"})
    assert kind_of(msgspec.msgpack.encode(tree), type(msg)) == "invalid"


@FAST
@given(left=image(), right=image(), side=st.sampled_from(["left", "right"]), delta=st.sampled_from([-1, 1]))
def test_image_byte_count_off_by_one_is_invalid(left: Image, right: Image, side: str, delta: int) -> None:
    def info(img: Image) -> CameraInfo:
        return CameraInfo(
            camera="c",
            width=img.width,
            height=img.height,
            K=(1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0),
            T_head_camera=Pose((0, 0, 0), (0, 0, 0, 1)),
        )

    msg = StereoImages(left=left, right=right, left_info=info(left), right_info=info(right))
    assert decode(encode(msg), StereoImages) == msg
    img = getattr(msg, side)
    img.data = img.data + b"\x00" if delta > 0 else img.data[:-1]
    with pytest.raises(DecodeError) as e:
        decode(encode(msg), StereoImages)
    assert e.value.kind == "invalid" and f"$.{side}.data" in e.value.detail


@FAST
@given(msg=messages(nonempty=True, types=WITH_UNITS), data=st.data(), scale=st.floats(0.5, 0.99) | st.floats(1.01, 3.0))
def test_non_unit_quaternions_and_gaze_are_invalid(msg, data, scale: float) -> None:
    tree = to_tree(msg)
    info = mi.type_info(type(msg))
    units = [p + (1,) for p, t in typed_leaves(tree, info) if isinstance(t, mi.StructType) and t.cls is Pose]
    if isinstance(msg, HeadPose):
        units.append(("gaze_dir",))
    assume(units)
    path = data.draw(st.sampled_from(units))
    set_at(tree, path, [x * scale for x in get_at(tree, path)])
    assert kind_of(msgspec.msgpack.encode(tree), type(msg)) == "invalid"


def test_unequal_lengths_are_invalid() -> None:
    for t in (JointState, JointCommand):
        bad = t(names=["pan", "tilt"], position_rad=[0.0], velocity_rad_s=[0.0, 0.0])
        assert kind_of(encode(bad), t) == "invalid"
    frame = MarkerFrame(frame_number=1, positions_m=[(0.0, 0.0, 0.0)] * 2, labels=["a"])
    assert kind_of(encode(frame), MarkerFrame) == "invalid"


def test_bad_image_encoding_and_size_are_invalid() -> None:
    info = CameraInfo(camera="c", width=1, height=1, K=(1.0,) * 9, T_head_camera=IDENTITY)
    ok = Image(camera="l", width=2, height=1, encoding="mono8", data=b"\x00\x01")
    for bad in (
        Image(camera="l", width=2, height=1, encoding="yuv422", data=b"\x00\x01"),
        Image(camera="l", width=0, height=0, encoding="mono8", data=b""),
        Image(camera="l", width=-2, height=-1, encoding="mono8", data=b"\x00\x01"),
    ):
        msg = StereoImages(left=ok, right=bad, left_info=info, right_info=info)
        with pytest.raises(DecodeError) as e:
            decode(encode(msg), StereoImages)
        assert e.value.kind == "invalid" and "$.right" in e.value.detail


def test_huge_payloads_are_too_large_before_decoding() -> None:
    w, h = 4096, (MAX_PAYLOAD_BYTES // (2 * 4096 * 3)) + 1
    big = Image(camera="l", width=w, height=h, encoding="rgb8", data=bytes(w * h * 3))
    info = CameraInfo(camera="c", width=w, height=h, K=(1.0,) * 9, T_head_camera=IDENTITY)
    data = encode(StereoImages(left=big, right=big, left_info=info, right_info=info))
    assert len(data) > MAX_PAYLOAD_BYTES
    assert kind_of(data, StereoImages) == "too_large"
    assert kind_of(b"\x00" * (MAX_PAYLOAD_BYTES + 1), JointState) == "too_large"
    # a bin header that claims far more bytes than there are is not msgpack, and allocates nothing
    assert kind_of(b"\x81\xa6schema\xc6\xff\xff\xff\xff", JointState) in {"not_msgpack", "invalid"}
    # just under the limit still decodes
    h_ok = (MAX_PAYLOAD_BYTES - 4096) // (2 * 4096 * 3)
    ok = Image(camera="l", width=w, height=h_ok, encoding="rgb8", data=bytes(w * h_ok * 3))
    info_ok = CameraInfo(camera="c", width=w, height=h_ok, K=(1.0,) * 9, T_head_camera=IDENTITY)
    data = encode(StereoImages(left=ok, right=ok, left_info=info_ok, right_info=info_ok))
    assert len(data) <= MAX_PAYLOAD_BYTES
    assert decode(data, StereoImages).left.height == h_ok


def test_every_message_type_has_a_strategy() -> None:
    # strategy_for raises on a field type it does not know: a new message type must be covered
    assert set(_STRATEGIES) == set(ALL_MESSAGES) == set(SCHEMAS.values())


# --- per-field bounds --------------------------------------------------------------------------


def _frame(n: int) -> bytes:
    return encode(MarkerFrame(frame_number=1, positions_m=[(0.1, 0.2, 0.3)] * n))


def test_a_marker_cloud_over_the_bound_is_refused_before_it_is_decoded() -> None:
    import time

    from shared_attention.interfaces.messages import MAX_MARKERS

    assert decode(_frame(MAX_MARKERS), MarkerFrame).positions_m[0] == (0.1, 0.2, 0.3)
    big = _frame(1_100_000)  # 29 MB, under the payload cap
    t0 = time.process_time()  # CPU time: the machine's load does not count
    with pytest.raises(DecodeError) as e:
        decode(big, MarkerFrame)
    assert time.process_time() - t0 < 0.1  # the list's length is read first (was 1.9 s to decode)
    assert e.value.kind == "invalid" and "$.positions_m" in e.value.detail


def test_joints_stamps_and_image_sizes_are_bounded() -> None:
    from shared_attention.interfaces.codec import check_stamp
    from shared_attention.interfaces.messages import MAX_JOINTS, STAMP_WINDOW_NS

    many = JointState(names=["j"] * 200_000, position_rad=[0.0] * 200_000, velocity_rad_s=[0.0] * 200_000)
    with pytest.raises(DecodeError, match=r"\$.names"):
        decode(encode(many), JointState)
    ok = JointState(names=["j"] * MAX_JOINTS, position_rad=[0.0] * MAX_JOINTS, velocity_rad_s=[0.0] * MAX_JOINTS)
    assert len(decode(encode(ok), JointState).names) == MAX_JOINTS
    raw = msgspec.msgpack.decode(encode(ok))
    raw["stamp_ns"] = 2**64 - 1
    with pytest.raises(DecodeError, match=r"\$.stamp_ns"):
        decode(msgspec.msgpack.encode(raw), JointState)
    now = 1_765_000_000 * 10**9
    check_stamp(JointState(stamp_ns=now - STAMP_WINDOW_NS + 1, names=[], position_rad=[], velocity_rad_s=[]), now)
    for stamp in (1, now + STAMP_WINDOW_NS + 1):
        with pytest.raises(DecodeError) as e:
            check_stamp(JointState(stamp_ns=stamp, names=[], position_rad=[], velocity_rad_s=[]), now)
        assert e.value.kind == "bad_stamp"
    pose = Pose((0, 0, 0), (0, 0, 0, 1))
    info = CameraInfo(camera="c", width=640, height=480, K=(1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0), T_head_camera=pose)
    img = Image(camera="c", width=4000, height=3000, encoding="mono8", data=bytes(4000 * 3000))
    with pytest.raises(DecodeError, match="calibration"):
        decode(encode(StereoImages(left=img, right=img, left_info=info, right_info=info)), StereoImages)
    huge = Image(camera="c", width=5000, height=1, encoding="mono8", data=bytes(5000))
    with pytest.raises(DecodeError, match=r"\$.left.width"):
        decode(encode(StereoImages(left=huge, right=huge, left_info=info, right_info=info)), StereoImages)
