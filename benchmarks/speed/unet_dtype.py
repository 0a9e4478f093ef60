"""Does this CPU train the U-Net faster in bfloat16? The check behind the full profile's stage 2.

Usage: .venv/bin/python -m benchmarks.speed.unet_dtype [--threads 2] [--rounds 5] [--steps 10]
       [--json PATH]

`nerffeat_lite.config.full_stage2` reads the CPU's flags
(`nerffeat_lite.stage2.unet.native_bfloat16`):
where bfloat16 is native it trains the full-resolution U-Net in bfloat16, elsewhere the
half-resolution one in float32. This script times one training step (forward, backward, Adam) of
both U-Nets in both precisions on a batch like stage 2's (8 crops of 64 px; the norm, decoder
and layout of `nerffeat_lite.stage2.train.Stage2Config`'s defaults), the four alternating for
``--rounds`` rounds so that the machine's drifting load hits all alike, and prints the median ms
per step, the flags, and the choice the profile makes here. The choice is right where the
full-resolution bfloat16 step costs well under the float32 one. Prints figures; asserts nothing.

JSON figures: ``batch``, ``crop``, ``ms_per_step`` (per U-Net and precision: the median over the
rounds), ``rounds_ms`` (each round's), ``cpu_flags``, ``native_bfloat16`` and ``profile_choice``
(the full profile's ``variant``, ``unet_widths`` and ``unet_dtype`` here).
"""

import argparse
import dataclasses
import statistics
import time

import torch

from benchmarks.common import add_json_option, save_json
from nerffeat_lite.config import full_stage2, full_stage2_variant
from nerffeat_lite.stage2.train import make_unet
from nerffeat_lite.stage2.unet import UNet, native_bfloat16

BATCH, CROP = 8, 64
HALF = full_stage2("half-resolution")
FULL = full_stage2("full-resolution")


def step_ms(net: UNet, optimizer: torch.optim.Optimizer, images: torch.Tensor, steps: int) -> float:
    """Mean ms per training step over ``steps`` steps, after one untimed step."""

    def step():
        features, mask_logits = net(images)
        (features.square().mean() + mask_logits.mean()).backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)

    step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return (time.perf_counter() - start) / steps * 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=10)
    add_json_option(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    images = torch.rand(BATCH, 3, CROP, CROP)
    runs = {}
    for name, settings in (("full", FULL), ("half", HALF)):
        for dtype in ("bfloat16", "float32"):
            net = make_unet(
                dataclasses.replace(settings, unet=dataclasses.replace(settings.unet, dtype=dtype)),
                settings.feature_dim,
            )
            label = f"{name} resolution {settings.unet.widths}, {dtype}"
            runs[label] = (net, torch.optim.Adam(net.parameters(), lr=1e-3), [])
    for _ in range(args.rounds):
        for net, optimizer, times in runs.values():
            times.append(step_ms(net, optimizer, images, args.steps))
    print(
        f"U-Net training step, batch {BATCH} x {CROP} px, {args.threads} threads, median of "
        f"{args.rounds} rounds of {args.steps} steps:"
    )
    for label, (_, _, times) in runs.items():
        print(f"  {label:40s} {statistics.median(times):7.1f} ms")
    flags = {
        "AVX512-BF16": torch.cpu._is_avx512_bf16_supported(),
        "AMX tiles": torch.cpu._is_amx_tile_supported(),
    }
    print("CPU flags:", ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in flags.items()))
    variant = full_stage2_variant()
    chosen = full_stage2(variant)
    print(
        f"native bfloat16: {'yes' if native_bfloat16() else 'no'}; the full profile trains the "
        f"{variant} U-Net {chosen.unet.widths} in {chosen.unet.dtype}"
    )
    figures = {
        "batch": BATCH,
        "crop": CROP,
        "ms_per_step": {label: statistics.median(t) for label, (_, _, t) in runs.items()},
        "rounds_ms": {label: t for label, (_, _, t) in runs.items()},
        "cpu_flags": flags,
        "native_bfloat16": native_bfloat16(),
        "profile_choice": {
            "variant": variant,
            "unet_widths": chosen.unet.widths,
            "unet_dtype": chosen.unet.dtype,
        },
    }
    save_json("speed.unet_dtype", figures, args)


if __name__ == "__main__":
    main()
