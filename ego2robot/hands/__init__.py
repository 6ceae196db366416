"""Path B hand poses from raw video (App. A.1): per-frame detections lifted to metric 3D,
filtered by the person mask, associated to left/right over time, jump-filtered."""


def make_estimator(params: dict):
    """The per-frame estimator ``hands.estimator`` names: the built-in MediaPipe landmarker
    or a plug-in of the ``ego2robot.hand_estimators`` entry-point group."""
    name = params["estimator"]
    if name == "builtin":
        from ego2robot.hands.mediapipe_estimator import MediaPipeHands

        return MediaPipeHands((params.get("settings") or {}).get("builtin"))
    from ego2robot import plugins

    return plugins.make("ego2robot.hand_estimators", name, params.get("settings"), "hands.estimator")
