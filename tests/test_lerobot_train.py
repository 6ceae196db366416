"""Training on what we export: the real ``lerobot-train`` (lerobot 0.4.4 in ``.venv-lerobot``)
runs three steps of ACT and of diffusion on a demo export of the shared finished run, offline
(HF offline, caches in a temporary folder, every inet connection refused and logged), and
must finish, write a checkpoint with model weights and log a finite loss at every step.

The policies are tiny (ACT: 32-wide, one layer each, chunks of 4; diffusion: a two-stage
16/32 U-Net over a horizon of 8, images resized to 48 x 64, 10 diffusion steps) and the
ResNet-18 backbones start from random weights, so each run takes seconds (most of it
lerobot's imports). The saved policy config says which dataset keys the policy takes as
inputs; the tests print them. ACT trains on the single-arm export, diffusion on the bimanual
one. Skips when ``.venv-lerobot`` is missing (``make lerobot-env``, needs FFmpeg).
"""

from __future__ import annotations

import json
import math
import re
import shutil
import struct
import subprocess
import time
from pathlib import Path

import pytest

from tests.helpers import REPO, SHARED_MORPHOLOGIES, network_blocked_env
from tests.lerobot_load import command_env

LEROBOT_TRAIN = REPO / ".venv-lerobot" / "bin" / "lerobot-train"
LEROBOT_READY = REPO / ".venv-lerobot" / ".lerobot-installed"  # written by `make lerobot-env` when complete
STEPS = 3

COMMON = [
    "--policy.device=cpu",
    "--policy.push_to_hub=false",
    "--policy.pretrained_backbone_weights=null",  # no torchvision download
    f"--steps={STEPS}",
    "--batch_size=2",
    "--num_workers=0",
    "--log_freq=1",
    f"--save_freq={STEPS}",
    "--eval_freq=0",
    "--wandb.enable=false",
    "--seed=0",
]
# policy: (the morphology whose export it trains on, its tiny settings)
POLICIES = {
    "act": (
        "viperx",
        [
            "--policy.dim_model=32",
            "--policy.n_heads=2",
            "--policy.dim_feedforward=64",
            "--policy.n_encoder_layers=1",
            "--policy.n_decoder_layers=1",
            "--policy.n_vae_encoder_layers=1",
            "--policy.latent_dim=8",
            "--policy.chunk_size=4",
            "--policy.n_action_steps=4",
        ],
    ),
    "diffusion": (
        "aloha_agilex",
        [
            "--policy.resize_shape=[48,64]",
            "--policy.down_dims=[16,32]",
            "--policy.horizon=8",  # a multiple of 2 ** len(down_dims)
            "--policy.n_obs_steps=2",
            "--policy.n_action_steps=4",
            "--policy.drop_n_last_frames=3",  # horizon - n_action_steps - n_obs_steps + 1
            "--policy.diffusion_step_embed_dim=16",
            "--policy.spatial_softmax_num_keypoints=8",
            "--policy.n_groups=4",
            "--policy.num_train_timesteps=10",
            "--policy.do_mask_loss_for_padding=true",
        ],
    ),
}
LOSS_LINE = re.compile(r"\bstep:(\d+)\b.*?\bloss:(\S+)")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        not LEROBOT_READY.is_file(), reason="no lerobot environment: run `make lerobot-env` (needs FFmpeg)"
    ),
]


class Trained:
    def __init__(self, policy, export: Path, out: Path, returncode: int, log: str, connections: str, seconds: float):
        self.policy, self.export, self.out = policy, export, out
        self.returncode, self.log, self.connections, self.seconds = returncode, log, connections, seconds
        self.checkpoint = out / "checkpoints" / f"{STEPS:06d}" / "pretrained_model"

    def config(self) -> dict:
        return json.loads((self.checkpoint / "config.json").read_text())


