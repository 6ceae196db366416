"""Contact-sheet pieces the benchmarks draw with: labelled tiles and mask overlays (RGB arrays)."""

from __future__ import annotations

import cv2
import numpy as np

TILE_WIDTH = 320


def tile(image: np.ndarray, label: str, width: int = TILE_WIDTH) -> np.ndarray:
    """``image`` scaled to ``width`` wide with ``label`` in its corner."""
    height = round(image.shape[0] * width / image.shape[1])
    out = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    # a dark box, not a thick dark copy of the text: Hershey glyphs advance by their
    # thickness, so a 3 px outline drifts off a 1 px label letter by letter
    (text_width, text_height), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    cv2.rectangle(out, (2, 2), (10 + text_width, 10 + text_height), (0, 0, 0), -1)
    cv2.putText(out, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def overlay(frame: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The frame with the mask tinted red and outlined."""
    out = frame.copy()
    out[mask] = (0.5 * out[mask] + 0.5 * np.array([255, 0, 0])).astype(np.uint8)
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(out, contours, -1, (255, 0, 0), 1)
    return out


def evenly_spaced(items: list, k: int) -> list:
    """``k`` items spread evenly over ``items`` (first and last included), or all of them."""
    if len(items) <= k:
        return list(items)
    return [items[i] for i in np.linspace(0, len(items) - 1, k).round().astype(int)]


# The lines a contact sheet draws of a 21-keypoint hand: each finger from the wrist or its
# neighbour's knuckle, and the palm's edge (5-9-13-17, 0-17).
HAND_LINES = (
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (0, 5),
    (5, 6),
    (6, 7),
    (7, 8),
    (5, 9),
    (9, 10),
    (10, 11),
    (11, 12),
    (9, 13),
    (13, 14),
    (14, 15),
    (15, 16),
    (13, 17),
    (0, 17),
    (17, 18),
    (18, 19),
    (19, 20),
)
