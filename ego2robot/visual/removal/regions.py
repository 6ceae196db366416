"""What is filled and what may be copied from: the fill regions (arm masks grown) and the
frames free of the person (:func:`person_free`)."""

from __future__ import annotations

import cv2
import numpy as np

from ego2robot.errors import ShapeError


def fill_regions(masks: np.ndarray, dilation_px: int) -> np.ndarray:
    """(T, H, W) arm masks grown by ``dilation_px`` with an elliptical element."""
    masks = np.asarray(masks, bool)
    if masks.ndim != 3:
        raise ShapeError("masks", "(T, H, W)", masks.shape)
    if dilation_px <= 0:
        return masks.copy()
    size = 2 * dilation_px + 1
    element = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return np.stack([cv2.dilate(m.astype(np.uint8), element) > 0 for m in masks])


def person_free(frames: np.ndarray, masks: np.ndarray, max_person: float, prior=None) -> np.ndarray:
    """(T,) bool: the frames that may serve as sources. A frame with a mask is (its mask
    says where the person is); a frame without one only where the person prior
    (:class:`~ego2robot.visual.person_prior.PersonPrior`) calls less than ``max_person``
    of it a person: an empty mask may mean "no arm" or "arm not found"."""
    empty = ~masks.reshape(len(masks), -1).any(axis=1)
    usable = ~empty
    if not empty.any():
        return usable
    from ego2robot.visual.person_prior import MASKS_MODEL, PersonPrior, person_pixels

    if prior is None:
        prior = PersonPrior(MASKS_MODEL)
    for t in np.flatnonzero(empty):
        usable[t] = float(person_pixels(prior(frames[t])).mean()) < max_person
    return usable
