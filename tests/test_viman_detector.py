"""The process's one AprilTag detector factory (modules/viman/detect.py): long-lived detectors per
(family, slot), options set in place, and a destructor that frees memory in the right order."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shared_attention.modules.viman.detect import (
    MIN_CLUSTER_PIXELS,
    DetectorOptions,
    SafeDetector,
    TagDetector,
    min_cluster_px,
    quad_params,
    shared_detector,
    to_gray,
)
from shared_attention.modules.viman.sources import read_image
from shared_attention.sim.tag_texture import tag_bitmap

ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT.parent / "shared" / "data" / "apriltag"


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
from shared_attention.modules.viman.detect import SafeDetector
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


class _MallInfo2(ctypes.Structure):
    _fields_ = [
        (n, ctypes.c_size_t)
        for n in "arena ordblks smblks hblks hblkhd usmblks fsmblks uordblks fordblks keepcost".split()
    ]


def _heap_in_use() -> int:
    """Bytes glibc's malloc has handed out and not got back, all arenas (``mallinfo2``)."""
    f = ctypes.CDLL(None).mallinfo2
    f.restype = _MallInfo2
    info = f()
    return int(info.uordblks + info.hblkhd)


@pytest.fixture(scope="module")
def noisy_views() -> list[np.ndarray]:
    """The robot's noisy view of face_to_face: blurred by the detector (sigma 0.8, viman's default),
    its noise leaves many tiny round blobs, the leak's food."""
    from shared_attention.sim.camera_render import StereoRenderer
    from shared_attention.sim.world import load_scenario

    sc = load_scenario("face_to_face")
    r = StereoRenderer(sc.knowledge, noise_sigma=2.0, blur_px=0.6, seed=3)
    return [to_gray(r.render_stereo(sc.world.T_world_objects, pan, sc.world.tilt_rad)[0]) for pan in (-0.05, 0.0, 0.05)]


def _kept_bytes_per_image(det, images: list[np.ndarray], n: int = 300) -> float:
    for g in images * 3:  # warm up
        det.detect(g)
    before = _heap_in_use()
    for i in range(n):
        det.detect(images[i % len(images)])
    return (_heap_in_use() - before) / n


@pytest.mark.skipif(not hasattr(ctypes.CDLL(None), "mallinfo2"), reason="needs glibc 2.33 or later")
def test_the_detector_keeps_no_heap_where_the_library_leaks(noisy_views) -> None:
    ours = shared_detector("tag36h11", "test_viman_detector/leak", sigma=0.8)
    assert quad_params(ours).min_cluster_pixels == MIN_CLUSTER_PIXELS
    assert [min_cluster_px(d) for d in (1.0, 1.5, 2.0, 3.0, 4.0, 8.0)] == [64, 64, 64, 42, 32, 16]
    assert len(ours.detect(noisy_views[0])) >= 3
    assert _kept_bytes_per_image(ours, noisy_views) < 20
    upstream = shared_detector("tag36h11", "test_viman_detector/leak-upstream", sigma=0.8)
    quad_params(upstream).min_cluster_pixels = 5  # the library's default
    kept = _kept_bytes_per_image(upstream, noisy_views)
    assert kept > 100, f"the library no longer leaks ({kept:.0f} B an image): MIN_CLUSTER_PIXELS may go back to 5"


@pytest.mark.skipif(not PHOTOS.is_dir(), reason=f"real test data absent ({PHOTOS})")
@pytest.mark.parametrize("decimate", [1.0, 2.0, 3.0, 4.0])
def test_dropping_the_small_clusters_loses_no_tag_on_real_photos(decimate) -> None:
    """Every real photo of the shared data folder's apriltag set: the same tags and corners as the library's
    default of 5 points, at viman's blur and up to a decimation of 4."""
    ours = shared_detector("tag36h11", f"test_viman_detector/photos-{decimate}", decimate=decimate, sigma=0.8)
    default = shared_detector("tag36h11", f"test_viman_detector/default-{decimate}", decimate=decimate, sigma=0.8)
    quad_params(default).min_cluster_pixels = 5
    tags = 0
    for path in sorted(PHOTOS.rglob("*.*g")):
        grey = to_gray(read_image(path))
        a, b = ours.detect(grey), default.detect(grey)
        assert [d.tag_id for d in a] == [d.tag_id for d in b], path.name
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(x.corners, y.corners, atol=1e-9, err_msg=path.name)
        tags += len(a)
    assert tags >= 15
