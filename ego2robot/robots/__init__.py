"""Robot morphologies: kinematic descriptions → MJCF models, the registry, IK, the gallery.

``robots/<name>.yaml`` holds a morphology's facts and kinematics (joint origins, axes and
limits from the manufacturer's description, or a DH table); :mod:`.mjcf` turns it into
``robots/mjcf/<name>.xml`` (primitives only, with a parallel-jaw gripper and the ``tcp``
site); :mod:`.registry` loads the model; :mod:`.ik` tracks TCP targets with mink.

Modules import only those below them: :mod:`.robot` (the ``Robot``/``Arm`` types) ←
:mod:`.facts`, :mod:`.ik`, :mod:`.menagerie` ← :mod:`.registry` ← :mod:`.gallery`;
:mod:`.kinematics` ← :mod:`.mjcf`.
"""
