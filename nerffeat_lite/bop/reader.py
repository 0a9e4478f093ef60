"""Reading a split of a BOP dataset into frames: cameras, poses and image paths.

A split (``<root>/train`` or ``<root>/test``) holds scene folders named by 6-digit ids::

    <root>/<split>/000001/
        scene_camera.json    {"0": {"cam_K": [9 numbers, row-major], "depth_scale": 0.1}, ...}
        scene_gt.json        {"0": [{"obj_id": 1, "cam_R_m2c": [9], "cam_t_m2c": [3 mm]}, ...]}
        scene_gt_info.json   {"0": [{"visib_fract": 0.93, ...}, ...]}          (optional)
        rgb/000000.png       (or .jpg)
        depth/000000.png     uint16, mm = value * depth_scale
        mask/000000_000000.png, mask_visib/000000_000000.png     {image}_{instance}, 0/255

With ground truth (fitting, evaluation) a frame is one ground-truth instance of an object in an
image; without it (prediction) a frame is one image and ``scene_gt*.json`` are never opened.

Only the JSON files are parsed and file existence checked; :func:`.validation.validate` decodes
the images up front. The loaders (:func:`load_rgb`, :func:`load_mask`, :func:`load_depth`) and the
evaluation-only model readers (:func:`load_models_info`, :func:`load_model_points`) are
re-exported here from :mod:`.images` and :mod:`.models`.
"""

from __future__ import annotations

import operator
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import fields
from .errors import BopError
from .images import load_depth, load_mask, load_rgb
from .jsonfile import read_json
from .models import ModelInfo, load_model_points, load_models_info

__all__ = [
    "KINDS",
    "BopDataset",
    "BopFrame",
    "ModelInfo",
    "load_depth",
    "load_mask",
    "load_model_points",
    "load_models_info",
    "load_rgb",
]

#: The image kinds a frame can point to, named after their folders.
KINDS = ("rgb", "depth", "mask", "mask_visib")

_MASK_KINDS = ("mask", "mask_visib")

#: The :class:`BopFrame` fields that only ground truth provides, as they are without it.
_NO_GT = dict.fromkeys(("gt_index", "T_m2c", "mask_path", "mask_visib_path", "visib_fract"))


@dataclass(frozen=True, eq=False)
class BopFrame:
    """One frame of a BOP split: an image, and with ground truth one object instance in it.

    Arrays are read-only. Equality is identity (arrays do not compare as booleans).

    Attributes:
        scene_id: Scene id (the 6-digit folder name as an int).
        im_id: Image id within the scene.
        obj_id: Object id: from ``scene_gt.json`` with ground truth, else as requested (or None).
        gt_index: Index of the instance in the image's ``scene_gt.json`` list (names the mask
            files), or None without ground truth.
        K: (3, 3) float64 intrinsics, pixels, OpenCV convention (``P = K [R | t]``).
        depth_scale: Millimetres per depth unit, or None when ``scene_camera.json`` has none.
        T_m2c: (4, 4) float64 model-to-camera pose, translation in mm, or None when ground truth
            was not read.
        rgb_path: The colour image (``.png`` or ``.jpg``). When neither exists and rgb was not
            required, the ``.png`` name.
        depth_path: The depth image, or None when it does not exist.
        mask_path: The full object mask, or None (absent, or no ground truth).
        mask_visib_path: The visible-part mask, or None (absent, or no ground truth).
        visib_fract: Visible fraction of the object from ``scene_gt_info.json``, or None.
    """

    scene_id: int
    im_id: int
    obj_id: int | None
    gt_index: int | None
    K: np.ndarray
    depth_scale: float | None
    T_m2c: np.ndarray | None
    rgb_path: Path
    depth_path: Path | None
    mask_path: Path | None
    mask_visib_path: Path | None
    visib_fract: float | None


def _read_only(array: np.ndarray) -> np.ndarray:
    """Mark ``array`` read-only and return it."""
    array.setflags(write=False)
    return array


def _images(path: Path) -> dict[int, object]:
    """Read a per-image JSON file (``{"<im_id>": value}``) into ``{im_id: value}``."""
    data = fields.mapping(path, read_json(path), "the file")
    return {fields.id_key(path, key, "image id"): value for key, value in data.items()}


