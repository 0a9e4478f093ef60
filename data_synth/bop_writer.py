"""Write models, camera, images and ground truth in the BOP layout.

Layout (BOP toolkit conventions, ids zero-padded to six digits)::

    camera.json                           fx, fy, cx, cy, width, height, depth_scale
    models/obj_{obj:06d}.ply              mesh in mm with vertex colours from the albedo
    models/models_info.json               {"obj": {diameter, min_x..size_z, symmetries_*}}
    {split}/{scene:06d}/rgb/{im:06d}.png
    {split}/{scene:06d}/depth/{im:06d}.png          uint16, mm = value * depth_scale
    {split}/{scene:06d}/mask/{im:06d}_{gt:06d}.png  uint8 0/255, full silhouette
    {split}/{scene:06d}/mask_visib/{im:06d}_{gt:06d}.png  uint8 0/255, visible part
    {split}/{scene:06d}/scene_camera.json, scene_gt.json, scene_gt_info.json

2D boxes are ``[x, y, w, h]`` with ``w = x_max - x_min`` as in the BOP toolkit's
``calc_2d_bbox``, and ``[-1, -1, -1, -1]`` for an empty mask.
"""

import json
import secrets
import shutil
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from data_synth.compose import Frame
from data_synth.objects import SynthObject

DEPTH_SCALE = 0.1  # mm per depth-PNG unit
_UINT16_MAX = np.iinfo(np.uint16).max


def dump_json(path: Path, data: dict[int, object]) -> None:
    """Write ``data`` as BOP does: stringified int keys in order, one entry per line."""
    if not all(isinstance(key, int) for key in data):
        raise ValueError("BOP JSON files are keyed by ints")
    lines = [f'  "{key}": {json.dumps(data[key])}' for key in sorted(data)]
    Path(path).write_text("{\n" + ",\n".join(lines) + "\n}\n")


def _matrix_list(matrix: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(matrix, dtype=np.float64).ravel()]


def models_info(obj: SynthObject) -> dict:
    """BOP ``models_info`` entry of one object: diameter, box and symmetries (all in mm)."""
    vertices = obj.mesh.vertices
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    info = {"diameter": obj.diameter_mm}
    for axis, (lo, size) in zip("xyz", zip(low, high - low, strict=True), strict=True):
        info[f"min_{axis}"] = float(lo)
        info[f"size_{axis}"] = float(size)
    if obj.symmetries_discrete:
        info["symmetries_discrete"] = [_matrix_list(s) for s in obj.symmetries_discrete]
    if obj.symmetries_continuous:
        info["symmetries_continuous"] = [
            {"axis": [float(a) for a in s["axis"]], "offset": [float(o) for o in s["offset"]]}
            for s in obj.symmetries_continuous
        ]
    return info


def write_models(root: Path, objects: Sequence[SynthObject]) -> None:
    """Write ``models/obj_*.ply`` (vertex colours from the albedo) and ``models_info.json``."""
    models = Path(root) / "models"
    models.mkdir(parents=True, exist_ok=True)
    for obj in objects:
        mesh = obj.mesh.copy()
        colours = np.round(np.clip(obj.albedo_fn(mesh.vertices), 0.0, 1.0) * 255.0)
        alpha = np.full((len(colours), 1), 255.0)
        mesh.visual.vertex_colors = np.hstack([colours, alpha]).astype(np.uint8)
        (models / f"obj_{obj.obj_id:06d}.ply").write_bytes(mesh.export(file_type="ply"))
    dump_json(models / "models_info.json", {obj.obj_id: models_info(obj) for obj in objects})


def write_camera(
    root: Path, K: np.ndarray, width: int, height: int, depth_scale: float = DEPTH_SCALE
) -> None:
    """Write the dataset-level ``camera.json``."""
    data = {
        "cx": float(K[0, 2]),
        "cy": float(K[1, 2]),
        "depth_scale": depth_scale,
        "fx": float(K[0, 0]),
        "fy": float(K[1, 1]),
        "height": int(height),
        "width": int(width),
    }
    Path(root, "camera.json").write_text(json.dumps(data, indent=2) + "\n")


def bbox_xywh(mask: np.ndarray) -> list[int]:
    """BOP 2D box ``[x, y, x_max - x, y_max - y]`` of a mask, ``[-1] * 4`` when empty."""
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return [-1, -1, -1, -1]
    x, y = int(cols.min()), int(rows.min())
    return [x, y, int(cols.max()) - x, int(rows.max()) - y]


