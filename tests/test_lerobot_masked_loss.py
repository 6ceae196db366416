"""ACT trained with the per-arm loss mask from ``valid`` (examples/train_act_with_arm_mask.py).

lerobot 0.4.4 drops ``valid`` in its preprocessor and masks ACT's L1 only by
``action_is_pad``, so the zeros of an arm no hand drives are regressed as actions. The example
loads ``valid`` in the action's chunk, builds ACT and its processors as ``lerobot-train`` does
and trains on the L1 x ~action_is_pad x the arm mask (over the mask's sum) plus ACT's KL. Here
it runs three tiny steps offline, with ``--check-mask``, on the demo export of the shared
finished run in which some frames have an undriven arm, and must exit 0, log finite masked and
unmasked losses, save a checkpoint and pass its mask checks: its unmasked loss is
``ACTPolicy.forward``'s, and moving an undriven arm's target changes ACT's loss but not the
masked one. Skips when ``.venv-lerobot`` is missing (``make lerobot-env``, needs FFmpeg).
"""

from __future__ import annotations

import json
import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.helpers import REPO, SHARED_MORPHOLOGIES, network_blocked_env
from tests.lerobot_load import command_env
from tests.test_lerobot_train import LEROBOT_READY, POLICIES, _safetensors_names

PYTHON = REPO / ".venv-lerobot" / "bin" / "python"
EXAMPLE = REPO / "examples" / "train_act_with_arm_mask.py"
STEPS = 3

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        not LEROBOT_READY.is_file(), reason="no lerobot environment: run `make lerobot-env` (needs FFmpeg)"
    ),
]


def _valid(export: Path) -> np.ndarray:
    """The ``valid`` column of an export's frames, (frames, 2) bool."""
    files = sorted((export / "data").rglob("*.parquet"))
    return np.concatenate([np.stack(pq.read_table(f, columns=["valid"])["valid"].to_pylist()) for f in files])


def _export_with_an_undriven_arm(finished_run) -> Path:
    """The first demo export whose ``valid`` has both values (some frame leaves an arm undriven)."""
    for morphology in sorted(SHARED_MORPHOLOGIES):
        export = finished_run.repo / "data/export/synthetic" / morphology
        valid = _valid(export)
        if valid.any() and not valid.all():
            return export
    pytest.fail("no demo export has a frame with an undriven arm and one with a driven arm")


def _records(log: str, prefix: str) -> list[dict]:
    return [json.loads(line[len(prefix) :]) for line in log.splitlines() if line.startswith(prefix)]


def test_act_trains_on_the_arm_masked_loss_and_the_mask_ignores_the_undriven_arm(finished_run, tmp_path):
    export = _export_with_an_undriven_arm(finished_run)
    blocked, connections = network_blocked_env(tmp_path / "network")
    env = {**command_env(tmp_path / "cache"), **blocked}
    out = tmp_path / "out"
    command = [str(PYTHON), str(EXAMPLE), str(export), str(out), f"--steps={STEPS}", "--tiny", "--check-mask"]
    start = time.monotonic()
    proc = subprocess.run(
        command, stdin=subprocess.DEVNULL, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300
    )
    seconds = time.monotonic() - start
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"the example failed:\n{log[-4000:]}"
    assert connections.read_text() == "", f"the example opened connections:\n{connections.read_text()}"

    steps = _records(proc.stdout, "step ")
    assert [s["step"] for s in steps] == list(range(1, STEPS + 1)), log[-4000:]
    for s in steps:
        assert all(math.isfinite(s[k]) for k in ("masked_loss", "unmasked_loss", "masked_l1", "unmasked_l1")), s

    (check,) = _records(proc.stdout, "check_mask ")
    assert check["undriven_elements"] > 0
    assert check["unmasked_loss"] == pytest.approx(check["act_forward_loss"], rel=1e-5)  # ACT's own loss
    assert check["masked_l1_perturbed"] == check["masked_l1"]  # the undriven arm's target is ignored ...
    assert check["unmasked_l1_perturbed"] > check["unmasked_l1"] + 0.1  # ... where ACT's loss regresses it

    checkpoint = out / "pretrained_model"
    assert _safetensors_names(checkpoint / "model.safetensors")
    config = json.loads((checkpoint / "config.json").read_text())
    assert config["type"] == "act"
    tiny = dict(flag.removeprefix("--policy.").split("=") for flag in POLICIES["act"][1])
    assert {k: str(config[k]) for k in tiny} == tiny  # --tiny is the tiny ACT lerobot-train runs
    assert (checkpoint / "policy_preprocessor.json").is_file()
    print(f"masked ACT on {export.name}: {seconds:.1f} s, check {check}, steps {steps}")
