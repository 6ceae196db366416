"""Action alignment (§3.1, App. A.3): hand keypoints → smooth parallel-gripper trajectories.

``retarget`` (Eq. 1–3) → ``filters`` (velocity filter, Savitzky–Golay, Gaussian SLERP) →
``gaps`` (short gaps interpolated, long gaps marked and blended to the robot's home) →
``trajectory`` (the per-hand pipeline in the world frame, with camera-frame copies) →
``camera_actions`` (the camera-frame relative EEF action of App. C) → ``state_action``
(the exported state and action of the reached robot TCP, two arms always, used by curation
and export).
"""
