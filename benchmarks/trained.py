"""The full-profile models of one object and their feature cloud, shared by the benchmarks."""

from data_synth import make_object
from nerffeat_lite.cache import synthetic_dataset
from nerffeat_lite.config import SeriesConfig
from nerffeat_lite.stage2.artifacts import stage2_model
from nerffeat_lite.stage2.evaluate import FeatureCloud, feature_cloud
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.stage2.train import Stage2Model
from nerffeat_lite.views import load_views


def model_and_cloud(config: SeriesConfig, name: str) -> tuple[str, int, Stage2Model, FeatureCloud]:
    """Dataset root, obj_id, the cached (or newly trained) stage-2 model of ``config.seed`` and the
    feature cloud of its 60 training views, as notebook 04 builds them."""
    root = synthetic_dataset(config.data)
    obj_id = make_object(name).obj_id
    model, _ = stage2_model(root, obj_id, config.stage1, config.stage2, seed=config.seed)
    views = load_views(root, obj_id, config.stage2.crop_size, segment=False)
    surfaces = surface_maps(model.stage1, views, config.stage2.surface_samples)
    return root, obj_id, model, feature_cloud(model, surfaces, config.inference.cloud_spacing)
