"""The whole method as one API: fit a run on a BOP train split, save and load it, predict poses.

A `Run` is what the two stages leave behind: the stage-2 model (with its frozen stage-1 NeRF),
the feature cloud of the training views' surface points, and the inference settings. The
command line, the experiments, the notebooks and the benchmarks all build runs here::

    run = nerffeat_lite.fit("data/synth", obj_id=1)        # stage 1, stage 2, feature cloud
    run.save("runs/gadget")
    run = nerffeat_lite.load_run("runs/gadget")
    prediction = run.predict(rgb, K)                        # pose (4, 4) in mm, or None
    rows = list(run.predict_split("data/synth", "test"))   # BOP result rows (PoseEstimate)
"""

from __future__ import annotations

import datetime
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from nerffeat_lite.bop import (
    BopDataset,
    BopError,
    BopFrame,
    PoseEstimate,
    load_depth,
    load_mask,
    load_rgb,
)
from nerffeat_lite.bop import validate as validate_frames
from nerffeat_lite.bop.visible_masks import with_visible_masks
from nerffeat_lite.config import SeriesConfig, preset
from nerffeat_lite.inference.config import InferenceConfig
from nerffeat_lite.inference.estimator import PoseEstimator
from nerffeat_lite.run_folder import read_run_folder, write_run_folder
from nerffeat_lite.stage1.train import Stage1Model, fit_stage1
from nerffeat_lite.stage2.artifacts import stage2_model
from nerffeat_lite.stage2.evaluate import FeatureCloud, feature_cloud
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.stage2.train import Stage2Model, fit_stage2
from nerffeat_lite.stage2.unet import UNet
from nerffeat_lite.views import PosedViews, load_views

__all__ = ["Prediction", "Run", "fit", "fit_views", "load_run", "run_from_model"]

DEVICES = ("cpu",)
"""Devices the models run on in this version."""


@dataclass(frozen=True)
class Prediction:
    """The pose of the object in one image.

    Attributes:
        pose: ``(4, 4)`` object-to-camera pose (mm), or None when no pose was found (no mask,
            too few matches, or PnP failed).
        score: PnP's inlier count (0 without a pose); higher is more confident.
        seconds: time per step (``mask``, ``cnn``, ``matching``, ``pnp``, ``rematch``,
            ``silhouette``, ``hypotheses``, ``depth``, ``total``).
    """

    pose: np.ndarray | None
    score: float
    seconds: dict[str, float]


