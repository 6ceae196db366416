"""Visual alignment (§3.2, App. A.4): the person masked, removed and the scene's depth, for the
robot to be drawn in.

- :mod:`~ego2robot.visual.masks`: person masks (the built-in segmenter, its skeleton seeds,
  arm corridors, propagation, the envelope, post-processing);
- :mod:`~ego2robot.visual.removal`: hand removal (the fill, the registration of its sources);
- :mod:`~ego2robot.visual.depth`: scene depth (support plane, depth plug-ins);
- :mod:`~ego2robot.visual.composite`: Eq. 9 depth-aware compositing;
- :mod:`~ego2robot.visual.homography`: frame-to-frame homographies, shared by masks and removal;
- :mod:`~ego2robot.visual.person_prior`: the learned person prior;
- the stages: :mod:`~ego2robot.visual.masks.stage` (``masks``), :mod:`~ego2robot.visual.removal.stage`
  (``inpaint``), :mod:`~ego2robot.visual.depth_stage` (``depth``).
"""
