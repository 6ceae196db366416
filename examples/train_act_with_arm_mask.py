"""Train lerobot's ACT on an Ego2Robot export with the loss masked to the arms a hand drives.

Written for **lerobot 0.4.4 exactly** (the version ``make lerobot-env`` installs in
``.venv-lerobot``); it reaches into ``ACTPolicy.model`` and mirrors ``ACTPolicy.forward``,
which other versions may change. Run it with that interpreter::

    .venv-lerobot/bin/python examples/train_act_with_arm_mask.py \\
        data/export/synthetic/viperx outputs/act_masked --steps 3 --tiny [--check-mask]

Each exported frame's ``action`` (and ``observation.state``) is (14,) = two arms x [x, y, z,
rx, ry, rz, gripper], left then right; an arm no hand drives in a frame is zeros, and the bool
feature ``valid`` (2,) [left, right] says which arms are driven. Out of the box lerobot 0.4.4
drops ``valid`` in its preprocessor and ACT's L1 is masked only by ``action_is_pad``, so it
regresses the undriven arm's zeros as actions. Here:

1. the dataset is loaded with ``delta_timestamps`` for ``action`` *and* ``valid`` (ACT's
   ``action_delta_indices``), so each sample carries ``valid`` (chunk, 2) aligned with its
   action chunk (chunk, 14);
2. ACT and its pre/post-processors are built as ``lerobot-train`` builds them
   (``make_policy``, ``make_pre_post_processors`` with the dataset's stats); ``valid`` is taken
   out of the raw batch before the preprocessor (which would drop it anyway);
3. the loss is computed here from one pass of ``policy.model`` on the normalised batch:
   ``|action - actions_hat| * ~action_is_pad * arm_mask`` summed and divided by the mask's
   sum, where ``arm_mask`` (B, chunk, 14) repeats each arm's ``valid`` over its 7 dims, plus
   ACT's KL term exactly as ``ACTPolicy.forward`` computes it (x ``kl_weight``).

Every step prints the masked loss (the one trained on) and ACT's own unmasked loss of the same
model output. ``--check-mask`` first checks, on a fixed batch with an undriven arm, that
(a) the unmasked loss reproduced here equals ``ACTPolicy.forward`` under the same random state,
(b) perturbing the target action of undriven-arm dims changes the unmasked loss but not the
masked one, and (c) the masked loss sends no gradient to the undriven arm's predictions.
At the end the policy (``save_pretrained``) and its processors are written to
``OUTPUT/pretrained_model`` (loadable with ``ACTPolicy.from_pretrained``). Offline: HF Hub
access is switched off and the backbone starts from random weights.
"""

from __future__ import annotations

import argparse
import ast
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

LEROBOT_VERSION = "0.4.4"
ARMS = 2
DIMS_PER_ARM = 7  # x, y, z, rx, ry, rz, gripper
VALID = "valid"

# The tiny ACT of tests/test_lerobot_train.py: seconds per step on a CPU.
TINY = {
    "dim_model": 32,
    "n_heads": 2,
    "dim_feedforward": 64,
    "n_encoder_layers": 1,
    "n_decoder_layers": 1,
    "n_vae_encoder_layers": 1,
    "latent_dim": 8,
    "chunk_size": 4,
    "n_action_steps": 4,
}


def arm_mask(valid: torch.Tensor) -> torch.Tensor:
    """(..., 2) bool [left, right] -> (..., 14) float: each arm's flag over its 7 dims."""
    return valid.to(torch.float32).repeat_interleave(DIMS_PER_ARM, dim=-1)


def act_losses(policy, batch: dict, valid: torch.Tensor) -> dict:
    """One pass of ``policy.model`` on the preprocessed ``batch``; ACT's loss with the arm mask
    (``masked``, trained on) and without (``unmasked``, ACTPolicy.forward's), from the same
    prediction. ``valid`` is (B, chunk, 2) bool."""
    from lerobot.utils.constants import OBS_IMAGES

    config = policy.config
    model_batch = dict(batch)  # as ACTPolicy.forward: the image features listed under OBS_IMAGES
    if config.image_features:
        model_batch[OBS_IMAGES] = [batch[key] for key in config.image_features]
    actions_hat, (mu, log_sigma_x2) = policy.model(model_batch)
    return losses_from_output(config, actions_hat, mu, log_sigma_x2, batch, valid)


