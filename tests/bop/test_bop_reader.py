"""BopDataset, frames and validate on tiny datasets written by conftest.write_bop."""

from __future__ import annotations

import builtins
import io
import math

import numpy as np
import pytest

from nerffeat_lite.bop import (
    KINDS,
    BopDataset,
    BopError,
    load_depth,
    load_mask,
    load_rgb,
    validate,
)


def _keys(frames):
    return [(f.scene_id, f.im_id, f.gt_index) for f in frames]


def test_round_trip_of_every_field(bop):
    frames = BopDataset(bop.root).frames(require=KINDS)
    assert _keys(frames) == bop.expected_frames()
    for frame in frames:
        image = bop.images[frame.scene_id, frame.im_id]
        instance = image.instances[frame.gt_index]
        assert frame.obj_id == instance.obj_id
        np.testing.assert_array_equal(frame.K, image.K)
        np.testing.assert_array_equal(frame.T_m2c, instance.T_m2c)
        assert frame.K.dtype == frame.T_m2c.dtype == np.float64
        assert frame.depth_scale == image.depth_scale
        assert frame.visib_fract == instance.visib_fract
        np.testing.assert_array_equal(load_rgb(frame.rgb_path), image.rgb)
        np.testing.assert_array_equal(load_mask(frame.mask_path), instance.mask)
        np.testing.assert_array_equal(load_mask(frame.mask_visib_path), instance.mask_visib)
        depth = load_depth(frame.depth_path, frame.depth_scale)
        assert depth.dtype == np.float32
        np.testing.assert_allclose(depth, image.depth_raw * image.depth_scale, rtol=1e-7)
    validate(frames, require=KINDS)


