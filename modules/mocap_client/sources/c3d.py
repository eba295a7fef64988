"""C3D recordings (ezc3d): labelled marker trajectories, mapped to metres and Z up, replayed.

Units come from ``POINT:UNITS`` (mm, cm or m). Invalid samples (negative residual, zeros, NaN)
become NaN.

The up axis (``up_axis`` overrides all of this). ``POINT:X_SCREEN``/``Y_SCREEN`` cannot be trusted:
real files omit them (a Y-up file) or contradict their data (Z-up data labelled ``+Y``). So, given the
head markers' names, the data decides (``infer_up_axis``): for each of the six signed axes, how high
the head markers stand above the median of the other markers (the body, the lab), median over the
frames; the axis where they stand highest wins. With no other markers, the head's own height counts,
and the axis must put it above 1 m. ``POINT:Y_SCREEN`` is kept when it agrees (its score at least half
the best); when it is missing or contradicts the data, the data's axis is taken and
``C3DRecording.warnings`` says which axis and why. Without head markers, ``Y_SCREEN`` (default ``+Z``).

A file shorter than its header declares (``frames_declared``, from the header's first and last frame)
is read as far as it goes and flagged ``truncated``: callers refuse it unless told otherwise.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shared_attention.modules.mocap_client.sources.frame import SourceFrame, axis_rotation, canonical_axis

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
    frames_declared: int = 0
    warnings: tuple[str, ...] = ()

    @property
    def truncated(self) -> bool:
        return self.frames_declared > self.n_frames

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


SIGNED_AXES = ("z", "y", "x", "-z", "-y", "-x")
ALONE_MIN_HEIGHT_M = 1.0


def infer_up_axis(points_m: np.ndarray, head: list[int]) -> tuple[str, dict[str, float], bool]:
    """The up axis of raw file coordinates (F, M, 3) (m), from the head markers' indices ``head``.

    Returns the axis, each axis's score (m: how high the head stands above the other markers' median,
    or, with no other marker, the head's own height) and whether other markers were there. The best
    axis is returned even where its score is poor; the caller judges.
    """
    p = np.asarray(points_m, dtype=float)
    others = [k for k in range(p.shape[1]) if k not in set(head)]
    with np.errstate(all="ignore"):
        h = np.nanmean(p[:, head, :], axis=1)  # (F, 3)
        ref = np.nanmedian(p[:, others, :], axis=1) if others else np.zeros_like(h)
        d = h - ref
        d = d[np.all(np.isfinite(d), axis=1)]
    if len(d) == 0:
        raise C3DError("the head markers are never seen with the others: cannot tell the up axis")
    med = np.median(d, axis=0)
    scores = {}
    for a in SIGNED_AXES:
        k = {"x": 0, "y": 1, "z": 2}[a[-1]]
        scores[a] = float(-med[k] if a.startswith("-") else med[k])
    return max(scores, key=scores.get), scores, bool(others)


def _declared_frames(path: Path) -> int:
    """Frames the header declares (last - first + 1; words 4 and 5 of the 512-byte header)."""
    import struct

    raw = path.read_bytes()[:512]
    if len(raw) < 12:
        return 0
    pblock = raw[0]
    proc = path.read_bytes()[(pblock - 1) * 512 + 3] if pblock >= 1 else 84
    end = ">" if proc == 86 else "<"  # 84 Intel, 85 DEC (little-endian words), 86 MIPS (big-endian)
    first, last = struct.unpack_from(end + "HH", raw, 6)
    return max(0, last - first + 1)


def read_c3d(path: str | Path, up_axis: str | None = None, head_markers: list[str] | None = None) -> C3DRecording:
    """A recording in metres, Z up; ``head_markers`` (names) let the data decide the up axis."""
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
    pts = np.asarray(c["data"]["points"][:3], dtype=float)  # (3, M, F)
    pts = np.transpose(pts, (2, 1, 0)) * _UNITS[units]  # (F, M, 3)
    res = c["data"].get("meta_points", {}).get("residuals")
    bad = ~np.all(np.isfinite(pts), axis=2) | np.all(pts == 0.0, axis=2)
    if res is not None:
        bad |= np.asarray(res)[0].T < 0
    pts[bad] = np.nan
    labels = labels[: pts.shape[1]]
    warnings: list[str] = []
    if up_axis is None:
        up_axis = _up_axis(path, par, pts, labels, head_markers, warnings)
    else:
        try:
            up_axis = canonical_axis(up_axis)
        except ValueError as e:
            raise C3DError(f"{path}: {e}") from None
    pts = pts @ axis_rotation(up_axis).T
    rate = float(par["RATE"]["value"][0])
    if not rate > 0:
        raise C3DError(f"{path}: POINT:RATE {rate} is not positive")
    declared = _declared_frames(path)
    if declared > pts.shape[0]:
        warnings.append(f"{path}: truncated: {pts.shape[0]} of {declared} frames read")
    return C3DRecording(
        path, labels, pts, rate, int(c["header"]["points"]["first_frame"]), units, up_axis, declared, tuple(warnings)
    )


def _up_axis(
    path: Path, par: dict, pts: np.ndarray, labels: list[str], head_markers: list[str] | None, warnings: list[str]
) -> str:
    ys = str(par.get("Y_SCREEN", {}).get("value", [""])[0]).strip().upper() if "Y_SCREEN" in par else ""
    screen = None
    if ys:
        try:
            screen = canonical_axis(ys)
        except ValueError:
            warnings.append(f"{path}: POINT:Y_SCREEN {ys!r} is not an axis: ignored")
    head = [labels.index(n) for n in (head_markers or []) if n in labels]
    if not head:
        return screen or "z"
    best, scores, others = infer_up_axis(pts, head)
    what = "above the other markers" if others else "above the origin (no other markers)"
    why = f"the head markers stand {scores[best]:.2f} m {what} along {best}"
    if not others and scores[best] < ALONE_MIN_HEIGHT_M:
        if screen is None:
            warnings.append(
                f"{path}: no POINT:Y_SCREEN and no axis puts the head above {ALONE_MIN_HEIGHT_M:g} m "
                f"(best {best}: {scores[best]:.2f} m): taking z; give --up"
            )
            return "z"
        return screen
    if screen is not None and scores[screen] >= 0.5 * scores[best]:
        return screen
    if screen is None:
        warnings.append(f"{path}: up axis {best} taken from the data (no POINT:Y_SCREEN): {why}; --up overrides")
    else:
        warnings.append(
            f"{path}: up axis {best} taken from the data, not POINT:Y_SCREEN {ys} "
            f"(there the head stands {scores[screen]:.2f} m up): {why}; --up overrides"
        )
    return best


class C3DSource:
    """Replays a recording as ``SourceFrame``s, at its own rate (``realtime``) or as fast as possible."""

    def __init__(
        self,
        path: str | Path,
        markers: list[str] | None = None,
        realtime: bool = True,
        loop: bool = False,
        up_axis: str | None = None,
        head_markers: list[str] | None = None,
        now_ns: Callable[[], int] = time.time_ns,
    ):
        self.rec = read_c3d(path, up_axis, head_markers)
        self.now_ns = now_ns  # real-time replay stamps: the component's clock (corrected on several hosts)
        self.markers = markers or self.rec.labels
        self.points = self.rec.select(self.markers)
        self.realtime, self.loop = realtime, loop
        self.status = {
            "kind": "c3d",
            "file": str(path),
            "connected": True,
            "frames": self.rec.n_frames,
            "frames_declared": self.rec.frames_declared,
            "rate_hz": self.rec.rate_hz,
            "up_axis": self.rec.up_axis,
            "warnings": list(self.rec.warnings),
        }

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
                yield SourceFrame(
                    self.now_ns() if self.realtime else self.rec.stamp_ns(i),
                    self.rec.first_frame + i,
                    self.points[i],
                    list(self.markers),
                )
                k += 1
            if not self.loop:
                return
