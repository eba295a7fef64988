"""The process's one AprilTag detector factory (modules/viman/detect.py): long-lived detectors per
(family, slot), options set in place, and a destructor that frees memory in the right order."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from modules.viman.detect import DetectorOptions, SafeDetector, TagDetector, shared_detector
from sim.tag_texture import tag_bitmap

ROOT = Path(__file__).resolve().parents[1]


def test_one_detector_per_family_and_slot_with_options_in_place() -> None:
    a = shared_detector("tag36h11", "test_viman_detector/a", decimate=2.0)
    assert isinstance(a, SafeDetector)
    assert a.tag_detector_ptr.contents.quad_decimate == pytest.approx(2.0)
    b = shared_detector("tag36h11", "test_viman_detector/a", decimate=1.0, sigma=0.8)
    assert b is a  # the same C detector, reconfigured
    assert a.tag_detector_ptr.contents.quad_decimate == pytest.approx(1.0)
    assert a.tag_detector_ptr.contents.quad_sigma == pytest.approx(0.8)
    assert shared_detector("tag36h11", "test_viman_detector/b") is not a
    assert shared_detector("tag25h9", "test_viman_detector/a") is not a
    with pytest.raises(ValueError, match="family 'tag99' is not one of"):
        shared_detector("tag99")


def test_tag_detector_reconfigures_without_a_new_detector_and_detects() -> None:
    bitmap = tag_bitmap("tag36h11", 7, 12)
    img = np.full((bitmap.shape[0] + 80, bitmap.shape[1] + 80), 160, np.uint8)
    img[40 : 40 + bitmap.shape[0], 40 : 40 + bitmap.shape[1]] = bitmap
    d = TagDetector(DetectorOptions(), slot="test_viman_detector/td")
    first = d._det
    assert [t.tag_id for t in d.detect(img)] == [7]
    d.configure(DetectorOptions(decimate=2.0))
    assert d._det is first and [t.tag_id for t in d.detect(img)] == [7]
    d.configure(DetectorOptions(family="tag16h5"))
    assert d._det is not first and d.detect(img) == []


_DROP = """
import gc, sys
sys.path.insert(0, {root!r})
from modules.viman.detect import SafeDetector
for family in ("tag36h11", "tag25h9"):
    d = SafeDetector(families=family)
    del d
    gc.collect()
print("dropped")
"""


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
@pytest.mark.skipif(os.environ.get("SA_VALGRIND") != "1", reason="10 to 50 s under valgrind: run with SA_VALGRIND=1")
@pytest.mark.timeout(120)
def test_dropping_a_detector_touches_no_freed_memory() -> None:
    """pupil-apriltags 1.0.4's own ``__del__`` frees the families first: valgrind reports invalid
    reads in ``quick_decode_uninit`` called from ``apriltag_detector_destroy``. SafeDetector: none.
    Only reports from the destroy path count (detection has valgrind reports of its own)."""
    proc = subprocess.run(
        ["valgrind", "-q", "--num-callers=30", sys.executable, "-c", _DROP.format(root=str(ROOT))],
        capture_output=True,
        text=True,
        timeout=110,
        env={"PYTHONMALLOC": "malloc", "PATH": "/usr/bin:/bin"},
    )
    assert "dropped" in proc.stdout, proc.stderr[-2000:]
    errors = [
        b
        for b in _valgrind_errors(proc.stderr)
        if b[0].startswith("Invalid") and any("_destroy" in line and "libapriltag" in line for line in b)
    ]
    assert not errors, "\n".join("\n".join(b) for b in errors)[:3000]


def _valgrind_errors(stderr: str) -> list[list[str]]:
    """valgrind's error reports, each its lines without the ``==pid==`` prefix (reports are
    separated by an empty prefixed line)."""
    blocks: list[list[str]] = [[]]
    for line in stderr.splitlines():
        if not line.startswith("=="):
            continue
        text = line.split("==", 2)[-1].strip()
        if text:
            blocks[-1].append(text)
        elif blocks[-1]:
            blocks.append([])
    return [b for b in blocks if b]
