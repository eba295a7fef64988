"""``--web``: the browser viewer is served on loopback and accepts a session's gRPC stream."""

from __future__ import annotations

import urllib.request

import pytest
import rerun as rr
from shared_attention.runtime.viewer import start_viewer


@pytest.mark.system
def test_web_viewer_serves_and_accepts_a_stream():
    v = start_viewer("web")
    try:
        assert v.url.startswith("rerun+http://127.0.0.1:") and v.web_url.startswith("http://127.0.0.1:")
        stream = rr.RecordingStream("shared_attention", recording_id="viewer-test")
        stream.set_sinks(rr.GrpcSink(v.url))
        stream.log("world/x", rr.Points3D([[0.0, 0.0, 1.0]]))
        stream.flush(timeout_sec=5.0)
        with urllib.request.urlopen(f"http://127.0.0.1:{v.web_port}/", timeout=5) as page:
            assert page.status == 200 and b"<html" in page.read(4096).lower()
        stream.disconnect()
    finally:
        v.stop()
    assert v.proc.returncode is not None  # reaped


def test_unknown_viewer_kind_is_refused():
    with pytest.raises(ValueError, match="viewer must be one of"):
        start_viewer("vr")