def l1_losses(actions_hat, batch: dict, valid: torch.Tensor, target: torch.Tensor | None = None) -> dict:
    """ACT's L1 of the predicted chunk: masked by ~action_is_pad x the arm mask and divided by the
    mask's sum (``masked_l1``), and as ACTPolicy.forward has it (``unmasked_l1``: padding only,
    mean over every element)."""
    from lerobot.utils.constants import ACTION

    target = batch[ACTION] if target is None else target
    l1 = F.l1_loss(target, actions_hat, reduction="none")  # (B, chunk, 14)
    not_pad = ~batch["action_is_pad"].unsqueeze(-1)  # (B, chunk, 1)
    mask = not_pad * arm_mask(valid)  # (B, chunk, 14)
    masked_l1 = (l1 * mask).sum() / mask.sum().clamp(min=1.0)
    unmasked_l1 = (l1 * not_pad).mean()  # ACTPolicy.forward's l1_loss
    return {"masked_l1": masked_l1, "unmasked_l1": unmasked_l1, "mask": mask}


def losses_from_output(config, actions_hat, mu, log_sigma_x2, batch, valid) -> dict:
    out = {**l1_losses(actions_hat, batch, valid), "actions_hat": actions_hat}
    masked_l1, unmasked_l1 = out["masked_l1"], out["unmasked_l1"]
    if config.use_vae:  # ACTPolicy.forward's KL term: sum over the latent, mean over the batch
        kld = (-0.5 * (1 + log_sigma_x2 - mu.pow(2) - log_sigma_x2.exp())).sum(-1).mean()
        out["kld"] = kld
        out["masked"] = masked_l1 + kld * config.kl_weight
        out["unmasked"] = unmasked_l1 + kld * config.kl_weight
    else:
        out["masked"], out["unmasked"] = masked_l1, unmasked_l1
    return out


def check_mask(policy, preprocessor, dataset, device) -> dict:
    """The three checks of ``--check-mask`` on a fixed batch: a sample whose chunk has an undriven
    arm and a fully driven one. Raises AssertionError when one fails."""
    from lerobot.utils.constants import ACTION

    driven = dataset.hf_dataset.with_format(None)[VALID]  # per frame, without the chunking
    partial = [i for i, v in enumerate(driven) if not all(v)]
    full = [i for i, v in enumerate(driven) if all(v)]
    if not partial:
        raise SystemExit("--check-mask needs a dataset in which some frame has an undriven arm (valid false)")
    indices = [partial[0]] + full[:1]
    raw = torch.utils.data.default_collate([dataset[i] for i in indices])
    valid = raw.pop(VALID).to(device)
    batch = preprocessor(raw)
    policy.train()

    # (a) the unmasked loss here is ACT's own: same random state (dropout, VAE sample) -> same value
    state = torch.random.get_rng_state()
    cuda = torch.cuda.get_rng_state_all() if device.type == "cuda" else None
    reference, _ = policy.forward(batch)
    torch.random.set_rng_state(state)
    if cuda is not None:
        torch.cuda.set_rng_state_all(cuda)
    ours = act_losses(policy, batch, valid)
    assert torch.allclose(ours["unmasked"], reference, rtol=1e-5, atol=1e-6), (ours["unmasked"], reference)

    # (b) a change of the undriven arm's target dims moves ACT's loss, not the masked one
    undriven = (arm_mask(valid) == 0) & ~batch["action_is_pad"].unsqueeze(-1)
    assert undriven.any()
    target = batch[ACTION].detach().clone()
    target[undriven] += 5.0
    actions_hat = ours["actions_hat"].detach()  # the same prediction for both targets
    plain = l1_losses(actions_hat, batch, valid)
    moved = l1_losses(actions_hat, batch, valid, target)
    assert torch.equal(plain["masked_l1"], moved["masked_l1"]), (plain["masked_l1"], moved["masked_l1"])
    assert not torch.isclose(plain["unmasked_l1"], moved["unmasked_l1"]), plain["unmasked_l1"]

    # (c) no gradient from the masked loss reaches the undriven arm's predictions; ACT's does
    actions_hat = actions_hat.clone().requires_grad_(True)
    grads = {}
    for name in ("masked_l1", "unmasked_l1"):
        (grads[name],) = torch.autograd.grad(l1_losses(actions_hat, batch, valid)[name], actions_hat)
    assert grads["masked_l1"][undriven].abs().max() == 0
    assert grads["masked_l1"][~undriven & ~batch["action_is_pad"].unsqueeze(-1)].abs().min() > 0
    assert grads["unmasked_l1"][undriven].abs().min() > 0
    policy.zero_grad(set_to_none=True)
    return {
        "indices": indices,
        "undriven_elements": int(undriven.sum()),
        "act_forward_loss": reference.item(),
        "unmasked_loss": ours["unmasked"].item(),
        "masked_l1": plain["masked_l1"].item(),
        "masked_l1_perturbed": moved["masked_l1"].item(),
        "unmasked_l1": plain["unmasked_l1"].item(),
        "unmasked_l1_perturbed": moved["unmasked_l1"].item(),
    }


