"""Official AprilTag bitmaps (tag36h11, tag25h9, tag16h5) for the simulator's textures.

The bits come from OpenCV's aruco ``DICT_APRILTAG_*`` dictionaries, whose images are the official
tags rotated by 180 degrees (ids still decode, poses come out rotated about the normal), so they
are rotated back here. OpenCV draws the black square only (data bits plus a one-cell black
border); the official tag images add a one-cell white border, added here too.

In the scenario, a tag's ``size_m`` is the edge of the black square: the textured quad is
``quad_size_m(family, size_m)`` wide, larger by the white border.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np


@dataclass(frozen=True)
class TagFamily:
    """An AprilTag family as drawn: ``data_cells`` bits per side inside a one-cell black border."""

    name: str
    data_cells: int
    n_codes: int
    opencv_dict: int

    @property
    def black_cells(self) -> int:
        """Cells along the black square's edge (what ``size_m`` measures)."""
        return self.data_cells + 2

    @property
    def total_cells(self) -> int:
        """Cells along the whole bitmap's edge, white border included."""
        return self.data_cells + 4


def _family(name: str, dict_name: str) -> TagFamily:
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dict_name))
    return TagFamily(name, int(d.markerSize), int(d.bytesList.shape[0]), getattr(cv2.aruco, dict_name))


FAMILIES: dict[str, TagFamily] = {
    f.name: f
    for f in (
        _family("tag36h11", "DICT_APRILTAG_36h11"),
        _family("tag25h9", "DICT_APRILTAG_25h9"),
        _family("tag16h5", "DICT_APRILTAG_16h5"),
    )
}


def family(name: str) -> TagFamily:
    """The family called ``name``, or a ValueError listing those that can be drawn."""
    try:
        return FAMILIES[name]
    except KeyError:
        raise ValueError(f"tag family {name!r} cannot be drawn (supported: {', '.join(FAMILIES)})") from None


def quad_size_m(family_name: str, size_m: float) -> float:
    """Edge of the textured quad (white border included) of a tag whose black square is ``size_m``."""
    f = family(family_name)
    return size_m * f.total_cells / f.black_cells


@lru_cache(maxsize=256)
def _tag_cells(family_name: str, tag_id: int) -> np.ndarray:
    f = family(family_name)
    if not 0 <= tag_id < f.n_codes:
        raise ValueError(f"tag id {tag_id} is outside {family_name}'s 0..{f.n_codes - 1}")
    d = cv2.aruco.getPredefinedDictionary(f.opencv_dict)
    black = cv2.aruco.generateImageMarker(d, tag_id, f.black_cells, borderBits=1)
    black = np.rot90(black, 2)  # OpenCV's bitmap is the official one turned by 180 degrees
    cells = np.pad(black, 1, constant_values=255)
    cells.setflags(write=False)
    return cells


def tag_bitmap(family_name: str, tag_id: int, cell_px: int = 1) -> np.ndarray:
    """The official tag image (white border included) as a square uint8 grey image.

    One cell is ``cell_px`` pixels (nearest-neighbour upscaling, so edges stay sharp). Row 0 is
    the tag's top edge (its frame's -y side), column 0 its left edge (-x side).
    """
    if cell_px < 1:
        raise ValueError(f"cell_px must be >= 1, got {cell_px}")
    cells = _tag_cells(family_name, int(tag_id))
    return np.kron(cells, np.ones((cell_px, cell_px), dtype=np.uint8))


def tag_texture_rgb(family_name: str, tag_id: int, min_px: int = 256) -> np.ndarray:
    """An RGB texture of the tag, at least ``min_px`` pixels wide, whole pixels per cell."""
    f = family(family_name)
    cell_px = max(1, -(-min_px // f.total_cells))
    grey = tag_bitmap(family_name, tag_id, cell_px)
    return np.repeat(grey[:, :, None], 3, axis=2)