def _read_cameras(path: Path) -> dict[int, tuple[np.ndarray, float | None]]:
    """Read ``scene_camera.json`` into ``{im_id: (K (3, 3) read-only, depth_scale or None)}``."""
    cameras = {}
    for im_id, value in _images(path).items():
        what = f"image {im_id}"
        value = fields.mapping(path, value, what)
        K = fields.camera_matrix(path, fields.entry(path, value, "cam_K", what), f"cam_K of {what}")
        depth_scale = None
        if "depth_scale" in value:
            depth_scale = fields.number(path, value["depth_scale"], f"depth_scale of {what}")
            if depth_scale <= 0:
                raise BopError(path, f"depth_scale of {what} must be positive, got {depth_scale}")
        cameras[im_id] = (_read_only(K), depth_scale)
    return cameras


def _read_gt(path: Path) -> dict[int, list[tuple[int, np.ndarray]]]:
    """Read ``scene_gt.json`` into ``{im_id: [(obj_id, T_m2c (4, 4) mm read-only), ...]}``."""
    gt = {}
    for im_id, value in _images(path).items():
        instances = []
        for index, item in enumerate(fields.sequence(path, value, f"image {im_id}")):
            what = f"image {im_id}, instance {index}"
            item = fields.mapping(path, item, what)
            obj_id = fields.integer(
                path, fields.entry(path, item, "obj_id", what), f"obj_id of {what}"
            )
            T = np.eye(4)
            T[:3, :3] = fields.rotation(
                path, fields.entry(path, item, "cam_R_m2c", what), f"cam_R_m2c of {what}"
            )
            T[:3, 3] = fields.numbers(
                path, fields.entry(path, item, "cam_t_m2c", what), 3, f"cam_t_m2c of {what}"
            )
            instances.append((obj_id, _read_only(T)))
        gt[im_id] = instances
    return gt


def _read_visib(path: Path, gt: dict[int, list[tuple[int, np.ndarray]]]) -> dict[int, list[float]]:
    """Read the ``visib_fract`` of every instance of ``gt`` from ``scene_gt_info.json``."""
    info = _images(path)
    visib = {}
    for im_id, instances in gt.items():
        if im_id not in info:
            raise BopError(path, f"image {im_id} of scene_gt.json has no entry")
        items = fields.sequence(path, info[im_id], f"image {im_id}")
        if len(items) != len(instances):
            raise BopError(
                path,
                f"image {im_id} has {len(items)} instances but scene_gt.json has {len(instances)}",
            )
        fractions = []
        for index, item in enumerate(items):
            what = f"image {im_id}, instance {index}"
            item = fields.mapping(path, item, what)
            fraction = fields.number(
                path, fields.entry(path, item, "visib_fract", what), f"visib_fract of {what}"
            )
            if not 0.0 <= fraction <= 1.0:
                raise BopError(path, f"visib_fract of {what} must be in [0, 1], got {fraction}")
            fractions.append(fraction)
        visib[im_id] = fractions
    return visib


class _SceneFiles:
    """The image files of one scene, listed once per folder, looked up by name."""

    def __init__(self, scene_dir: Path, require: Sequence[str]) -> None:
        self.scene_dir = scene_dir
        self.require = require
        self.names: dict[str, frozenset[str]] = {}
        for kind in KINDS:
            folder = scene_dir / kind
            if folder.is_dir():
                self.names[kind] = frozenset(entry.name for entry in os.scandir(folder))
            elif kind in require:
                raise BopError(folder, "missing folder")
            else:
                self.names[kind] = frozenset()

    def find(self, kind: str, name: str) -> Path | None:
        """Return ``<scene>/<kind>/<name>`` if it exists, else None (BopError if required)."""
        if name in self.names[kind]:
            return self.scene_dir / kind / name
        if kind in self.require:
            raise BopError(self.scene_dir / kind / name, "missing file")
        return None

    def rgb(self, im_id: int) -> Path:
        """Return the ``.png`` or ``.jpg`` rgb image of ``im_id`` (``.png`` if neither exists)."""
        for suffix in (".png", ".jpg"):
            if f"{im_id:06d}{suffix}" in self.names["rgb"]:
                return self.scene_dir / "rgb" / f"{im_id:06d}{suffix}"
        path = self.scene_dir / "rgb" / f"{im_id:06d}.png"
        if "rgb" in self.require:
            raise BopError(path, "missing file (no .png or .jpg)")
        return path


