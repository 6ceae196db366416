"""What is left of the person after removal, without ground truth (arrays in, figures out).

Two measures, both read off a detector run on the original and on the processed frames:

- the **person residual**: the pixels a person segmenter (MediaPipe's, through
  :class:`ego2robot.visual.person_prior.PersonPrior`) calls person in the processed video,
  over those it calls person in the original, each summed over all frames
  (:class:`PersonResidual`); 0 = the person is gone, 1 = nothing was removed. The
  segmenter is not a reference (it spills onto skin-coloured surfaces and misses sleeves),
  so the ratio is an indication, not an error rate; the counts it keeps beside it say
  where the rest lies;
- the **hand residual**: whether a hand detector still finds a hand in a processed frame
  near one it found in the original (:func:`still_there`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ego2robot.visual.removal.regions import fill_regions

UNTOUCHED_MARGIN_PX = 15  # the segmenter's person blob spreads past a filled region's edge by about this much
SPILL_FRAME_SHARE = 0.5  # a frame whose person pixels cover more than this share is "spill"
HAND_WIDTHS = 2.0  # a processed-frame hand this close (in hand widths) to an original one is "still there"


@dataclass
class PersonResidual:
    """Person pixels before and after removal, summed over the frames :meth:`add` was given."""

    original: int = 0  # person pixels in the original frames
    processed: int = 0  # ... and in the processed ones
    spill_original: int = 0  # of ``original``, in frames more than SPILL_FRAME_SHARE person
    spill_processed: int = 0  # of ``processed``, in the same frames
    untouched_processed: int = 0  # of ``processed``, more than UNTOUCHED_MARGIN_PX from the fill region

    def add(self, person_original: np.ndarray, person_processed: np.ndarray, region: np.ndarray | None = None) -> None:
        """Count one frame: (H, W) bool person pixels of the original and of the processed
        frame, and the frame's fill region (the pixels removal changed; ``None``: not
        counted as untouched)."""
        self.original += int(person_original.sum())
        self.processed += int(person_processed.sum())
        if person_original.mean() > SPILL_FRAME_SHARE:
            self.spill_original += int(person_original.sum())
            self.spill_processed += int(person_processed.sum())
        if region is not None:
            near = fill_regions(region[None], UNTOUCHED_MARGIN_PX)[0]
            self.untouched_processed += int((person_processed & ~near).sum())

    @property
    def ratio(self) -> float:
        """processed / original (the person residual)."""
        return self.processed / max(self.original, 1)

    @property
    def spill_share(self) -> float:
        """The share of the original's person pixels in the frames the segmenter mostly calls
        a person (more than ``SPILL_FRAME_SHARE`` of the frame)."""
        return self.spill_original / max(self.original, 1)

    @property
    def rest_ratio(self) -> float:
        """:attr:`ratio` over the other frames."""
        return (self.processed - self.spill_processed) / max(self.original - self.spill_original, 1)

    @property
    def untouched_ratio(self) -> float:
        """The part of :attr:`ratio` on pixels more than ``UNTOUCHED_MARGIN_PX`` from the
        frame's fill region: what the segmenter calls person where removal changed nothing
        (an arm the masks missed, or a scene surface it calls person in both videos)."""
        return self.untouched_processed / max(self.original, 1)


def hand_width(hand: np.ndarray) -> float:
    """The larger side of a hand's (21, 2) keypoints' bounding box, pixels."""
    return float(np.max(hand.max(axis=0) - hand.min(axis=0)))


def still_there(original: list[np.ndarray], processed: list[np.ndarray], hand_widths: float = HAND_WIDTHS) -> bool:
    """Whether a processed-frame hand is still there: the centroid of its (21, 2) keypoints
    lies within ``hand_widths`` × :func:`hand_width` (at least 1 px) of the centroid of one
    of the original frame's hands."""
    for a in original:
        reach = hand_widths * max(hand_width(a), 1.0)
        if any(np.linalg.norm(b.mean(axis=0) - a.mean(axis=0)) <= reach for b in processed):
            return True
    return False
