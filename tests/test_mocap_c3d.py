"""mocap_client on real C3D recordings (c3d.org samples): a pose every frame, gaze along the walk."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from shared_attention.modules.mocap_client import cli
from shared_attention.modules.mocap_client.sources.c3d import C3DError, C3DSource, read_c3d

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "c3d"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"real test data not found at {DATA}")

CASES = [("vicon_zerowire.c3d", "LFHD,RFHD,LBHD,RBHD", 306, 100.0), ("mac_walk1.c3d", "THEA,FHEA,RHEA", 151, 60.0)]


@pytest.mark.parametrize("name,markers,n_frames,rate", CASES)
@pytest.mark.parametrize("unlabelled", [False, True])
def test_c3d_pose_every_frame_gaze_along_walk(tmp_path, name, markers, n_frames, rate, unlabelled):
    out = tmp_path / "poses.json"
    argv = ["c3d", str(DATA / name), "--markers", markers, "--json", str(out)]
    assert cli.main(argv + (["--unlabelled"] if unlabelled else [])) == 0
    d = json.loads(out.read_text())
    frames = d["frames"]
    assert len(frames) == n_frames and d["rate_hz"] == rate and d["units"] == "mm"
    for e in frames:
        assert {"frame", "stamp_ns", "position", "quat_xyzw", "stale", "rms_mm", "markers_used"} <= set(e)
        assert e["position"] is not None and not e["stale"]
        assert e["markers_used"] == len(markers.split(","))
        assert 0.0 <= e["rms_mm"] < 5.0  # residuals in mm, of a real head cluster
        assert abs(np.linalg.norm(e["quat_xyzw"]) - 1) < 1e-6
    pos = np.array([e["position"] for e in frames])
    assert 1.3 < pos[:, 2].mean() < 1.9  # a standing head, in metres, Z up
    walk = pos[-1, :2] - pos[0, :2]
    assert np.linalg.norm(walk) > 2.5
    walk /= np.linalg.norm(walk)
    gaze = np.array([e["gaze_dir"] for e in frames])[:, :2]
    gaze /= np.linalg.norm(gaze, axis=1, keepdims=True)
    ang = np.degrees(np.arccos(np.clip(gaze @ walk, -1, 1)))
    assert np.median(ang) < 10.0 and ang.max() < 25.0  # the head turns by up to ~14 deg


def test_c3d_units_and_axes():
    rec = read_c3d(DATA / "mac_walk1.c3d")
    yup = read_c3d(DATA / "mac_walk1.c3d", up_axis="y")
    p, q = rec.select(["THEA"])[0, 0], yup.select(["THEA"])[0, 0]
    assert rec.up_axis == "z" and abs(p[2] - 1.7727) < 1e-3  # mm -> m
    np.testing.assert_allclose(q, [p[0], -p[2], p[1]], atol=1e-9)  # Y-up file mapped to Z up
    with pytest.raises(C3DError, match="no marker 'NOPE'"):
        rec.select(["NOPE"])
    with pytest.raises(C3DError, match="no such file"):
        read_c3d(DATA / "absent.c3d")


def test_c3d_source_fast_replay():
    src = C3DSource(DATA / "vicon_zerowire.c3d", ["LFHD", "RFHD", "LBHD", "RBHD"], realtime=False)
    frames = list(src.frames())
    assert len(frames) == 306 and frames[1].stamp_ns - frames[0].stamp_ns == 10_000_000
    assert frames[0].positions_m.shape == (4, 3) and frames[0].labels == ["LFHD", "RFHD", "LBHD", "RBHD"]


def test_c3d_real_time_replay_stamps_with_the_components_clock():
    """On several hosts the component's clock is corrected to the router host's: the replay's stamps
    must come from it, not from the system clock."""
    ticks = iter(range(10**12, 10**12 + 10**9, 1000))
    src = C3DSource(DATA / "vicon_zerowire.c3d", ["LFHD", "RFHD"], realtime=True, now_ns=lambda: next(ticks))
    frames = src.frames()
    assert [next(frames).stamp_ns for _ in range(3)] == [10**12, 10**12 + 1000, 10**12 + 2000]


def test_cli_errors_are_clear(capsys):
    assert cli.main(["c3d", str(DATA / "mac_walk1.c3d"), "--markers", "THEA,XX,RHEA"]) == 2
    assert "no marker 'XX'" in capsys.readouterr().err
