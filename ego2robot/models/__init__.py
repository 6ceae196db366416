"""The paper's heavy models as plug-ins, run by the libraries that maintain them.

- :mod:`ego2robot.models.sam3_video`: SAM 3 video masks (``masks.segmenter: sam3``), through
  ``transformers``' ``Sam3VideoModel`` (text prompt) and ``Sam3TrackerVideoModel`` (the
  tracked hand keypoints as point prompts).
- :mod:`ego2robot.models.depth_anything`: Depth Anything scene depth
  (``depth.estimator: depth_anything``), through ``transformers``' depth-estimation models.
- :mod:`ego2robot.models.propainter`: ProPainter removal (``inpaint.method: propainter``)
  from a local checkout of its repository (it has no installable package).

Every model loads from a local folder named in ``params.yaml`` and nothing is downloaded
(:mod:`ego2robot.models.loading`). The libraries come with ``make models``
(``pip install -e '.[models]'``); the CPU built-ins need none of them.
"""
