"""The scoring record: what a run's score was computed from, kept in its run directory as data.

``save_record`` writes the evaluation's ``Recorder`` (evaluation/monitor.py: every sample's receive
time and message) as one MessagePack map, gzip-compressed, under ``RECORD_FILE``; ``load_record``
reads it back for ``python -m shared_attention.evaluation.rescore``, which scores it again with
today's rules. The file names its schema and version, and every message keeps its own tagged
schema (``"GroundTruth@3"``), so a file from elsewhere is decoded as data and type-checked, never
run: a foreign, corrupt or other-version file raises ``ValueError`` naming the file.
"""

from __future__ import annotations

import gzip
import zlib
from pathlib import Path

import msgspec
from shared_attention.evaluation.monitor import Recorder, Sample
from shared_attention.interfaces.messages import (
    Attention,
    AttentionEvent,
    BehaviourState,
    GroundTruth,
    HeadPose,
    HeadTarget,
    InteractionEvent,
    JointCommand,
    JointState,
)

#: the record's file in a run directory
RECORD_FILE = "scoring_record.msgpack.gz"
RECORD_SCHEMA = "shared-attention/scoring-record"
#: bumped whenever a stream is added, removed or retyped; an older or newer file is refused
RECORD_VERSION = 1
#: decompressed bytes read at most (a 15 s face_to_face run: 1.8 MB, 0.5 MB compressed)
MAX_RECORD_BYTES = 1 << 30


class _Header(msgspec.Struct):
    """The two fields read first: is this a scoring record, and of which version."""

    schema: str
    version: int


class ScoringRecord(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Each of ``Recorder``'s streams as (receive time ns, message) pairs, in receive order."""

    schema: str = RECORD_SCHEMA
    version: int = RECORD_VERSION
    truth: list[tuple[int, GroundTruth]] = []
    attention: list[tuple[int, Attention]] = []
    events: list[tuple[int, AttentionEvent]] = []
    interactions: list[tuple[int, InteractionEvent]] = []
    head_targets: list[tuple[int, HeadTarget]] = []
    head_poses: list[tuple[int, HeadPose]] = []
    joints: list[tuple[int, JointState]] = []
    joint_commands: list[tuple[int, JointCommand]] = []
    behaviour: list[tuple[int, BehaviourState]] = []


STREAMS = tuple(Recorder.__dataclass_fields__)


def encode_record(rec: Recorder) -> bytes:
    """``rec`` as the record's compressed bytes."""
    record = ScoringRecord(**{name: [(s.recv_ns, s.msg) for s in getattr(rec, name)] for name in STREAMS})
    return gzip.compress(msgspec.msgpack.encode(record), compresslevel=3)


def decode_record(data: bytes, where: str = "scoring record") -> Recorder:
    """The ``Recorder`` in ``data`` (``encode_record``'s bytes); ``ValueError`` naming ``where`` for
    anything else: not gzip, not MessagePack, another schema or version, a stream of the wrong type."""
    try:
        raw = _decompress(data)
        head = msgspec.msgpack.decode(raw, type=_Header)
    except (OSError, EOFError, zlib.error, msgspec.DecodeError) as e:
        raise ValueError(f"{where}: not a scoring record ({e})") from None
    if head.schema != RECORD_SCHEMA:
        raise ValueError(f"{where}: not a scoring record (schema {head.schema!r}, expected {RECORD_SCHEMA!r})")
    if head.version != RECORD_VERSION:
        raise ValueError(f"{where}: scoring record version {head.version}, this version reads {RECORD_VERSION}")
    try:
        record = msgspec.msgpack.decode(raw, type=ScoringRecord)
    except msgspec.DecodeError as e:
        raise ValueError(f"{where}: not a valid scoring record ({e})") from None
    return Recorder(**{name: [Sample(t, m) for t, m in getattr(record, name)] for name in STREAMS})


def _decompress(data: bytes) -> bytes:
    """gzip's content, refused beyond ``MAX_RECORD_BYTES`` (a small file cannot fill the memory)."""
    d = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
    out = d.decompress(data, MAX_RECORD_BYTES)
    if d.unconsumed_tail:
        raise OSError(f"more than {MAX_RECORD_BYTES} bytes decompressed")
    if not d.eof:
        raise EOFError("compressed data ends early")
    return out


def save_record(rec: Recorder, run_dir: Path) -> Path:
    """Keep what the score was computed from in ``run_dir`` (a change of scoring is then measured
    on the same runs); returns the file."""
    path = Path(run_dir) / RECORD_FILE
    path.write_bytes(encode_record(rec))
    return path


def load_record(run_dir: Path) -> Recorder:
    """The record that ``save_record`` kept in ``run_dir``; ``FileNotFoundError`` without one,
    ``ValueError`` for a file that is not one."""
    path = Path(run_dir) / RECORD_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no scoring record (a run not made by eval or launch)")
    return decode_record(path.read_bytes(), str(path))
