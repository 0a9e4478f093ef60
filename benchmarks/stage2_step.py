"""Stage-2 step time: where the features are sampled, the U-Net's layout and decoder, the loss.

Usage: .venv/bin/python benchmarks/stage2_step.py [--object gadget] [--steps 25] [--rounds 4]
       [--threads 1]

One full-profile training step (U-Net, feature field, InfoNCE + mask loss, backward, Adam) on
batches made beforehand (the augmentation is left out, as the batch worker makes it), five ways:

- ``upsampled``: `UNet.forward` (all 13 output channels upsampled to the crop size), then
  `sample_features` at the pixels (what stage 2 did before);
- ``strided, contiguous``: `nerffeat_lite.stage2.train.cnn_outputs_at` (features sampled from the
output
  before the upsampling, only the mask channel upsampled), the U-Net in the contiguous (NCHW)
  layout (what stage 2 did before 2026-12-18);
- ``strided``: the same in the channels-last layout (`UNet.use_channels_last`; what stage 2 does);
- ``bilinear decoder``: ``strided`` with the U-Net's decoder upsampling bilinearly
  (``Stage2Config.unet_upsample``; nearest is the default since 2026-12-18);
- ``logsumexp InfoNCE``: ``strided`` with the loss computed as ``logsumexp(logits) - logit_0``
  (what `nerffeat_lite.stage2.infonce.info_nce` did before 2026-12-18; the same loss up to
  rounding).

The first three give the same features at integer pixels (tests/test_stage2.py,
tests/test_unet.py).
Rounds alternate so that the machine's drifting load hits all alike. Prints ms per step; asserts
nothing.
"""

import argparse
import dataclasses
import time

import torch

from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import preset
from nerffeat_lite.stage1.artifacts import stage1_model
from nerffeat_lite.stage2.infonce import info_nce
from nerffeat_lite.stage2.mask_loss import mask_loss
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.stage2.train import (
    TrainingBatches,
    cnn_outputs_at,
    feature_optimizer,
    sample_features,
    untrained_stage2,
)
from nerffeat_lite.views import load_views


def logsumexp_info_nce(queries, positives, negatives, weights):
    """InfoNCE as `info_nce` computed it before 2026-12-18 (shared negatives)."""
    logits = torch.cat([(queries * positives).sum(-1, keepdim=True), queries @ negatives.T], dim=-1)
    per_pixel = torch.logsumexp(logits, dim=-1) - logits[..., 0]
    return (per_pixel * weights).sum() / weights.sum().clamp_min(1e-12)


def upsampled_outputs_at(cnn, images, pixels):
    features, mask_logits = cnn(images)
    return sample_features(features, pixels), mask_logits


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="gadget")
    parser.add_argument("--steps", type=int, default=25)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    config = preset("full")
    settings = config.stage2
    root = synthetic_dataset(config.data)
    obj_id = make_object(args.object).obj_id
    stage1, _ = stage1_model(root, obj_id, config.stage1, config.seed)
    views = load_views(root, obj_id, settings.crop_size, segment=False)
    batches = TrainingBatches(
        views, surface_maps(stage1, views, settings.surface_samples), settings, config.seed
    )
    prepared = [batches.next() for _ in range(args.steps)]
    ways = {
        "upsampled": upsampled_outputs_at,
        "strided, contiguous": cnn_outputs_at,
        "strided": cnn_outputs_at,
        "bilinear decoder": cnn_outputs_at,
        "logsumexp InfoNCE": cnn_outputs_at,
    }
    losses = {name: info_nce for name in ways} | {"logsumexp InfoNCE": logsumexp_info_nce}
    bilinear = dataclasses.replace(settings, unet_upsample="bilinear")
    models = {
        name: untrained_stage2(
            stage1, bilinear if name == "bilinear decoder" else settings, config.seed
        )
        for name in ways
    }
    models["strided, contiguous"].cnn.use_channels_last(False)
    for model in models.values():
        model.cnn.train()  # as in training (BatchNorm on the batch's statistics)
    optimizers = {name: feature_optimizer(model) for name, model in models.items()}

    def step(name, batch):
        model, augmented = models[name], batch.augmented
        queries, mask_logits = ways[name](model.cnn, augmented.images, augmented.pixels)
        keys = model.feature_field(batch.points)
        negatives = model.feature_field(batches.negative_points(settings.negatives))
        loss = losses[name](queries, keys, negatives, weights=augmented.visible.float())
        loss = loss + settings.mask_weight * mask_loss(
            mask_logits, augmented.masks, settings.mask_dice
        )
        optimizers[name].zero_grad(set_to_none=True)
        loss.backward()
        optimizers[name].step()

    for name in ways:  # warm-up
        for batch in prepared[:3]:
            step(name, batch)
    seconds = {name: [] for name in ways}
    for _ in range(args.rounds):
        for name in ways:
            start = time.perf_counter()
            for batch in prepared:
                step(name, batch)
            seconds[name].append(time.perf_counter() - start)
    print(
        f"{args.object}: {args.rounds} rounds x {args.steps} steps each, {args.threads} thread(s)"
    )
    for name, runs in seconds.items():
        per_step = [1000 * s / args.steps for s in runs]
        print(
            f"  {name:20s} {sum(per_step) / len(per_step):6.1f} ms/step  "
            f"(rounds: {', '.join(f'{ms:.1f}' for ms in per_step)})"
        )


if __name__ == "__main__":
    main()
