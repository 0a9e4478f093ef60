"""Shared fixtures: a tiny series configuration whose whole pipeline trains in seconds."""

import pytest

from data_synth import SynthConfig
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import SeriesConfig
from nerffeat_lite.stage1.train import Stage1Config
from nerffeat_lite.stage2.augment import AugmentConfig
from nerffeat_lite.stage2.config import FeatureFieldConfig, Stage2Config, UNetConfig


@pytest.fixture(scope="session")
def tiny_series(tmp_path_factory):
    """``(config, cache_dir, root)``: gadget and brick at 64x48, 12 train and 4 test views (1
    occluded), 20 px crops; the dataset ``root`` is generated into ``cache_dir`` (set that as
    ``NERFFEAT_CACHE`` to run cached code paths on it)."""
    config = SeriesConfig(
        profile="tiny",
        data=SynthConfig(
            objects=("gadget", "brick"),
            train_views=12,
            test_views=4,
            occluded_test_views=1,
            width=64,
            height=48,
        ),
        stage1=Stage1Config(
            crop_size=20,
            steps=120,
            rays_per_step=384,
            n_samples=20,
            coarse_resolution=16,
            grid_resolution=20,
            upsample_at=0.5,
        ),
        stage2=Stage2Config(
            crop_size=20,
            steps=30,
            batch_images=4,
            positives_per_image=32,
            negatives=64,
            # 20 px crops: too small to run the U-Net at half resolution
            unet=UNetConfig(widths=(4, 8), stem_stride=1),
            feature_field=FeatureFieldConfig(width=16),
            warmup_steps=5,
            surface_samples=20,
            backgrounds=4,
            augment=AugmentConfig(erase_p=0.2, shift_out_p=0.2),
        ),
    )
    cache = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("NERFFEAT_CACHE", str(cache))
        root = synthetic_dataset(config.data, progress=False)
    return config, cache, root
