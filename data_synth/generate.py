"""Generate a complete synthetic BOP dataset: every object, a train and a test scene each.

Randomness: each image draws from its own generator, seeded by
``SeedSequence(seed, spawn_key=(obj_id, split, im_id))``. The same seed therefore gives
byte-identical files, and an image does not change when other objects are added or the number of
views changes (only whether a test image is occluded depends on the view counts).

Example:
    >>> import tempfile, pathlib
    >>> config = SynthConfig(objects=("brick",), train_views=2, test_views=1,
    ...                      occluded_test_views=0, width=64, height=48)
    >>> out = generate_dataset(pathlib.Path(tempfile.mkdtemp()) / "ds", config, progress=False)
    >>> sorted(p.name for p in out.iterdir())
    ['camera.json', 'models', 'test', 'train']
"""

from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from data_synth.backgrounds import place_occluder, random_background
from data_synth.bop_writer import (
    atomic_directory,
    gt_info,
    write_camera,
    write_frame,
    write_models,
    write_scene_json,
)
from data_synth.compose import BACKGROUND_OFFSET_MM, Frame, compose
from data_synth.config import SynthConfig
from data_synth.objects import SynthObject, make_object
from data_synth.renderer import render
from data_synth.views import intrinsics, sample_pose

SPLITS = ("train", "test")


def view_rng(seed: int, obj_id: int, split: str, im_id: int) -> np.random.Generator:
    """The generator of one image, independent of every other image's."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    sequence = np.random.SeedSequence(seed, spawn_key=(obj_id, SPLITS.index(split), im_id))
    return np.random.default_rng(sequence)


def make_frame(
    obj: SynthObject,
    K: np.ndarray,
    width: int,
    height: int,
    rng: np.random.Generator,
    occluded: bool,
) -> tuple[np.ndarray, Frame]:
    """Draw a pose, render the object, add a background and optionally an occluder.

    Args:
        obj: The object.
        K: Intrinsics, shape ``(3, 3)``.
        width: Image width in pixels.
        height: Image height in pixels.
        rng: The image's generator; draws happen in the order pose, background, occluder.
        occluded: Whether a flat occluder hides 30-50 % of the object.

    Returns:
        The object-to-camera pose ``(4, 4)`` (mm) and the composited ``Frame``.
    """
    pose = sample_pose(rng, K, width, height, obj.radius_mm, obj.diameter_mm)
    view = render(obj, K, pose, width, height)
    background = random_background(rng, width, height)
    occluder = place_occluder(rng, view.mask, view.depth) if occluded else None
    frame = compose(view, background, pose[2, 3] + BACKGROUND_OFFSET_MM, occluder)
    return pose, frame


def generate_dataset(
    out_dir: str | Path,
    config: SynthConfig | None = None,
    progress: bool = True,
    overwrite: bool = False,
) -> Path:
    """Render and write the dataset described by ``config`` in the BOP layout.

    The dataset is built in a temporary sibling folder and moved to ``out_dir`` at the end, so an
    interrupted run leaves no half-written dataset behind.

    Args:
        out_dir: Folder to create.
        config: What to generate; ``SynthConfig()`` when omitted.
        progress: Show a progress bar over the images.
        overwrite: Replace ``out_dir`` if it is an earlier dataset or empty.

    Returns:
        ``out_dir`` as a ``Path``.

    Raises:
        FileExistsError: If ``out_dir`` exists and ``overwrite`` is false (or it is no dataset).
    """
    config = SynthConfig() if config is None else config
    if not isinstance(config, SynthConfig):
        raise TypeError(f"config must be a SynthConfig, got {type(config).__name__}")
    out_dir = Path(out_dir)
    width, height = config.width, config.height
    K = intrinsics(width, height)
    objects = [make_object(name) for name in config.objects]
    counts = {"train": config.train_views, "test": config.test_views}
    total = len(objects) * config.views_per_object

    with (
        atomic_directory(out_dir, overwrite=overwrite) as root,
        tqdm(total=total, desc="data_synth", unit="view", disable=not progress) as bar,
    ):
        write_camera(root, K, width, height)
        write_models(root, objects)
        for obj in objects:
            for split in SPLITS:
                bar.set_postfix_str(f"{obj.name} {split}")
                n_views = counts[split]
                first_occluded = (
                    n_views - config.occluded_test_views if split == "test" else n_views
                )
                scene_dir = root / split / f"{obj.obj_id:06d}"
                poses, infos = [], []
                for im_id in range(n_views):
                    rng = view_rng(config.seed, obj.obj_id, split, im_id)
                    pose, frame = make_frame(obj, K, width, height, rng, im_id >= first_occluded)
                    write_frame(scene_dir, im_id, frame)
                    poses.append(pose)
                    infos.append(gt_info(frame))
                    bar.update()
                write_scene_json(scene_dir, obj.obj_id, K, poses, infos)
    return out_dir
