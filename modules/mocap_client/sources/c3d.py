"""C3D recordings (ezc3d): labelled marker trajectories, mapped to metres and Z up, replayed.

Units come from ``POINT:UNITS`` (mm, cm or m); the up axis from ``POINT:Y_SCREEN`` (``+Z`` or ``+Y``)
unless given. Invalid samples (negative residual, zeros, NaN) become NaN.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modules.mocap_client.sources.frame import SourceFrame, axis_rotation

_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "dm": 0.1, "in": 0.0254}


class C3DError(ValueError):
    """A C3D file that cannot be used: says which file and why."""


@dataclass
class C3DRecording:
    path: Path
    labels: list[str]
    points_m: np.ndarray  # (F, M, 3) world, Z up, NaN where invalid
    rate_hz: float
    first_frame: int
    units: str
    up_axis: str

    @property
    def n_frames(self) -> int:
        return self.points_m.shape[0]

    def stamp_ns(self, i: int) -> int:
        return int(round(i * 1e9 / self.rate_hz))

    def select(self, names: list[str]) -> np.ndarray:
        """(F, len(names), 3) trajectories of the named markers; a missing name is an error."""
        idx = []
        for n in names:
            if n not in self.labels:
                raise C3DError(f"{self.path}: no marker {n!r} (labels: {', '.join(self.labels)})")
            idx.append(self.labels.index(n))
        return self.points_m[:, idx, :]


def read_c3d(path: str | Path, up_axis: str | None = None) -> C3DRecording:
    import ezc3d

    path = Path(path)
    if not path.is_file():
        raise C3DError(f"{path}: no such file")
    try:
        c = ezc3d.c3d(str(path))
    except Exception as e:  # ezc3d raises plain RuntimeError/IOError on bad files
        raise C3DError(f"{path}: not a readable C3D file ({e})") from None
    par = c["parameters"]["POINT"]
    labels = [str(s).strip() for s in par["LABELS"]["value"]]
    units = str(par.get("UNITS", {}).get("value", ["mm"])[0]).strip().lower() or "mm"
    if units not in _UNITS:
        raise C3DError(f"{path}: POINT:UNITS {units!r} not one of {sorted(_UNITS)}")
    if up_axis is None:
        ys = str(par.get("Y_SCREEN", {}).get("value", ["+Z"])[0]).strip().upper()
        up_axis = "y" if ys.endswith("Y") else "z"
    R = axis_rotation(up_axis)
    pts = np.asarray(c["data"]["points"][:3], dtype=float)  # (3, M, F)
    pts = np.transpose(pts, (2, 1, 0)) * _UNITS[units]  # (F, M, 3)
    res = c["data"].get("meta_points", {}).get("residuals")
    bad = ~np.all(np.isfinite(pts), axis=2) | np.all(pts == 0.0, axis=2)
    if res is not None:
        bad |= np.asarray(res)[0].T < 0
    pts[bad] = np.nan
    pts = pts @ R.T
    rate = float(par["RATE"]["value"][0])
    if not rate > 0:
        raise C3DError(f"{path}: POINT:RATE {rate} is not positive")
    return C3DRecording(path, labels[: pts.shape[1]], pts, rate, int(c["header"]["points"]["first_frame"]),
                        units, up_axis)


class C3DSource:
    """Replays a recording as ``SourceFrame``s, at its own rate (``realtime``) or as fast as possible."""

    def __init__(self, path: str | Path, markers: list[str] | None = None, realtime: bool = True,
                 loop: bool = False, up_axis: str | None = None):
        self.rec = read_c3d(path, up_axis)
        self.markers = markers or self.rec.labels
        self.points = self.rec.select(self.markers)
        self.realtime, self.loop = realtime, loop
        self.status = {"kind": "c3d", "file": str(path), "connected": True, "frames": self.rec.n_frames,
                       "rate_hz": self.rec.rate_hz}

    def frames(self, stop=None) -> Iterator[SourceFrame]:
        t0 = time.monotonic()
        k = 0
        while True:
            for i in range(self.rec.n_frames):
                if stop is not None and stop.is_set():
                    return
                if self.realtime:
                    wait = t0 + k / self.rec.rate_hz - time.monotonic()
                    if wait > 0:
                        time.sleep(wait)
                yield SourceFrame(time.time_ns() if self.realtime else self.rec.stamp_ns(i),
                                  self.rec.first_frame + i, self.points[i], list(self.markers))
                k += 1
            if not self.loop:
                return
