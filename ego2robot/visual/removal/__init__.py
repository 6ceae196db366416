"""Hand removal (App. A.4): the person's pixels filled with the background other frames saw.

- :mod:`~ego2robot.visual.removal.fill`: the built-in video inpainter (``inpaint_video``) and
  the plug-in protocol (``VideoInpainter``);
- :mod:`~ego2robot.visual.removal.settings`: its settings (``inpaint.settings.builtin``);
- :mod:`~ego2robot.visual.removal.regions`: the fill regions and the frames that may be sources;
- :mod:`~ego2robot.visual.removal.registration`: a source warped and refined onto the target;
- :mod:`~ego2robot.visual.removal.spatial`: the pixels no frame saw.
"""
