"""Report figures without Snakemake: the contact sheet's four columns, the same for every
source (``report/stage.py`` builds it from the masks, inpaint and composite of any source)."""

from __future__ import annotations

import numpy as np

from ego2robot.report import figures


def test_contact_sheet_has_original_mask_inpainted_and_composite_columns():
    H, W = 60, 80
    frames = [np.full((H, W, 3), 100 + k, np.uint8) for k in range(3)]
    masks = [np.zeros((H, W), bool) for _ in frames]
    for m in masks:
        m[20:40, 30:50] = True
    inpainted = [np.full((H, W, 3), 20, np.uint8) for _ in frames]
    composite = [np.full((H, W, 3), 200, np.uint8) for _ in frames]
    sheet = figures.contact_sheet(frames, masks, inpainted, composite, [0, 5, 9])
    assert sheet.shape == (3 * H, 4 * W, 3)
    row = sheet[H + 30]  # second row, below the labels
    assert (row[10] == 101).all() and not (row[W + 40] == 101).all()  # original | mask tinted over it
    assert (row[2 * W + 10] == 20).all() and (row[3 * W + 10] == 200).all()  # inpainted | composite
