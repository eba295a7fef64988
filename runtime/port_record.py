"""A component's published messages into its rerun stream (``launch --record``), for exports.

``ports/<component>/<port>`` gets the encoded payload (the very bytes of interfaces/codec.py) and
its ``stamp_ns`` / ``sent_ns`` as int64 columns, the layout of the simulator's ``inputs/<port>``
(sim/input_record.py). ``shared-attention export`` reads them back (modules/ros2/export.py).
"""

from __future__ import annotations

import pyarrow as pa
import rerun as rr
from shared_attention.interfaces.codec import encode
from shared_attention.runtime.rerun_blueprint import set_time_ns

#: ports never recorded: the 1 Hz genom_state is bookkeeping, not data
SKIPPED = frozenset({"state"})


def port_entity(component: str, port: str) -> str:
    return f"ports/{component}/{port}"


def log_port(stream: rr.RecordingStream, component: str, port: str, msg, data: bytes | None = None) -> None:
    """``msg`` at its stamp; ``data``: its encoding when the caller has it (the port's publish)."""
    set_time_ns(stream, msg.stamp_ns)
    payload = encode(msg) if data is None else data
    stream.log(
        port_entity(component, port),
        rr.AnyValues(payload=pa.array([payload], pa.binary()), stamp_ns=[msg.stamp_ns], sent_ns=[msg.sent_ns]),
    )