@dataclass
class Run:
    """A fitted object: the stage-2 model with its stage 1, the feature cloud, the settings.

    Attributes:
        model: the stage-2 model; ``model.stage1`` is the frozen NeRF.
        cloud: the feature cloud (normalised frame) that pixels are matched to.
        inference: the settings `predict` uses.
        obj_id: the object's BOP id.
        info: a description of the run (``profile``, ``seed``, ``dataset``, ``train_views``,
            ``seconds`` per phase, ``created``, ...), written to ``run.json`` by `save`.
    """

    model: Stage2Model
    cloud: FeatureCloud
    inference: InferenceConfig
    obj_id: int
    info: dict = field(default_factory=dict)

    @cached_property
    def estimator(self) -> PoseEstimator:
        """The pose estimator of this run (built once; it searches the cloud for a symmetry)."""
        return PoseEstimator(self.model, self.cloud, self.inference)

    def predict(
        self,
        image: np.ndarray,
        K: np.ndarray,
        mask: np.ndarray | None = None,
        depth: np.ndarray | None = None,
    ) -> Prediction:
        """The object's pose in one image.

        Args:
            image: ``(H, W, 3)`` uint8 RGB image.
            K: ``(3, 3)`` intrinsics.
            mask: ``(H, W)`` bool object mask, or None to predict it with the mask head.
            depth: ``(H, W)`` sensor depth in mm (0 = unknown), for the RGB-D correction.
        """
        result = self.estimator.predict(image, K, mask=mask, depth_mm=depth)
        pose = result.pose if result.success else None
        return Prediction(pose=pose, score=result.score, seconds=result.seconds)

    def split_frames(
        self,
        dataset_dir: str | Path,
        split: str = "test",
        scene_ids: Sequence[int] | None = None,
        mask: str = "predicted",
        depth: bool = False,
    ) -> list[BopFrame]:
        """The frames of a split's scenes that `predict_frames` reads, every file checked.

        Reads ``scene_camera.json`` and decodes the rgb (with ``depth``: depth; with ``mask=
        "gt"``: each image's one visible mask) of every image; never ``scene_gt*.json``.

        Raises:
            BopError: for a missing or malformed input file, or a split with no images.
        """
        if mask not in ("predicted", "gt"):
            raise ValueError(f"mask must be 'predicted' or 'gt', got {mask!r}")
        require = ("rgb", "depth") if depth else ("rgb",)
        dataset = BopDataset(dataset_dir, split, read_gt=False)
        frames = dataset.frames(obj_id=self.obj_id, scene_ids=scene_ids, require=require)
        if not frames:
            raise BopError(dataset.split_dir, "no images in scene_camera.json of the chosen scenes")
        if mask == "gt":
            frames = with_visible_masks(frames)
            require += ("mask_visib",)
        validate_frames(frames, require=require)
        return frames

    def predict_frames(
        self,
        frames: Sequence[BopFrame],
        mask: str = "predicted",
        depth: bool = False,
        progress: bool = True,
    ) -> Iterator[PoseEstimate]:
        """BOP result rows: one `PoseEstimate` (t in mm, time in seconds) per frame that got a
        pose, with the mask head's masks or (``mask="gt"``) the frames' visible masks, and
        with ``depth`` the RGB-D correction."""
        for frame in tqdm(frames, desc="predict", unit="image", disable=not progress):
            prediction = self.predict(
                load_rgb(frame.rgb_path),
                frame.K,
                mask=load_mask(frame.mask_visib_path) if mask == "gt" else None,
                depth=load_depth(frame.depth_path, frame.depth_scale) if depth else None,
            )
            if prediction.pose is not None:
                yield PoseEstimate(
                    scene_id=frame.scene_id,
                    im_id=frame.im_id,
                    obj_id=self.obj_id,
                    score=prediction.score,
                    R=prediction.pose[:3, :3],
                    t=prediction.pose[:3, 3],
                    time=prediction.seconds["total"],
                )

    def predict_split(
        self,
        dataset_dir: str | Path,
        split: str = "test",
        scene_ids: Sequence[int] | None = None,
        mask: str = "predicted",
        depth: bool = False,
        progress: bool = True,
    ) -> Iterator[PoseEstimate]:
        """BOP result rows for every image of a split's scenes (`split_frames`, then
        `predict_frames`); every input file is checked before the first pose."""
        frames = self.split_frames(dataset_dir, split, scene_ids, mask, depth)
        return self.predict_frames(frames, mask, depth, progress)

    def save(self, folder: str | Path) -> Path:
        """Write the run folder (``stage1.pt``, ``stage2.pt``, ``cloud.pt``, ``run.json`` last).

        Raises:
            FileProblem: when ``folder`` exists and holds other files, or is not writable.
        """
        info = {**self.info, "obj_id": self.obj_id}
        return write_run_folder(folder, self.model, self.cloud.points, self.inference, info)


def _check_device(device: str) -> None:
    if device not in DEVICES:
        raise ValueError(f"device must be one of {DEVICES} in this version, got {device!r}")


def run_from_model(
    model: Stage2Model,
    views: PosedViews,
    config: SeriesConfig,
    obj_id: int,
    info: dict | None = None,
) -> Run:
    """The run of a trained stage-2 model: the feature cloud of ``views``' surface points.

    Args:
        model: trained stage-2 model.
        views: its training views (the cloud is made of their surface points).
        config: settings (``stage2.surface_samples``, ``inference``).
        obj_id: the object's id.
        info: the run's description.
    """
    surfaces = surface_maps(model.stage1, views, config.stage2.surface_samples)
    cloud = feature_cloud(model, surfaces, spacing=config.inference.cloud_spacing)
    return Run(model, cloud, config.inference, obj_id, dict(info or {}))


