"""One AprilTag 3 detector per family for the sim camera tests, created once and freed safely.

pupil-apriltags 1.0.4's ``Detector.__del__`` frees the tag families before the detector, whose
destruction then reads them again (use after free; the same bug as duckietown/lib-dt-apriltags#33):
dropping a detector corrupts the heap and a later malloc aborts the process. ``SafeDetector``
frees them in the upstream library's order, and ``detector`` keeps one per family per process.
"""

from __future__ import annotations

from functools import cache

from pupil_apriltags import Detector


class SafeDetector(Detector):
    def __del__(self) -> None:
        ptr = getattr(self, "tag_detector_ptr", None)
        if ptr is None:
            return
        self.libc.apriltag_detector_destroy.restype = None
        self.libc.apriltag_detector_destroy(ptr)
        self.tag_detector_ptr = None
        for family, tf in self.tag_families.items():
            destroy = getattr(self.libc, f"{family}_destroy")
            destroy.restype = None
            destroy(tf)
        self.tag_families = {}


@cache
def detector(family: str = "tag36h11", quad_decimate: float = 2.0) -> SafeDetector:
    return SafeDetector(families=family, quad_decimate=quad_decimate)