@pytest.fixture(scope="module", params=sorted(POLICIES))
def trained(request, finished_run, tmp_path_factory) -> Trained:
    """One ``lerobot-train`` run of ``request.param`` on its demo export."""
    policy = request.param
    morphology, settings = POLICIES[policy]
    assert morphology in SHARED_MORPHOLOGIES
    export = finished_run.repo / "data/export/synthetic" / morphology
    assert (export / "meta/info.json").is_file()
    work = tmp_path_factory.mktemp(f"train_{policy}")
    blocked, connections = network_blocked_env(work / "network")
    env = {**command_env(work / "cache"), **blocked, "WANDB_MODE": "disabled"}
    out = work / "out"  # lerobot-train refuses an output folder that exists
    command = [
        str(LEROBOT_TRAIN),
        f"--dataset.repo_id=local/synthetic_{morphology}",
        f"--dataset.root={export}",
        f"--policy.type={policy}",
        *COMMON,
        *settings,
        f"--output_dir={out}",
    ]
    log_file = work / "train.log"
    start = time.monotonic()
    with log_file.open("w") as log:
        proc = subprocess.run(
            command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=work, timeout=600
        )
    seconds = time.monotonic() - start
    result = Trained(policy, export, out, proc.returncode, log_file.read_text(), connections.read_text(), seconds)
    yield result
    # The checkpoint (weights and optimizer state, ~135 MB) is not kept with pytest's temporary folders.
    shutil.rmtree(out / "checkpoints", ignore_errors=True)


def _safetensors_names(path: Path) -> list[str]:
    """The tensor names in a .safetensors file's JSON header (8-byte little-endian length first)."""
    with path.open("rb") as f:
        (length,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(length))
    return [k for k in header if k != "__metadata__"]


def test_lerobot_train_finishes_writes_a_checkpoint_and_logs_a_finite_loss(trained):
    hint = "a ModuleNotFoundError means .venv-lerobot predates the training packages: `make lerobot-env`"
    assert trained.returncode == 0, f"lerobot-train {trained.policy} failed ({hint}):\n{trained.log[-4000:]}"
    assert "End of training" in trained.log
    assert trained.connections == "", f"lerobot-train opened connections:\n{trained.connections}"

    weights = trained.checkpoint / "model.safetensors"
    assert weights.is_file(), sorted(p.name for p in trained.checkpoint.parent.rglob("*"))
    assert _safetensors_names(weights)
    assert (trained.out / "checkpoints/last").resolve() == trained.checkpoint.parent.resolve()
    step = json.loads((trained.checkpoint.parent / "training_state/training_step.json").read_text())
    assert step["step"] == STEPS
    assert trained.config()["type"] == trained.policy

    losses = {int(s): float(v) for s, v in LOSS_LINE.findall(trained.log)}
    assert sorted(losses) == list(range(1, STEPS + 1)), trained.log[-4000:]
    assert all(math.isfinite(v) for v in losses.values()), losses
    print(f"{trained.policy} on {trained.export.name}: {trained.seconds:.1f} s, loss by step {losses}")


def _inputs(trained) -> dict[str, dict]:
    if trained.returncode != 0:  # not an AssertionError: the xfail below must not swallow it
        pytest.fail(f"lerobot-train {trained.policy} failed:\n{trained.log[-4000:]}")
    config = trained.config()
    inputs = config["input_features"]
    print(f"{trained.policy} inputs: " + ", ".join(f"{k} {v['type']} {v['shape']}" for k, v in inputs.items()))
    print(f"{trained.policy} outputs: {config['output_features']}")
    return inputs


def test_the_policy_takes_the_image_and_the_state_and_predicts_the_action(trained):
    inputs = _inputs(trained)
    info = json.loads((trained.export / "meta/info.json").read_text())
    height, width, channels = info["features"]["observation.images.ego"]["shape"]
    assert inputs["observation.images.ego"] == {"type": "VISUAL", "shape": [channels, height, width]}
    assert inputs["observation.state"] == {"type": "STATE", "shape": [14]}
    assert trained.config()["output_features"] == {"action": {"type": "ACTION", "shape": [14]}}
    # lerobot 0.4.4 types only observation.* (and action) keys; the rest never reach the policy.
    assert not {"valid", "embodiment"} & set(inputs)


def test_no_camera_key_is_a_policy_input(trained):
    # The policy's inputs are exactly the image and the robot state: the camera parameters
    # (camera.*) and the arm mask (valid) are outside lerobot's observation.* prefix.
    inputs = _inputs(trained)
    assert set(inputs) == {"observation.images.ego", "observation.state"}, sorted(inputs)
    info = json.loads((trained.export / "meta/info.json").read_text())
    assert {"camera.intrinsics", "camera.extrinsics"} <= set(info["features"])