def test_frame_arrays_are_read_only(bop):
    frame = BopDataset(bop.root).frames()[0]
    with pytest.raises(ValueError, match="read-only"):
        frame.K[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        frame.T_m2c[0, 3] = 1.0


def test_obj_id_filters_instances_and_keeps_their_index(bop):
    for obj_id in (1, 2):
        frames = BopDataset(bop.root).frames(obj_id=obj_id)
        assert _keys(frames) == bop.expected_frames(obj_id)
        assert {f.obj_id for f in frames} == {obj_id}
        for f in frames:
            assert f.mask_visib_path.name == f"{f.im_id:06d}_{f.gt_index:06d}.png"
            instance = bop.images[f.scene_id, f.im_id].instances[f.gt_index]
            np.testing.assert_array_equal(f.T_m2c, instance.T_m2c)


def test_several_scenes_and_scene_selection(bop):
    dataset = BopDataset(bop.root)
    assert dataset.scene_ids == [1, 2]
    assert {f.scene_id for f in dataset.frames()} == {1, 2}
    only_two = dataset.frames(scene_ids=[2, 2])
    assert _keys(only_two) == [k for k in bop.expected_frames() if k[0] == 2]


def test_non_scene_entries_are_ignored(bop):
    (bop.root / "train" / "README.txt").write_text("not a scene")
    (bop.root / "train" / "extra").mkdir()
    assert BopDataset(bop.root).scene_ids == [1, 2]


def test_jpg_rgb(tmp_path, make_bop):
    written = make_bop(tmp_path / "ds", rgb_ext=".jpg")
    frames = BopDataset(written.root).frames()
    assert {f.rgb_path.suffix for f in frames} == {".jpg"}
    validate(frames)
    for frame in frames:
        rgb = load_rgb(frame.rgb_path)
        expected = written.images[frame.scene_id, frame.im_id].rgb
        assert rgb.shape == expected.shape and rgb.dtype == np.uint8
        assert np.abs(rgb.astype(int) - expected).mean() < 4  # JPEG is lossy


def test_image_size_is_whatever_the_dataset_has(tmp_path, make_bop):
    for height, width in ((24, 32), (30, 50)):
        written = make_bop(tmp_path / f"ds{width}", height=height, width=width)
        frames = BopDataset(written.root).frames()
        validate(frames, require=KINDS)
        assert load_rgb(frames[0].rgb_path).shape == (height, width, 3)


def test_without_gt_never_opens_scene_gt_files(bop, monkeypatch):
    opened = []
    real_open = builtins.open

    def spy(file, *args, **kwargs):
        opened.append(str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", spy)
    monkeypatch.setattr(io, "open", spy)  # what pathlib calls
    for scene_id in (1, 2):
        (bop.scene_dir(scene_id) / "scene_gt.json").unlink()
        (bop.scene_dir(scene_id) / "scene_gt_info.json").unlink()
    dataset = BopDataset(bop.root, read_gt=False)
    frames = dataset.frames(obj_id=5, require=("rgb", "depth"))
    validate(frames, require=("rgb", "depth"))
    validate(frames)
    assert any(name.endswith("scene_camera.json") for name in opened)  # the spy works
    assert not [name for name in opened if "scene_gt" in name]
    assert _keys(frames) == [(s, i, None) for s, i in sorted(bop.images)]
    for frame in frames:
        assert frame.obj_id == 5
        assert frame.T_m2c is frame.mask_path is frame.mask_visib_path is frame.visib_fract is None
        np.testing.assert_array_equal(frame.K, bop.images[frame.scene_id, frame.im_id].K)


def test_without_gt_masks_cannot_be_required(bop):
    with pytest.raises(ValueError, match="ground truth"):
        BopDataset(bop.root, read_gt=False).frames(require=("rgb", "mask_visib"))


def test_unknown_kind_is_rejected(bop):
    with pytest.raises(ValueError, match="unknown image kinds"):
        BopDataset(bop.root).frames(require=("rgb", "normals"))


def test_scene_gt_info_is_optional(bop):
    for scene_id in (1, 2):
        (bop.scene_dir(scene_id) / "scene_gt_info.json").unlink()
    assert {f.visib_fract for f in BopDataset(bop.root).frames()} == {None}


def test_optional_files_are_none_when_absent(bop):
    (bop.scene_dir(1) / "depth" / "000000.png").unlink()
    frames = BopDataset(bop.root).frames(scene_ids=[1])
    assert [f.depth_path is None for f in frames] == [f.im_id == 0 for f in frames]


def test_rotations_rounded_like_real_data_are_accepted(bop, edit_json):
    def round_poses(gt):
        for instances in gt.values():
            for instance in instances:
                instance["cam_R_m2c"] = [round(v, 5) for v in instance["cam_R_m2c"]]

    edit_json(bop.scene_dir(1) / "scene_gt.json", round_poses)
    assert len(BopDataset(bop.root).frames(scene_ids=[1])) == 5


# ---- malformed inputs: each names the right file, on one line ------------------------------


def test_missing_root_folder(tmp_path, assert_bop_error):
    with pytest.raises(BopError) as error:
        BopDataset(tmp_path / "nowhere")
    assert_bop_error(error, tmp_path / "nowhere", "missing folder")


def test_missing_split_folder(bop, assert_bop_error):
    with pytest.raises(BopError) as error:
        BopDataset(bop.root, "test")
    assert_bop_error(error, bop.root / "test", "missing folder")


def test_split_without_scenes(tmp_path, assert_bop_error):
    (tmp_path / "ds" / "train").mkdir(parents=True)
    with pytest.raises(BopError) as error:
        BopDataset(tmp_path / "ds")
    assert_bop_error(error, tmp_path / "ds" / "train", "no scene folders")


def test_missing_required_mask_folder(bop, assert_bop_error):
    folder = bop.scene_dir(2) / "mask_visib"
    for file in folder.iterdir():
        file.unlink()
    folder.rmdir()
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, folder, "missing folder")


def test_missing_scene_camera_file(bop, assert_bop_error):
    path = bop.scene_dir(2) / "scene_camera.json"
    path.unlink()
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "missing file")


def test_missing_scene_gt_file(bop, assert_bop_error):
    path = bop.scene_dir(1) / "scene_gt.json"
    path.unlink()
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "missing file")


def test_malformed_json(bop, assert_bop_error):
    path = bop.scene_dir(1) / "scene_gt.json"
    path.write_text(path.read_text()[:-20])
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "malformed JSON at line", "column")


def test_json_of_the_wrong_shape(bop, assert_bop_error):
    path = bop.scene_dir(1) / "scene_camera.json"
    path.write_text("[1, 2]")
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "JSON object")