def fit_views(
    stage1_views: PosedViews,
    stage2_views: PosedViews,
    config: SeriesConfig,
    obj_id: int,
    seed: int = 0,
    progress: bool = True,
    stage1: Stage1Model | None = None,
    initial_cnn: UNet | None = None,
) -> Run:
    """Stage 1, the surface points, stage 2 and the feature cloud on given views.

    Args:
        stage1_views: segmented crops at ``config.stage1.crop_size`` (stage 1 trains on them).
        stage2_views: unsegmented crops at ``config.stage2.crop_size`` of the same images.
        config: settings.
        obj_id: the object's id.
        seed: the seed of both stages.
        progress: show progress bars.
        stage1: a trained stage-1 model to start from (then ``stage1_views`` is not used).
        initial_cnn: a U-Net whose weights stage 2 starts from (same architecture).
    """
    seconds: dict[str, float] = {}
    clock = time.perf_counter()
    if stage1 is None:
        stage1 = fit_stage1(stage1_views, config.stage1, seed=seed, progress=progress)
    seconds["stage1"], clock = time.perf_counter() - clock, time.perf_counter()
    surfaces = surface_maps(stage1, stage2_views, config.stage2.surface_samples)
    seconds["surfaces"], clock = time.perf_counter() - clock, time.perf_counter()
    model = fit_stage2(
        stage1,
        stage2_views,
        config.stage2,
        seed=seed,
        progress=progress,
        surfaces=surfaces,
        initial_cnn=initial_cnn,
    )
    cloud = feature_cloud(model, surfaces, spacing=config.inference.cloud_spacing)
    seconds["stage2"] = time.perf_counter() - clock
    info = {"seed": seed, "train_views": len(stage2_views), "seconds": seconds}
    return Run(model, cloud, config.inference, obj_id, info)


def fit(
    dataset_dir: str | Path,
    obj_id: int,
    config: SeriesConfig | None = None,
    seed: int = 0,
    device: str = "cpu",
    progress: bool = True,
    cache: bool = False,
) -> Run:
    """Fit both stages on a BOP dataset's train split (weak labels only; ``models/`` is not read).

    Reads the train split's rgb, mask_visib, ``scene_camera.json`` and ``scene_gt.json`` (whose
    poses become poses relative to the first view); every image is checked before training.

    Args:
        dataset_dir: BOP dataset folder.
        obj_id: the object to fit.
        config: settings; default the ``full`` preset.
        seed: the seed of both stages.
        device: ``"cpu"`` (the only device in this version).
        progress: show progress bars.
        cache: read the stage models from the on-disk cache (`nerffeat_lite.cache`), training
            and caching those that are missing (``info["cached"]`` says which); the notebooks
            and experiments use it.

    Raises:
        BopError: for a missing or malformed input file or an obj_id without training views.
    """
    _check_device(device)
    config = config or preset("full")
    start = time.perf_counter()
    BopDataset(dataset_dir, "train").frames(obj_id=obj_id)  # cheap checks first
    stage2_views = load_views(dataset_dir, obj_id, config.stage2.crop_size, segment=False)
    stage1_views = None
    if not cache:
        stage1_views = load_views(dataset_dir, obj_id, config.stage1.crop_size, segment=True)
    loading = time.perf_counter() - start
    if cache:
        model, cached = stage2_model(
            dataset_dir, obj_id, config.stage1, config.stage2, seed=seed, progress=progress
        )
        info = {"seed": seed, "train_views": len(stage2_views), "cached": cached}
        run = run_from_model(model, stage2_views, config, obj_id, info)
    else:
        run = fit_views(stage1_views, stage2_views, config, obj_id, seed=seed, progress=progress)
    run.info.update(
        profile=config.profile,
        dataset=str(Path(dataset_dir).resolve()),
        device=device,
        cloud_points=int(run.cloud.points.shape[0]),
        created=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    )
    seconds = run.info.setdefault("seconds", {})
    seconds.update(load=loading, total=time.perf_counter() - start)
    return run


def load_run(folder: str | Path) -> Run:
    """Read a run folder written by `Run.save`.

    Raises:
        FileProblem: when ``folder`` is not a run folder or one of its files is malformed.
    """
    model, points, inference, info = read_run_folder(folder)
    cloud = FeatureCloud(points, model.feature_field(points).detach())
    return Run(model, cloud, inference, int(info["obj_id"]), info)
