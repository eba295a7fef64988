"""The cap model of a recording: which markers are at the front and at the back of the head, the
model calibrated from the recording itself, or one read from a cap file.

Used by the ``mocap c3d`` command and by the component replaying a C3D file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from shared_attention.modules.mocap_client.cap_model import CapModel, CapModelError, from_static_markers, robust_layout

KNOWN_FRONT = {"LFHD", "RFHD", "FHEA", "FHD", "HEADF", "FRONT"}
KNOWN_BACK = {"LBHD", "RBHD", "RHEA", "BHD", "HEADB", "BACK", "REAR"}


def front_back(
    markers: list[str], front: list[str] | None, back: list[str] | None, warn=None
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Indices of the front and back markers among ``markers``; refuses to guess for 3 markers."""

    def idx(names: list[str]) -> tuple[int, ...]:
        missing = [n for n in names if n not in markers]
        if missing:
            raise CapModelError(f"front/back markers {missing} are not in --markers {markers}")
        return tuple(markers.index(n) for n in names)

    if front and back:
        return idx(front), idx(back)
    f = tuple(i for i, m in enumerate(markers) if m.upper() in KNOWN_FRONT)
    b = tuple(i for i, m in enumerate(markers) if m.upper() in KNOWN_BACK)
    if front:
        f = idx(front)
    if back:
        b = idx(back)
    if not f or not b:
        if len(markers) <= 3:
            raise CapModelError(
                f"which of {', '.join(markers)} are at the front and at the back of the head "
                f"cannot be guessed for a {len(markers)}-marker set: give --front and --back "
                f"(names), or a calibrated cap (--cap)"
            )
        f, b = (0,), (len(markers) - 1,)
        if warn is not None:
            warn(
                f"front/back guessed: {markers[0]} in front, {markers[-1]} at the back (the first and last "
                f"listed); give --front/--back if that is wrong"
            )
    return f, b


def calibrate_from_recording(
    points: np.ndarray, markers: list[str], front: tuple[int, ...], back: tuple[int, ...], person: str = "subject"
) -> CapModel:
    layout = robust_layout(points)
    cap, _ = from_static_markers(person, tuple(markers), layout, front, back)
    return cap


def load_cap(path: str, markers: list[str]) -> CapModel:
    """A cap model as JSON: ``{"labels": [...], "p_head_markers_m": [[x,y,z],...],
    "p_head_eyes_m": [...]}``."""
    d = json.loads(Path(path).read_text())
    cap = CapModel(
        d.get("person", "subject"),
        tuple(d["labels"]),
        np.array(d["p_head_markers_m"]),
        np.array(d.get("p_head_eyes_m", [0.0, 0.0, 0.0])),
    )
    if set(cap.labels) - set(markers):
        raise CapModelError(f"{path}: cap labels {cap.labels} are not all in --markers {markers}")
    return cap
