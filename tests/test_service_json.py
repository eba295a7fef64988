"""runtime/services.py's JSON: what Python's json would write, faster; NaN kept for validation."""

from __future__ import annotations

import json
import math

import msgspec
import numpy as np
import pytest
from shared_attention.interfaces.messages import JointState
from shared_attention.runtime.services import ServiceError, decode_json, encode_json, ok_reply, parse_args


def test_values_round_trip_as_json_writes_them() -> None:
    args = {"point": [0.5, -1.0, 2.25], "name": "cup é", "n": 3, "flag": True, "blob": "x" * 100_000}
    data = encode_json(args)
    assert json.loads(data) == args and decode_json(data) == args


def test_numpy_values_and_messages_become_their_values() -> None:
    js = JointState(stamp_ns=5, names=["pan"], position_rad=[0.1], velocity_rad_s=[0.0])
    out = json.loads(ok_reply({"a": np.arange(3), "b": np.float32(0.5), "m": js}))["result"]
    assert out == {"a": [0, 1, 2], "b": 0.5, "m": msgspec.to_builtins(js)}


def test_nan_and_none_are_written_as_json_writes_them() -> None:
    data = encode_json({"point": [math.nan, 0, 0], "tolerance_deg": None})
    assert data == json.dumps({"point": [math.nan, 0, 0], "tolerance_deg": None}).encode()
    back = parse_args(data)  # reaches validation, which refuses the NaN by name
    assert math.isnan(back["point"][0]) and back["tolerance_deg"] is None


@pytest.mark.parametrize("payload", [b"{", b"\xff\xfe", b"[1, 2"])
def test_what_is_not_json_is_refused_with_the_reason(payload: bytes) -> None:
    with pytest.raises(ServiceError, match="arguments are not JSON"):
        parse_args(payload)


def test_arguments_must_be_an_object() -> None:
    with pytest.raises(ServiceError, match="must be a JSON object, got list"):
        parse_args(b"[1, 2]")
