"""The WiLoR hand-estimator plug-in (``ego2robot.models.wilor``) against a stand-in
``wilor_mini`` package with WiLoR-mini's module path, class, constructor keywords and
output layout (wilor-mini is not installable here, and its weights are not on this
machine): the adapter reads the detector's boxes, asks the pipeline for those boxes, turns
its joints into Detections whose lift through the source's K lands on the scripted hand, and
fails in one line on missing weights or a missing package."""

from __future__ import annotations

import sys
import textwrap
from importlib.metadata import entry_points

import numpy as np
import pytest

from ego2robot.errors import ConfigError
from ego2robot.geometry.camera import intrinsics_from_fovy, project
from ego2robot.hands import make_estimator
from ego2robot.hands.detection import lift_to_camera
from ego2robot.models import wilor

K = intrinsics_from_fovy(640, 360, 60.0)

STAND_IN = '''
"""Stand-in for wilor_mini's pipeline: two scripted hands (a right one, a left one)."""
import numpy as np

CALLS = []
SHAPE = np.random.default_rng(3).normal(0, 0.03, (21, 3))
HANDS = {1: SHAPE - SHAPE[0] + [0.12, 0.10, 0.45], 0: SHAPE - SHAPE[0] + [-0.15, 0.08, 0.50]}
K = np.array(K_ROWS)
MANO_ROOT = np.array([0.004, -0.011, 0.02])  # MANO's joints are not wrist-centred


def _project(points):
    uv = points @ K.T
    return uv[:, :2] / uv[:, 2:]


class _Tensor:
    def __init__(self, array):
        self.array = np.asarray(array, float)

    def cpu(self):
        return self

    def numpy(self):
        return self.array


class _Boxes:
    def __init__(self, rows):
        self.data = _Tensor(np.asarray(rows, float).reshape(-1, 6))


class _Result:
    def __init__(self, rows):
        self.boxes = _Boxes(rows)


class _Detector:
    def __call__(self, image, conf=0.3, verbose=True):
        CALLS.append(("detect", image.shape, conf))
        if image.mean() < 1:  # a black frame: no hand
            return [_Result([])]
        rows = []
        for cls, joints in HANDS.items():
            uv = _project(joints)
            rows.append([*uv.min(0), *uv.max(0), 0.9 - 0.2 * cls, cls])
        return [_Result(rows)]


class WiLorHandPose3dEstimationPipeline:
    def __init__(self, **kwargs):
        CALLS.append(("init", kwargs))
        self.hand_detector = _Detector()

    def predict_with_bboxes(self, image, bboxes, is_rights, **kwargs):
        CALLS.append(("predict", np.asarray(bboxes).shape, list(is_rights), kwargs))
        out = []
        for box, right in zip(bboxes, is_rights):
            joints = HANDS[int(right)]
            out.append({"hand_bbox": list(box), "is_right": right,
                        "wilor_preds": {"pred_keypoints_3d": (joints - joints[0] + MANO_ROOT)[None],
                                        "pred_keypoints_2d": _project(joints)[None],
                                        "pred_cam_t_full": np.array([[0.0, 0.0, 60.0]])}})
        return out
'''


@pytest.fixture
def stand_in(tmp_path, monkeypatch):
    """(the stand-in module, a weights folder holding WiLoR-mini's four files)."""
    package = tmp_path / "site" / "wilor_mini" / "pipelines"
    package.mkdir(parents=True)
    for folder in (package.parent, package):
        (folder / "__init__.py").write_text("")
    source = STAND_IN.replace("K_ROWS", repr(K.tolist()))
    (package / "wilor_hand_pose3d_estimation_pipeline.py").write_text(textwrap.dedent(source))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    for name in [m for m in sys.modules if m.startswith("wilor_mini")]:
        monkeypatch.delitem(sys.modules, name)
    weights = tmp_path / "wilor"
    (weights / "pretrained_models").mkdir(parents=True)
    for name in wilor.WEIGHT_FILES:
        (weights / "pretrained_models" / name).write_bytes(b"\0")
    import importlib

    module = importlib.import_module(wilor.PIPELINE_MODULE)
    yield module, weights
    for name in [m for m in sys.modules if m.startswith("wilor_mini")]:  # the stand-in leaves no module behind
        del sys.modules[name]


