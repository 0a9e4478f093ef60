"""The written BOP dataset: layout, consistency with an independent re-render, determinism."""

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh

import data_synth.generate as generate_module
from data_synth import OBJECT_NAMES, SynthConfig, generate_dataset, make_object
from data_synth.renderer import render

SMALL = SynthConfig(train_views=3, test_views=4, occluded_test_views=2, width=64, height=48, seed=0)
SPLIT_VIEWS = {"train": SMALL.train_views, "test": SMALL.test_views}


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A three-object dataset at 64x48 with 3 train and 4 test views (2 occluded) each."""
    return generate_dataset(tmp_path_factory.mktemp("synth") / "ds", SMALL, progress=False)


def _load(path: Path) -> dict:
    return json.loads(path.read_text())


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def _png(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert image is not None, path
    return image


def _pose(entry: dict) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = np.reshape(entry["cam_R_m2c"], (3, 3))
    pose[:3, 3] = entry["cam_t_m2c"]
    return pose


def _scenes():
    for split, n_views in SPLIT_VIEWS.items():
        for name in OBJECT_NAMES:
            yield split, make_object(name), n_views


def test_layout(small_dataset):
    root = small_dataset
    assert sorted(p.name for p in root.iterdir()) == ["camera.json", "models", "test", "train"]
    assert sorted(p.name for p in (root / "models").iterdir()) == [
        "models_info.json",
        "obj_000001.ply",
        "obj_000002.ply",
        "obj_000003.ply",
    ]
    for split, obj, n_views in _scenes():
        scene = root / split / f"{obj.obj_id:06d}"
        ids = [f"{im:06d}" for im in range(n_views)]
        assert sorted(p.stem for p in (scene / "rgb").iterdir()) == ids
        assert sorted(p.stem for p in (scene / "depth").iterdir()) == ids
        for folder in ("mask", "mask_visib"):
            assert sorted(p.stem for p in (scene / folder).iterdir()) == [
                f"{i}_000000" for i in ids
            ]
    # Nothing left over from the atomic write.
    assert [p.name for p in root.parent.iterdir()] == [root.name]


def test_camera_files(small_dataset):
    camera = _load(small_dataset / "camera.json")
    assert set(camera) == {"fx", "fy", "cx", "cy", "width", "height", "depth_scale"}
    assert (camera["width"], camera["height"], camera["depth_scale"]) == (64, 48, 0.1)
    K = [camera["fx"], 0.0, camera["cx"], 0.0, camera["fy"], camera["cy"], 0.0, 0.0, 1.0]
    for split, obj, n_views in _scenes():
        scene_camera = _load(small_dataset / split / f"{obj.obj_id:06d}" / "scene_camera.json")
        assert list(scene_camera) == [str(im) for im in range(n_views)]
        for entry in scene_camera.values():
            assert entry == {"cam_K": K, "depth_scale": 0.1}


def test_scene_gt_structure(small_dataset):
    for split, obj, n_views in _scenes():
        gt = _load(small_dataset / split / f"{obj.obj_id:06d}" / "scene_gt.json")
        assert list(gt) == [str(im) for im in range(n_views)]
        for entries in gt.values():
            (entry,) = entries
            assert set(entry) == {"obj_id", "cam_R_m2c", "cam_t_m2c"}
            assert entry["obj_id"] == obj.obj_id
            assert len(entry["cam_R_m2c"]) == 9 and len(entry["cam_t_m2c"]) == 3
            rotation = np.reshape(entry["cam_R_m2c"], (3, 3))
            np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-9)
            assert 200.0 < entry["cam_t_m2c"][2] < 2000.0  # mm


def test_models_info_and_ply(small_dataset):
    info = _load(small_dataset / "models" / "models_info.json")
    assert list(info) == ["1", "2", "3"]
    brick = info["2"]
    assert brick["diameter"] == pytest.approx(np.sqrt(90**2 + 60**2 + 40**2))
    assert [brick[k] for k in ("min_x", "min_y", "min_z")] == [-45.0, -30.0, -20.0]
    assert [brick[k] for k in ("size_x", "size_y", "size_z")] == [90.0, 60.0, 40.0]
    assert "symmetries_discrete" not in info["1"] and "symmetries_continuous" not in info["1"]
    assert len(brick["symmetries_discrete"]) == 3
    for entry in info.values():
        for symmetry in entry.get("symmetries_discrete", []):
            matrix = np.reshape(symmetry, (4, 4))
            np.testing.assert_allclose(matrix[3], [0, 0, 0, 1])
            np.testing.assert_allclose(matrix[:3, :3] @ matrix[:3, :3].T, np.eye(3), atol=1e-12)
    assert info["3"]["symmetries_continuous"] == [{"axis": [0.0, 0.0, 1.0], "offset": [0.0] * 3}]
    for name in OBJECT_NAMES:
        obj = make_object(name)
        mesh = trimesh.load(small_dataset / "models" / f"obj_{obj.obj_id:06d}.ply")
        entry = info[str(obj.obj_id)]
        np.testing.assert_allclose(
            mesh.bounds[0], [entry["min_x"], entry["min_y"], entry["min_z"]], atol=1e-4
        )
        np.testing.assert_allclose(
            mesh.extents, [entry["size_x"], entry["size_y"], entry["size_z"]], atol=1e-4
        )
        colours = mesh.visual.vertex_colors[:, :3] / 255.0
        np.testing.assert_allclose(colours, obj.albedo_fn(mesh.vertices), atol=0.5 / 255 + 1e-6)
    gadget = trimesh.load(small_dataset / "models" / "obj_000001.ply")
    assert gadget.visual.vertex_colors[:, :3].std(axis=0).min() > 20  # textured


@pytest.mark.parametrize("split", ["train", "test"])
def test_images_match_an_independent_render_of_the_gt_pose(small_dataset, split):
    camera = _load(small_dataset / "camera.json")
    width, height = camera["width"], camera["height"]
    for name in OBJECT_NAMES:
        obj = make_object(name)
        scene = small_dataset / split / f"{obj.obj_id:06d}"
        gt = _load(scene / "scene_gt.json")
        K = np.reshape(_load(scene / "scene_camera.json")["0"]["cam_K"], (3, 3))
        for im in range(SPLIT_VIEWS[split]):
            view = render(obj, K, _pose(gt[str(im)][0]), width, height)
            mask = _png(scene / "mask" / f"{im:06d}_000000.png")
            visib = _png(scene / "mask_visib" / f"{im:06d}_000000.png")
            depth = _png(scene / "depth" / f"{im:06d}.png")
            rgb = cv2.cvtColor(_png(scene / "rgb" / f"{im:06d}.png"), cv2.COLOR_BGR2RGB)
            assert mask.dtype == visib.dtype == np.uint8 and depth.dtype == np.uint16
            assert set(np.unique(mask)) <= {0, 255} and set(np.unique(visib)) <= {0, 255}
            np.testing.assert_array_equal(mask == 255, view.mask)
            visible = visib == 255
            assert not np.any(visible & ~view.mask)  # mask_visib is inside mask
            np.testing.assert_allclose(depth[visible] * 0.1, view.depth[visible], atol=0.05 + 1e-9)
            expected_rgb = np.round(view.rgb[visible] * 255)
            np.testing.assert_allclose(rgb[visible], expected_rgb, atol=1)
            hidden = view.mask & ~visible
            if hidden.any():  # a flat occluder in front of the whole object
                assert np.ptp(depth[hidden]) == 0
                assert depth[hidden][0] * 0.1 < view.depth[view.mask].min()
            background = ~view.mask & (depth == depth[~view.mask].max())
            assert background.sum() > 0.3 * (~view.mask).sum()
            plane = gt[str(im)][0]["cam_t_m2c"][2] + 250.0
            np.testing.assert_allclose(depth[background] * 0.1, plane, atol=0.05 + 1e-9)


def test_gt_info_is_consistent_with_the_masks(small_dataset):
    for split, obj, n_views in _scenes():
        scene = small_dataset / split / f"{obj.obj_id:06d}"
        info = _load(scene / "scene_gt_info.json")
        assert list(info) == [str(im) for im in range(n_views)]
        for im in range(n_views):
            (entry,) = info[str(im)]
            mask = _png(scene / "mask" / f"{im:06d}_000000.png") == 255
            visib = _png(scene / "mask_visib" / f"{im:06d}_000000.png") == 255
            assert entry["px_count_all"] == mask.sum() == entry["px_count_valid"]
            assert entry["px_count_visib"] == visib.sum()
            assert entry["visib_fract"] == pytest.approx(visib.sum() / mask.sum())
            rows, cols = np.nonzero(mask)
            assert entry["bbox_obj"] == [
                cols.min(),
                rows.min(),
                cols.max() - cols.min(),
                rows.max() - rows.min(),
            ]
            rows, cols = np.nonzero(visib)
            assert entry["bbox_visib"] == [
                cols.min(),
                rows.min(),
                cols.max() - cols.min(),
                rows.max() - rows.min(),
            ]


def test_only_the_last_test_views_are_occluded_by_30_to_50_percent(small_dataset):
    first_occluded = SMALL.test_views - SMALL.occluded_test_views
    for split, obj, n_views in _scenes():
        info = _load(small_dataset / split / f"{obj.obj_id:06d}" / "scene_gt_info.json")
        fractions = [info[str(im)][0]["visib_fract"] for im in range(n_views)]
        if split == "train":
            assert fractions == [1.0] * n_views
        else:
            assert fractions[:first_occluded] == [1.0] * first_occluded
            assert all(0.5 <= f <= 0.7 for f in fractions[first_occluded:]), fractions


def test_same_seed_gives_identical_bytes_and_other_seeds_other_poses(small_dataset, tmp_path):
    again = generate_dataset(tmp_path / "again", SMALL, progress=False)
    assert _files(again) == _files(small_dataset)
    other = generate_dataset(tmp_path / "other", replace(SMALL, seed=1), progress=False)
    for split, obj, _ in _scenes():
        name = Path(split, f"{obj.obj_id:06d}", "scene_gt.json")
        poses = [_pose(e[0]) for e in _load(small_dataset / name).values()]
        other_poses = [_pose(e[0]) for e in _load(other / name).values()]
        for pose, other_pose in zip(poses, other_poses, strict=True):
            assert np.abs(pose - other_pose).max() > 1.0


def test_each_object_and_split_draws_its_own_views(small_dataset):
    first_poses = [
        _pose(_load(small_dataset / split / f"{obj.obj_id:06d}" / "scene_gt.json")["0"][0])
        for split, obj, _ in _scenes()
    ]
    for i, first in enumerate(first_poses):
        for second in first_poses[i + 1 :]:
            assert np.abs(first[:3, :3] - second[:3, :3]).max() > 0.1


def test_an_objects_views_do_not_depend_on_the_other_objects(small_dataset, tmp_path):
    alone = generate_dataset(tmp_path / "alone", replace(SMALL, objects=("ring",)), progress=False)
    for split in ("train", "test"):
        scene = Path(split, "000003")
        assert _files(alone / scene) == _files(small_dataset / scene)


def test_a_crash_leaves_no_partial_dataset(tmp_path, monkeypatch):
    calls = []

    def failing_write_frame(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("disk on fire")

    monkeypatch.setattr(generate_module, "write_frame", failing_write_frame)
    config = SynthConfig(
        objects=("brick",), train_views=4, test_views=1, occluded_test_views=0, width=48, height=36
    )
    with pytest.raises(RuntimeError, match="disk on fire"):
        generate_dataset(tmp_path / "ds", config, progress=False)
    assert len(calls) == 3
    assert list(tmp_path.iterdir()) == []


def test_existing_folders_are_kept_unless_overwrite_and_a_dataset(tmp_path):
    config = SynthConfig(
        objects=("brick",), train_views=1, test_views=1, occluded_test_views=0, width=48, height=36
    )
    out = generate_dataset(tmp_path / "ds", config, progress=False)
    with pytest.raises(FileExistsError, match="already exists"):
        generate_dataset(out, config, progress=False)
    generate_dataset(out, replace(config, objects=("ring",)), progress=False, overwrite=True)
    assert sorted(p.name for p in (out / "train").iterdir()) == ["000003"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "thesis.tex").write_text("do not delete")
    with pytest.raises(FileExistsError, match="not a dataset"):
        generate_dataset(precious, config, progress=False, overwrite=True)
    assert (precious / "thesis.tex").read_text() == "do not delete"
