"""A tiny BOP dataset writer for the tests (numpy + cv2 + json), and error assertions.

The writer draws every value from a seeded generator and returns the ground truth it wrote, so
tests compare what the reader returns against what was put on disk. Helpers reach the tests as
fixtures (``make_bop``, ``bop``, ``edit_json``, ``assert_bop_error``), so no test imports this file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nerffeat_lite.bop import BopError

# scene id -> image id -> object ids of its instances (in scene_gt.json order)
SCENES = {1: {0: [1, 2], 1: [1], 3: [2, 1]}, 2: {0: [2], 2: [1, 2]}}
DEPTH_SCALES = {1: 0.1, 2: 1.0}


@dataclass
class Instance:
    """The ground truth written for one instance."""

    obj_id: int
    T_m2c: np.ndarray
    mask: np.ndarray
    mask_visib: np.ndarray
    visib_fract: float


@dataclass
class Image:
    """The ground truth written for one image."""

    K: np.ndarray
    depth_scale: float
    rgb: np.ndarray
    depth_raw: np.ndarray
    instances: list[Instance] = field(default_factory=list)


@dataclass
class WrittenDataset:
    """A dataset on disk and what was written into it."""

    root: Path
    split: str
    images: dict[tuple[int, int], Image]

    def scene_dir(self, scene_id: int) -> Path:
        return self.root / self.split / f"{scene_id:06d}"

    def expected_frames(self, obj_id: int | None = None) -> list[tuple[int, int, int]]:
        """(scene, image, instance) of the instances of ``obj_id`` (all if None), sorted."""
        return sorted(
            (scene_id, im_id, gt_index)
            for (scene_id, im_id), image in self.images.items()
            for gt_index, instance in enumerate(image.instances)
            if obj_id is None or instance.obj_id == obj_id
        )


def _write_json(path: Path, data: object) -> None:
    path.write_text(json.dumps(data, indent=1), encoding="utf-8")


def _smooth_rgb(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """A smooth colour image (survives JPEG with small error)."""
    y, x = np.mgrid[0:height, 0:width]
    base = rng.uniform(40, 200, size=3)
    slope = rng.uniform(-1.5, 1.5, size=(2, 3))
    rgb = base + x[..., None] * slope[0] + y[..., None] * slope[1]
    return np.clip(rgb, 0, 255).astype(np.uint8)


def write_bop(
    root: Path,
    *,
    split: str = "train",
    height: int = 24,
    width: int = 32,
    rgb_ext: str = ".png",
    seed: int = 0,
) -> WrittenDataset:
    """Write a tiny BOP split: scenes and instances as in :data:`SCENES`.

    Args:
        root: Dataset folder to create.
        split: Split folder name.
        height: Image height, pixels.
        width: Image width, pixels.
        rgb_ext: ``".png"`` or ``".jpg"``.
        seed: Seed of every drawn value.

    Returns:
        What was written.
    """
    rng = np.random.default_rng(seed)
    images = {}
    for scene_id, scene in SCENES.items():
        scene_dir = root / split / f"{scene_id:06d}"
        for kind in ("rgb", "depth", "mask", "mask_visib"):
            (scene_dir / kind).mkdir(parents=True)
        cameras, gts, infos = {}, {}, {}
        for im_id, obj_ids in scene.items():
            K = np.array(
                [
                    [rng.uniform(20, 40), 0.0, rng.uniform(10, 20)],
                    [0.0, rng.uniform(20, 40), rng.uniform(8, 16)],
                    [0.0, 0.0, 1.0],
                ]
            )
            image = Image(
                K=K,
                depth_scale=DEPTH_SCALES[scene_id],
                rgb=_smooth_rgb(rng, height, width),
                depth_raw=rng.integers(0, 65535, size=(height, width), dtype=np.uint16),
            )
            name = f"{im_id:06d}"
            bgr = cv2.cvtColor(image.rgb, cv2.COLOR_RGB2BGR)
            assert cv2.imwrite(str(scene_dir / "rgb" / f"{name}{rgb_ext}"), bgr)
            assert cv2.imwrite(str(scene_dir / "depth" / f"{name}.png"), image.depth_raw)
            cameras[str(im_id)] = {"cam_K": K.ravel().tolist(), "depth_scale": image.depth_scale}
            gts[str(im_id)], infos[str(im_id)] = [], []
            for gt_index, obj_id in enumerate(obj_ids):
                T = np.eye(4)
                T[:3, :3] = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
                T[:3, 3] = rng.uniform([-50, -50, 300], [50, 50, 900])
                mask = rng.random((height, width)) < 0.5
                instance = Instance(
                    obj_id=obj_id,
                    T_m2c=T,
                    mask=mask,
                    mask_visib=mask & (rng.random((height, width)) < 0.7),
                    visib_fract=float(rng.uniform(0, 1)),
                )
                image.instances.append(instance)
                mask_name = f"{name}_{gt_index:06d}.png"
                for kind in ("mask", "mask_visib"):
                    values = getattr(instance, kind).astype(np.uint8) * 255
                    assert cv2.imwrite(str(scene_dir / kind / mask_name), values)
                gts[str(im_id)].append(
                    {
                        "cam_R_m2c": T[:3, :3].ravel().tolist(),
                        "cam_t_m2c": T[:3, 3].tolist(),
                        "obj_id": obj_id,
                    }
                )
                infos[str(im_id)].append(
                    {"bbox_obj": [0, 0, width, height], "visib_fract": instance.visib_fract}
                )
            images[scene_id, im_id] = image
        _write_json(scene_dir / "scene_camera.json", cameras)
        _write_json(scene_dir / "scene_gt.json", gts)
        _write_json(scene_dir / "scene_gt_info.json", infos)
    return WrittenDataset(root, split, images)


def _edit_json(path: Path, edit) -> None:
    """Load a JSON file, apply ``edit(data)`` in place, write it back."""
    data = json.loads(path.read_text(encoding="utf-8"))
    edit(data)
    path.write_text(json.dumps(data), encoding="utf-8")


def _assert_bop_error(error: pytest.ExceptionInfo[BopError], path: Path, *words: str) -> None:
    """Assert a BopError names ``path``, is one line, and mentions every word."""
    assert error.type is BopError
    message = str(error.value)
    assert Path(error.value.path) == path
    assert message == f"{path}: {error.value.problem}"
    assert "\n" not in message
    for word in words:
        assert word in error.value.problem, (word, message)


@pytest.fixture
def make_bop():
    """The dataset writer :func:`write_bop`."""
    return write_bop


@pytest.fixture
def bop(tmp_path: Path) -> WrittenDataset:
    """A tiny train split (32x24 PNG images) under ``tmp_path / "ds"``."""
    return write_bop(tmp_path / "ds")


@pytest.fixture
def edit_json():
    """``edit_json(path, edit)``: apply ``edit(data)`` to a JSON file in place."""
    return _edit_json


@pytest.fixture
def assert_bop_error():
    """``assert_bop_error(excinfo, path, *words)``: one line, names ``path``, has the words."""
    return _assert_bop_error
