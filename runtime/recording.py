"""One rerun recording per session, written by every process.

Each process saves its own ``<run_dir>/rrd/<component>-<pid>.rrd`` with the session's
``recording_id`` (``SA_RECORDING_ID``); the launcher merges them into ``session.rrd`` at the end.
Writing to a local file never waits on a viewer, and a process that dies leaves a readable file
up to its last flush. With ``SA_RERUN_URL`` set (``launch --viewer``), each process streams to
that live viewer as well.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import rerun as rr

from runtime.rerun_blueprint import log_world_conventions

APP_ID = "shared_attention"
#: the gRPC url of a live viewer that every process also streams to (runtime/viewer.py)
VIEWER_ENV = "SA_RERUN_URL"


def open_recording(component: str, run_dir: Path | None) -> rr.RecordingStream:
    recording_id = os.environ.get("SA_RECORDING_ID")
    if run_dir is None or not recording_id:
        return rr.RecordingStream(APP_ID, default_enabled=False)
    stream = rr.RecordingStream(APP_ID, recording_id=recording_id)
    out = Path(run_dir) / "rrd"
    out.mkdir(parents=True, exist_ok=True)
    sinks = [rr.FileSink(str(out / f"{component}-{os.getpid()}.rrd"))]
    if os.environ.get(VIEWER_ENV):  # launch --viewer / --web: a live viewer too
        sinks.append(rr.GrpcSink(os.environ[VIEWER_ENV]))
    stream.set_sinks(*sinks)
    log_world_conventions(stream)
    return stream


def rerun_cli() -> str:
    """The ``rerun`` executable of this environment."""
    here = Path(os.sys.executable).parent / "rerun"
    return str(here) if here.exists() else (shutil.which("rerun") or "rerun")


def merge_session(run_dir: Path, out_name: str = "session.rrd") -> Path | None:
    parts = sorted((Path(run_dir) / "rrd").glob("*.rrd"))
    if not parts:
        return None
    out = Path(run_dir) / out_name
    with open(out, "wb") as f:
        proc = subprocess.run([rerun_cli(), "rrd", "merge", *map(str, parts)], stdout=f,
                              stderr=subprocess.PIPE, timeout=120)
    if proc.returncode != 0:
        raise RuntimeError(f"rerun rrd merge failed: {proc.stderr.decode(errors='replace')[-500:]}")
    return out
