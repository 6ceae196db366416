"""Person masks (App. A.4): where the human arm is in each frame, for the fill to remove it.

- :mod:`~ego2robot.visual.masks.segmenter`: the built-in CPU segmenter's entry point
  (``segment_arms``), which runs the steps below on one chunk;
- :mod:`~ego2robot.visual.masks.settings`: its settings (``masks.settings.builtin``);
- :mod:`~ego2robot.visual.masks.skeleton`: the seeds, hand bones and recorded arms drawn in
  perspective;
- :mod:`~ego2robot.visual.masks.motion`: camera-compensated motion;
- :mod:`~ego2robot.visual.masks.corridors`: where the arm can be (arm corridors);
- :mod:`~ego2robot.visual.masks.colour`: the per-episode colour model;
- :mod:`~ego2robot.visual.masks.grabcut`: per-frame GrabCut;
- :mod:`~ego2robot.visual.masks.prior`: the learned person prior's use;
- :mod:`~ego2robot.visual.masks.propagation`: masks carried by optical flow;
- :mod:`~ego2robot.visual.masks.envelope`: the skeleton's bound on the person
  (``masks.person_envelope``);
- :mod:`~ego2robot.visual.masks.hand_calibration`: a source's recorded hands moved where the
  picture shows them (``masks.calibrate_recorded_hands``);
- :mod:`~ego2robot.visual.masks.postprocess`: the chunks and A.4's post-processing.
"""