def _required(require: Sequence[str] | None, with_gt: bool) -> tuple[str, ...]:
    """Check ``require`` and resolve its default: rgb and mask_visib with ground truth, else rgb."""
    if require is None:
        return ("rgb", "mask_visib") if with_gt else ("rgb",)
    if isinstance(require, str):
        raise ValueError(f"require must be a sequence of kinds, got the string {require!r}")
    unknown = sorted(set(require) - set(KINDS))
    if unknown:
        raise ValueError(f"unknown image kinds {unknown} in require, expected some of {KINDS}")
    if not with_gt and set(require) & set(_MASK_KINDS):
        raise ValueError(
            "masks cannot be required without ground truth: mask files are named by the "
            "instance index in scene_gt.json"
        )
    return tuple(require)


class BopDataset:
    """One split of a BOP dataset on disk, read on demand.

    Args:
        root: The dataset folder (holding ``train/``, ``test/``, ``models/``).
        split: The split folder name, e.g. ``"train"``, ``"test"``.
        read_gt: Read ``scene_gt.json`` (and ``scene_gt_info.json``). False for prediction: then
            no ``scene_gt*.json`` file is ever opened.

    Attributes:
        root: The dataset folder.
        split: The split name.
        split_dir: ``root / split``.
        read_gt: Whether ground truth is read.

    Raises:
        BopError: If ``root`` or ``root/split`` is not a folder, or the split has no scene folders.

    Example:
        >>> dataset = BopDataset("data/lm", "test", read_gt=False)  # doctest: +SKIP
        >>> frames = dataset.frames(obj_id=1, require=("rgb", "depth"))  # doctest: +SKIP
    """

    def __init__(self, root: str | os.PathLike[str], split: str = "train", *, read_gt: bool = True):
        self.root = Path(root)
        self.split = split
        self.split_dir = self.root / split
        self.read_gt = read_gt
        for folder in (self.root, self.split_dir):
            if not folder.is_dir():
                raise BopError(folder, "missing folder")
        self._scene_ids = sorted(
            int(entry.name)
            for entry in os.scandir(self.split_dir)
            if entry.is_dir()
            and len(entry.name) == 6
            and entry.name.isascii()
            and entry.name.isdigit()
        )
        if not self._scene_ids:
            raise BopError(self.split_dir, "no scene folders (6-digit names)")

    def __repr__(self) -> str:
        return f"BopDataset({str(self.root)!r}, {self.split!r}, read_gt={self.read_gt})"

    @property
    def scene_ids(self) -> list[int]:
        """Sorted scene ids of the split (from the 6-digit folder names)."""
        return list(self._scene_ids)

    def frames(
        self,
        obj_id: int | None = None,
        scene_ids: Iterable[int] | None = None,
        *,
        require: Sequence[str] | None = None,
    ) -> list[BopFrame]:
        """List the frames of the split, in (scene, image, instance) order.

        With ground truth: one frame per instance of ``obj_id`` (of every object if None) in
        ``scene_gt.json``, with its pose, mask paths and ``visib_fract`` (from
        ``scene_gt_info.json`` when that file exists). Without: one frame per image of
        ``scene_camera.json``, with ``obj_id`` as given and no pose or masks.

        Only the JSON files are parsed and file existence checked;
        :func:`.validation.validate` decodes the images.

        Args:
            obj_id: Keep only this object (with ground truth), or the object id to put in every
                frame (without).
            scene_ids: Scenes to read (all if None).
            require: Image kinds (of :data:`KINDS`) that must exist for every frame. None means
                ``("rgb", "mask_visib")`` with ground truth and ``("rgb",)`` without. Requiring
                ``"depth"`` also requires ``depth_scale``.

        Returns:
            The frames.

        Raises:
            BopError: For a missing folder or file, malformed JSON, missing keys, values of the
                wrong length, a singular or non-finite K, a non-finite pose or a rotation that is
                not one, an image of scene_gt.json without a camera entry, a requested scene that
                does not exist, or (with ground truth) an ``obj_id`` that occurs in no selected
                scene.
            ValueError: For an unknown kind in ``require``, or masks required without ground truth.
        """
        require = _required(require, self.read_gt)
        obj_id = None if obj_id is None else operator.index(obj_id)
        scenes = self._select(scene_ids)
        frames = []
        for scene_id in scenes:
            frames += self._scene_frames(scene_id, obj_id, require)
        if self.read_gt and obj_id is not None and not frames:
            listed = ", ".join(map(str, scenes))
            raise BopError(
                self.split_dir,
                f"obj_id {obj_id} does not occur in scene_gt.json of scenes {listed}",
            )
        return frames

    def _select(self, scene_ids: Iterable[int] | None) -> list[int]:
        """Check the requested scene ids; return them sorted without repeats (all if None)."""
        if scene_ids is None:
            return self.scene_ids
        selected = sorted({operator.index(scene_id) for scene_id in scene_ids})
        missing = [scene_id for scene_id in selected if scene_id not in self._scene_ids]
        if missing:
            available = ", ".join(map(str, self._scene_ids))
            raise BopError(
                self.split_dir,
                f"scenes {', '.join(map(str, missing))} do not exist (available: {available})",
            )
        return selected

    def _scene_frames(
        self, scene_id: int, obj_id: int | None, require: Sequence[str]
    ) -> list[BopFrame]:
        """The frames of one scene (see :meth:`frames`)."""
        scene_dir = self.split_dir / f"{scene_id:06d}"
        camera_path = scene_dir / "scene_camera.json"
        cameras = _read_cameras(camera_path)
        files = _SceneFiles(scene_dir, require)
        if self.read_gt:
            gt = _read_gt(scene_dir / "scene_gt.json")
            info_path = scene_dir / "scene_gt_info.json"
            visib = _read_visib(info_path, gt) if info_path.is_file() else None
            image_ids = sorted(gt)
        else:
            image_ids = sorted(cameras)
        frames = []
        for im_id in image_ids:
            if not self.read_gt:
                image = _image_fields(files, cameras, camera_path, scene_id, im_id, require)
                frames.append(BopFrame(**image, obj_id=obj_id, **_NO_GT))
                continue
            selected = [
                (gt_index, gt_obj_id, T_m2c)
                for gt_index, (gt_obj_id, T_m2c) in enumerate(gt[im_id])
                if obj_id is None or gt_obj_id == obj_id
            ]
            if selected:
                image = _image_fields(files, cameras, camera_path, scene_id, im_id, require)
            for gt_index, gt_obj_id, T_m2c in selected:
                name = f"{im_id:06d}_{gt_index:06d}.png"
                frames.append(
                    BopFrame(
                        **image,
                        obj_id=gt_obj_id,
                        gt_index=gt_index,
                        T_m2c=T_m2c,
                        mask_path=files.find("mask", name),
                        mask_visib_path=files.find("mask_visib", name),
                        visib_fract=None if visib is None else visib[im_id][gt_index],
                    )
                )
        return frames


def _image_fields(
    files: _SceneFiles,
    cameras: dict[int, tuple[np.ndarray, float | None]],
    camera_path: Path,
    scene_id: int,
    im_id: int,
    require: Sequence[str],
) -> dict[str, object]:
    """The :class:`BopFrame` fields shared by every instance of one image."""
    if im_id not in cameras:
        raise BopError(camera_path, f"image {im_id} of scene_gt.json has no entry")
    K, depth_scale = cameras[im_id]
    if "depth" in require and depth_scale is None:
        raise BopError(camera_path, f"image {im_id} has no depth_scale")
    return {
        "scene_id": scene_id,
        "im_id": im_id,
        "K": K,
        "depth_scale": depth_scale,
        "rgb_path": files.rgb(im_id),
        "depth_path": files.find("depth", f"{im_id:06d}.png"),
    }