def gt_info(frame: Frame) -> dict:
    """BOP ``scene_gt_info`` entry of the single object in ``frame``."""
    px_all = int(np.count_nonzero(frame.mask))
    px_visib = int(np.count_nonzero(frame.mask_visib))
    return {
        "bbox_obj": bbox_xywh(frame.mask),
        "bbox_visib": bbox_xywh(frame.mask_visib),
        "px_count_all": px_all,
        "px_count_valid": int(np.count_nonzero(frame.mask & (frame.depth > 0))),
        "px_count_visib": px_visib,
        "visib_fract": px_visib / px_all if px_all else 0.0,
    }


def depth_to_png(depth_mm: np.ndarray, depth_scale: float = DEPTH_SCALE) -> np.ndarray:
    """Quantise depth in mm to uint16 units of ``depth_scale`` mm (round to nearest)."""
    units = np.round(np.asarray(depth_mm, dtype=np.float64) / depth_scale)
    if units.min() < 0 or units.max() > _UINT16_MAX:
        raise ValueError(
            f"depth {depth_mm.min():.1f}..{depth_mm.max():.1f} mm does not fit uint16 "
            f"at depth_scale {depth_scale}"
        )
    return units.astype(np.uint16)


def write_frame(
    scene_dir: Path, im_id: int, frame: Frame, depth_scale: float = DEPTH_SCALE
) -> None:
    """Write the rgb, depth, mask and mask_visib PNGs of one image (ground-truth index 0)."""
    images = {
        f"rgb/{im_id:06d}.png": cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR),
        f"depth/{im_id:06d}.png": depth_to_png(frame.depth, depth_scale),
        f"mask/{im_id:06d}_000000.png": frame.mask.astype(np.uint8) * 255,
        f"mask_visib/{im_id:06d}_000000.png": frame.mask_visib.astype(np.uint8) * 255,
    }
    for name, image in images.items():
        path = Path(scene_dir) / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if not cv2.imwrite(str(path), image):
            raise OSError(f"could not write {path}")


def write_scene_json(
    scene_dir: Path,
    obj_id: int,
    K: np.ndarray,
    poses: Sequence[np.ndarray],
    infos: Sequence[dict],
    depth_scale: float = DEPTH_SCALE,
) -> None:
    """Write ``scene_camera.json``, ``scene_gt.json`` and ``scene_gt_info.json`` of one scene.

    Args:
        scene_dir: The scene folder.
        obj_id: The object shown in every image of the scene.
        K: Intrinsics, shape ``(3, 3)``.
        poses: Object-to-camera poses, each ``(4, 4)`` (mm), indexed by image id.
        infos: ``gt_info`` entries, indexed by image id.
        depth_scale: mm per depth-PNG unit.
    """
    if len(poses) != len(infos):
        raise ValueError(f"got {len(poses)} poses but {len(infos)} gt infos")
    camera = {
        im: {"cam_K": _matrix_list(K), "depth_scale": depth_scale} for im in range(len(poses))
    }
    gt = {
        im: [
            {
                "obj_id": int(obj_id),
                "cam_R_m2c": _matrix_list(pose[:3, :3]),
                "cam_t_m2c": _matrix_list(pose[:3, 3]),
            }
        ]
        for im, pose in enumerate(poses)
    }
    scene_dir = Path(scene_dir)
    dump_json(scene_dir / "scene_camera.json", camera)
    dump_json(scene_dir / "scene_gt.json", gt)
    dump_json(scene_dir / "scene_gt_info.json", {im: [info] for im, info in enumerate(infos)})


def _replaceable(path: Path) -> bool:
    """Only an empty folder or an earlier dataset (it has a camera.json) may be replaced."""
    return path.is_dir() and (not any(path.iterdir()) or (path / "camera.json").is_file())


@contextmanager
def atomic_directory(out_dir: Path, overwrite: bool = False) -> Iterator[Path]:
    """Build a folder under a temporary sibling name and move it into place only on success.

    On an exception the partial folder is deleted, so ``out_dir`` is either untouched or
    complete.

    Args:
        out_dir: Final location.
        overwrite: Replace an existing ``out_dir`` if it is empty or an earlier dataset.

    Yields:
        The temporary folder to write into.

    Raises:
        FileExistsError: If ``out_dir`` exists and may not be replaced.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not overwrite:
        raise FileExistsError(f"{out_dir} already exists (pass overwrite to replace it)")
    if out_dir.exists() and not _replaceable(out_dir):
        raise FileExistsError(f"{out_dir} exists and is not a dataset; refusing to replace it")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tag = secrets.token_hex(4)
    partial = out_dir.with_name(f".{out_dir.name}.partial-{tag}")
    partial.mkdir()
    try:
        yield partial
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    if out_dir.exists():
        retired = out_dir.with_name(f".{out_dir.name}.old-{tag}")
        out_dir.rename(retired)
        partial.rename(out_dir)
        shutil.rmtree(retired)
    else:
        partial.rename(out_dir)