def test_missing_mask_file(bop, assert_bop_error):
    path = bop.scene_dir(1) / "mask_visib" / "000001_000000.png"
    path.unlink()
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "missing file")
    assert len(BopDataset(bop.root).frames(obj_id=2)) == 4  # that instance is obj 1


def test_missing_rgb_file(bop, assert_bop_error):
    path = bop.scene_dir(1) / "rgb" / "000003.png"
    path.unlink()
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "missing file", ".jpg")


def test_singular_K(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(2) / "scene_camera.json"
    edit_json(path, lambda cams: cams["2"].update(cam_K=[30, 0, 16, 60, 0, 32, 0, 0, 1]))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "cam_K of image 2 is singular")


def test_non_finite_K(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(1) / "scene_camera.json"
    edit_json(path, lambda cams: cams["1"].update(cam_K=[math.nan, 0, 16, 0, 30, 12, 0, 0, 1]))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root, read_gt=False).frames(require=("rgb",))
    assert_bop_error(error, path, "cam_K of image 1", "non-finite")


def test_K_of_the_wrong_length(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(1) / "scene_camera.json"
    edit_json(path, lambda cams: cams["0"].update(cam_K=[30, 0, 16, 0, 30, 12, 0, 0]))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "cam_K of image 0", "9 numbers, got 8")


def test_missing_key(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(2) / "scene_gt.json"
    edit_json(path, lambda gt: gt["2"][1].pop("cam_t_m2c"))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "image 2, instance 1 has no 'cam_t_m2c'")


def test_non_finite_pose(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(1) / "scene_gt.json"
    edit_json(path, lambda gt: gt["3"][0].update(cam_t_m2c=[0, math.inf, 500]))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "cam_t_m2c of image 3, instance 0", "non-finite")


def test_rotation_that_is_not_one(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(1) / "scene_gt.json"
    scaled = (1.01 * np.eye(3)).ravel().tolist()
    edit_json(path, lambda gt: gt["1"][0].update(cam_R_m2c=scaled))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "cam_R_m2c of image 1, instance 0 is not a rotation")


def test_reflection_is_not_a_rotation(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(1) / "scene_gt.json"
    mirror = np.diag([1.0, 1.0, -1.0]).ravel().tolist()
    edit_json(path, lambda gt: gt["0"][1].update(cam_R_m2c=mirror))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "instance 1 is not a rotation")


def test_image_without_camera_entry(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(2) / "scene_camera.json"
    edit_json(path, lambda cams: cams.pop("0"))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "image 0 of scene_gt.json has no entry")


def test_non_integer_image_key(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(2) / "scene_camera.json"
    edit_json(path, lambda cams: cams.update(x1=cams["0"]))
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "image id 'x1'")


def test_gt_info_of_the_wrong_length(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(1) / "scene_gt_info.json"
    edit_json(path, lambda info: info["0"].pop())
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames()
    assert_bop_error(error, path, "image 0 has 1 instances but scene_gt.json has 2")


def test_depth_required_without_depth_scale(bop, edit_json, assert_bop_error):
    path = bop.scene_dir(1) / "scene_camera.json"
    edit_json(path, lambda cams: cams["3"].pop("depth_scale"))
    BopDataset(bop.root).frames()
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames(require=("rgb", "depth"))
    assert_bop_error(error, path, "image 3 has no depth_scale")


def test_obj_id_absent(bop, assert_bop_error):
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames(obj_id=7)
    assert_bop_error(error, bop.root / "train", "obj_id 7 does not occur")


def test_obj_id_absent_from_the_selected_scenes(bop, edit_json, assert_bop_error):
    edit_json(bop.scene_dir(2) / "scene_gt.json", lambda gt: gt["0"][0].update(obj_id=3))
    assert len(BopDataset(bop.root).frames(obj_id=3)) == 1
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames(obj_id=3, scene_ids=[1])
    assert_bop_error(error, bop.root / "train", "obj_id 3 does not occur", "scenes 1")


def test_requested_scene_absent(bop, assert_bop_error):
    with pytest.raises(BopError) as error:
        BopDataset(bop.root).frames(scene_ids=[1, 9])
    assert_bop_error(error, bop.root / "train", "scenes 9 do not exist", "available: 1, 2")
