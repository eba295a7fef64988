"""C3D files as labs record them: the up axis from the data when POINT:Y_SCREEN is missing or wrong,
truncated files, 3-marker sets whose front cannot be guessed, and a bad file in the component
(one line, exit 2, no restart). Built from the real recordings of the shared data folder (c3d/)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shared_attention.modules.mocap_client import cli
from shared_attention.modules.mocap_client.sources.c3d import read_c3d

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "c3d"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"real test data not found at {DATA}")
VICON = ["LFHD", "RFHD", "LBHD", "RBHD"]
MAC = ["THEA", "FHEA", "RHEA"]


def _y_up_without_screen(out: Path) -> Path:
    """vicon_zerowire (Z up) rotated into Y up (X, Y = our Z, Z = -our Y), X/Y_SCREEN removed."""
    import ezc3d

    c = ezc3d.c3d(str(DATA / "vicon_zerowire.c3d"))
    p = c["data"]["points"]
    y, z = p[1].copy(), p[2].copy()
    p[1], p[2] = z, -y
    c["data"]["points"] = p
    del c["parameters"]["POINT"]["X_SCREEN"]
    del c["parameters"]["POINT"]["Y_SCREEN"]
    c.write(str(out))
    assert "Y_SCREEN" not in ezc3d.c3d(str(out))["parameters"]["POINT"]
    return out


def _z_up_labelled_y(out: Path) -> Path:
    """mac_walk1 (Z-up data) with POINT:Y_SCREEN relabelled +Y."""
    import ezc3d

    c = ezc3d.c3d(str(DATA / "mac_walk1.c3d"))
    c["parameters"]["POINT"]["Y_SCREEN"]["value"] = ["+Y"]
    c.write(str(out))
    return out


def _heads(tmp_path: Path, path: Path, markers: list[str], *extra: str) -> tuple[int, np.ndarray, str]:
    out = tmp_path / "poses.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "shared_attention.modules.mocap_client.cli",
            "c3d",
            str(path),
            "--markers",
            ",".join(markers),
            "--json",
            str(out),
            *extra,
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    if r.returncode != 0:
        return r.returncode, np.zeros((0, 3)), r.stderr
    pos = np.array([e["position"] for e in json.loads(out.read_text())["frames"] if e["position"]])
    return 0, pos, r.stderr


@pytest.mark.system
@pytest.mark.parametrize("kind", ["vicon", "mac", "y_up_no_screen", "z_up_labelled_y"])
def test_head_between_1_2_and_2_m_with_no_flag(tmp_path, kind):
    path, markers = {
        "vicon": (DATA / "vicon_zerowire.c3d", VICON),
        "mac": (DATA / "mac_walk1.c3d", MAC),
        "y_up_no_screen": (_y_up_without_screen(tmp_path / "yup.c3d") if kind == "y_up_no_screen" else None, VICON),
        "z_up_labelled_y": (_z_up_labelled_y(tmp_path / "zlab.c3d") if kind == "z_up_labelled_y" else None, MAC),
    }[kind]
    code, pos, err = _heads(tmp_path, path, markers)
    assert code == 0, err
    z = pos[:, 2]
    assert 1.2 < z.min() and z.max() < 2.0, f"head {z.min():.3f}..{z.max():.3f} m above the floor"
    if kind == "y_up_no_screen":
        assert "up axis y taken from the data (no POINT:Y_SCREEN)" in err
    elif kind == "z_up_labelled_y":
        assert "up axis z taken from the data, not POINT:Y_SCREEN +Y" in err
    else:
        assert "up axis" not in err  # the file's own Y_SCREEN agrees with its data: no warning
    assert "outside [0.3, 2.5] m" not in err


@pytest.mark.system
def test_up_overrides_the_data(tmp_path):
    path = _y_up_without_screen(tmp_path / "yup.c3d")
    code, pos, err = _heads(tmp_path, path, VICON, "--up", "z")
    assert code == 0 and "taken from the data" not in err
    assert np.median(pos[:, 2]) < 0.3 and "outside [0.3, 2.5] m" in err  # wrong, as asked, and warned


def test_head_markers_alone_stand_above_1_m(tmp_path):
    """With no other markers the axis must put the head above 1 m."""
    rec = read_c3d(_y_up_without_screen(tmp_path / "yup.c3d"))
    assert rec.up_axis == "z"  # no head named: nothing to judge the data by
    from shared_attention.modules.mocap_client.sources.c3d import infer_up_axis

    raw = rec.select(VICON)  # taken as Z up: raw file coordinates
    best, scores, others = infer_up_axis(raw, [0, 1, 2, 3])
    assert not others and best == "y" and scores["y"] > 1.2


@pytest.mark.system
def test_truncated_copy_fails_and_says_how_many_frames(tmp_path):
    data = (DATA / "vicon_zerowire.c3d").read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[: len(data) // 3])
    code, _, err = _heads(tmp_path, cut, VICON)
    assert code != 0
    assert "truncated: 99 of 306 frames read" in err
    code, pos, err = _heads(tmp_path, cut, VICON, "--allow-truncated")
    assert code == 0 and len(pos) == 99 and "truncated: 99 of 306 frames read" in err


def test_three_marker_set_asks_for_front_and_back(tmp_path, capsys):
    import ezc3d

    c = ezc3d.c3d(str(DATA / "mac_walk1.c3d"))
    labels = list(c["parameters"]["POINT"]["LABELS"]["value"])
    names = {"THEA": "H1", "FHEA": "H2", "RHEA": "H3"}  # a skin set with names nobody knows
    c["parameters"]["POINT"]["LABELS"]["value"] = [names.get(s.strip(), s) for s in labels]
    path = tmp_path / "skin.c3d"
    c.write(str(path))
    assert cli.main(["c3d", str(path), "--markers", "H1,H2,H3"]) == 2
    assert "give --front and --back" in capsys.readouterr().err
    out = tmp_path / "p.json"
    assert (
        cli.main(["c3d", str(path), "--markers", "H1,H2,H3", "--front", "H2", "--back", "H3", "--json", str(out)]) == 0
    )
    frames = json.loads(out.read_text())["frames"]
    pos = np.array([e["position"] for e in frames])
    walk = (pos[-1, :2] - pos[0, :2]) / np.linalg.norm(pos[-1, :2] - pos[0, :2])
    gaze = np.array([e["gaze_dir"] for e in frames])[:, :2]
    gaze /= np.linalg.norm(gaze, axis=1, keepdims=True)
    assert np.median(np.degrees(np.arccos(np.clip(gaze @ walk, -1, 1)))) < 10.0


@pytest.mark.system
def test_bad_c3d_in_the_component_is_one_line_exit_2_and_no_restart(tmp_path):
    from shared_attention.runtime.launcher import Launch

    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"not a c3d file" * 10)
    launch = Launch(
        ["mocap_client"],
        tmp_path / "run",
        record_rrd=False,
        quiet=True,
        extra_args={"mocap_client": ["--source", "c3d", "--c3d", str(bad), "--c3d-markers", "LFHD,RFHD,LBHD,RBHD"]},
    )
    try:
        with pytest.raises(RuntimeError, match="configuration error") as e:
            launch.start(timeout_s=60)
        assert f"{bad}: not a readable C3D file" in str(e.value)
    finally:
        launch.stop()
    events = [json.loads(x) for x in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    assert not [x for x in events if x["event"] == "restart"], "a configuration error was restarted"
    assert [x for x in events if x["event"] == "config_error"]
    log = (tmp_path / "run" / "logs" / "mocap_client.log").read_text()
    assert "Traceback" not in log
