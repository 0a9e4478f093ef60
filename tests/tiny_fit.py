"""A series configuration whose fit takes seconds, and the tiny dataset it fits, shared by the
tests of the command line and of the Python API."""

import dataclasses

from data_synth import SynthConfig
from nerffeat_lite.config import preset
from nerffeat_lite.stage1.train import Stage1Config
from nerffeat_lite.stage2.config import FeatureFieldConfig, Stage2Config, UNetConfig

TINY_DATA = SynthConfig(
    objects=("gadget",), train_views=10, test_views=3, occluded_test_views=1, width=64, height=48
)
"""The gadget at 64 x 48: 10 training views, 3 test views (1 occluded)."""

# lr_grid=0.3: in so few steps the default rate leaves some views without a surface pixel.
TINY_FIT = dataclasses.replace(
    preset("quick"),
    stage1=Stage1Config(
        crop_size=24,
        steps=40,
        rays_per_step=256,
        n_samples=24,
        coarse_resolution=16,
        grid_resolution=24,
        upsample_at=0.5,
        lr_grid=0.3,
    ),
    stage2=Stage2Config(
        crop_size=24,
        steps=5,
        batch_images=4,
        positives_per_image=32,
        negatives=64,
        unet=UNetConfig(widths=(4, 8)),
        feature_field=FeatureFieldConfig(width=16),
        warmup_steps=2,
        surface_samples=24,
        backgrounds=4,
    ),
)