def test_wilor_is_registered_as_a_hand_estimator():
    found = {ep.name: ep.value for ep in entry_points(group="ego2robot.hand_estimators")}
    assert found.get("wilor") == "ego2robot.models.wilor:make_estimator"


def test_detections_lift_onto_the_scripted_hands(stand_in):
    module, weights = stand_in
    params = {
        "estimator": "wilor",
        "settings": {
            "wilor": {
                "weights": str(weights),
                "device": "cpu",
                "dtype": "auto",
                "detection_confidence": 0.25,
                "rescale_factor": 2.0,
            }
        },
    }
    estimator = make_estimator(params)
    init = next(kwargs for call, *rest in module.CALLS if call == "init" for kwargs in rest)
    assert init["wilor_pretrained_dir"] == str(weights) and str(init["device"]) == "cpu"
    assert str(init["dtype"]) == "torch.float32" and init["verbose"] is False

    frame = np.full((360, 640, 3), 128, np.uint8)
    found = estimator(frame)
    assert sorted(d.label for d in found) == ["left", "right"]
    detect = [c for c in module.CALLS if c[0] == "detect"][-1]
    predict = [c for c in module.CALLS if c[0] == "predict"][-1]
    assert detect[1:] == ((360, 640, 3), 0.25)
    assert predict[1] == (2, 4) and predict[2] == [1.0, 0.0] and predict[3] == {"rescale_factor": 2.0}
    for detection in found:
        truth = module.HANDS[1 if detection.label == "right" else 0]
        assert detection.score == pytest.approx(0.7 if detection.label == "right" else 0.9)
        assert np.allclose(detection.shape_m[0], 0.0) and np.allclose(detection.shape_m, truth - truth[0])
        assert np.allclose(detection.keypoints_2d, project(truth, K))
        lifted = lift_to_camera(detection.shape_m, detection.keypoints_2d, K)
        assert np.abs(lifted - truth).max() < 1e-3, "the lift through the source's K lands on the hand"

    assert estimator(np.zeros((360, 640, 3), np.uint8)) == []


def test_wilor_errors_are_one_line_naming_the_key(stand_in, tmp_path, monkeypatch):
    _, weights = stand_in
    with pytest.raises(ConfigError, match=r"^params.yaml: hands.settings.wilor.weights: no local weights folder"):
        wilor.WiLoRHands({})
    with pytest.raises(ConfigError, match=r"hands.settings.wilor.weights: weights folder not found"):
        wilor.WiLoRHands({"weights": str(tmp_path / "nowhere")})
    (weights / "pretrained_models" / "detector.pt").unlink()
    with pytest.raises(ConfigError, match=r"pretrained_models lacks detector.pt$"):
        wilor.WiLoRHands({"weights": str(weights / "pretrained_models")})


def test_without_wilor_mini_the_error_says_how_to_install_it(tmp_path, monkeypatch):
    weights = tmp_path / "wilor"
    (weights / "pretrained_models").mkdir(parents=True)
    for name in wilor.WEIGHT_FILES:
        (weights / "pretrained_models" / name).write_bytes(b"\0")
    for name in ("wilor_mini", "wilor_mini.pipelines", wilor.PIPELINE_MODULE):
        monkeypatch.setitem(sys.modules, name, None)  # the import fails as if not installed
    with pytest.raises(ConfigError, match=r"^params.yaml: hands.settings.wilor: needs wilor-mini \(pip install"):
        wilor.WiLoRHands({"weights": str(weights)})