def parse_overrides(pairs: list[str]) -> dict:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise SystemExit(f"--set takes KEY=VALUE, got {pair!r}")
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", type=Path, help="an export: data/export/<source>/<morphology>")
    parser.add_argument("output", type=Path, help="output folder (the checkpoint goes to OUTPUT/pretrained_model)")
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--repo-id", default=None, help="default local/<source>_<morphology>")
    parser.add_argument("--batch-size", type=int, default=2)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tiny", action="store_true", help="a tiny ACT (32-wide, one layer each, chunks of 4)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="an ACTConfig field")
    parser.add_argument("--check-mask", action="store_true", help="check the mask on a fixed batch first")
    args = parser.parse_args(argv)

    import lerobot
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.policies.factory import make_policy, make_policy_config, make_pre_post_processors
    from lerobot.utils.constants import ACTION
    from lerobot.utils.random_utils import set_seed

    if lerobot.__version__ != LEROBOT_VERSION:
        print(f"warning: written for lerobot {LEROBOT_VERSION}, this is {lerobot.__version__}", file=sys.stderr)
    root = args.root.resolve()
    repo_id = args.repo_id or f"local/{root.parent.name}_{root.name}"
    set_seed(args.seed)
    device = torch.device(args.device)

    # The policy config as lerobot-train's --policy.* flags would make it.
    settings = {**(TINY if args.tiny else {}), **parse_overrides(args.set)}
    cfg = make_policy_config("act", device=args.device, push_to_hub=False, pretrained_backbone_weights=None, **settings)
    meta = LeRobotDatasetMetadata(repo_id, root=root)
    if VALID not in meta.features or tuple(meta.features[VALID]["shape"]) != (ARMS,):
        raise SystemExit(f"{root} has no ({ARMS},) feature {VALID!r}")
    if tuple(meta.features[ACTION]["shape"]) != (ARMS * DIMS_PER_ARM,):
        raise SystemExit(f"{root}: action is {meta.features[ACTION]['shape']}, not ({ARMS * DIMS_PER_ARM},)")
    # As lerobot.datasets.factory.resolve_delta_timestamps for ACT, plus `valid` on the action's steps.
    chunk = [i / meta.fps for i in cfg.action_delta_indices]
    dataset = LeRobotDataset(repo_id, root=root, delta_timestamps={ACTION: chunk, VALID: chunk})

    policy = make_policy(cfg=cfg, ds_meta=dataset.meta)
    preprocessor, postprocessor = make_pre_post_processors(policy_cfg=cfg, dataset_stats=dataset.meta.stats)
    optimizer_cfg = cfg.get_optimizer_preset()  # lerobot-train's default (use_policy_training_preset)
    optimizer = optimizer_cfg.build(policy.get_optim_params())
    print(
        json.dumps(
            {
                "lerobot": lerobot.__version__,
                "dataset": str(root),
                "frames": dataset.num_frames,
                "episodes": dataset.num_episodes,
                "chunk_size": cfg.chunk_size,
                "inputs": sorted(cfg.input_features),
            }
        ),
        flush=True,
    )

    if args.check_mask:
        print("check_mask " + json.dumps(check_mask(policy, preprocessor, dataset, device)), flush=True)

    loader = torch.utils.data.DataLoader(dataset, batch_size=args.batch_size, shuffle=True, num_workers=0)
    batches = iter(())
    policy.train()
    start = time.monotonic()
    for step in range(1, args.steps + 1):
        try:
            raw = next(batches)
        except StopIteration:
            batches = iter(loader)
            raw = next(batches)
        valid = raw.pop(VALID).to(device)  # (B, chunk, 2); the preprocessor would drop it
        raw.pop(f"{VALID}_is_pad", None)  # the same as action_is_pad
        batch = preprocessor(raw)
        out = act_losses(policy, batch, valid)
        out["masked"].backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(policy.parameters(), optimizer_cfg.grad_clip_norm)
        optimizer.step()
        optimizer.zero_grad()
        record = {
            "step": step,
            "masked_loss": out["masked"].item(),
            "unmasked_loss": out["unmasked"].item(),
            "masked_l1": out["masked_l1"].item(),
            "unmasked_l1": out["unmasked_l1"].item(),
            "kld": out["kld"].item() if "kld" in out else None,
            "masked_out_fraction": 1.0 - out["mask"].mean().item(),
            "grad_norm": grad_norm.item(),
        }
        print("step " + json.dumps(record), flush=True)
        if not all(math.isfinite(record[k]) for k in ("masked_loss", "unmasked_loss")):
            print(f"non-finite loss at step {step}", file=sys.stderr)
            return 1

    checkpoint = args.output / "pretrained_model"
    policy.save_pretrained(checkpoint)
    preprocessor.save_pretrained(checkpoint)
    postprocessor.save_pretrained(checkpoint)
    print(f"saved {checkpoint} after {args.steps} steps in {time.monotonic() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
