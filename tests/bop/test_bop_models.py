"""load_models_info and load_model_points (evaluation only)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from nerffeat_lite.bop import BopError, ModelInfo, load_model_points, load_models_info

_FLIP = [-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 12.5, 0, 0, 0, 1]  # 180 deg about z, shifted 12.5 mm


def _write_info(root, info):
    (root / "models").mkdir(parents=True, exist_ok=True)
    (root / "models" / "models_info.json").write_text(json.dumps(info))
    return root / "models" / "models_info.json"


def test_models_info_round_trip(tmp_path):
    _write_info(
        tmp_path,
        {
            "2": {"diameter": 120.5, "min_x": -50.0, "symmetries_discrete": [_FLIP]},
            "1": {
                "diameter": 80.25,
                "symmetries_continuous": [{"axis": [0, 0, 2], "offset": [0, 0, 3.5]}],
            },
        },
    )
    infos = load_models_info(tmp_path)
    assert list(infos) == [1, 2]
    assert all(isinstance(info, ModelInfo) for info in infos.values())
    assert infos[1].diameter == 80.25 and infos[2].diameter == 120.5
    assert infos[1].symmetries_discrete.shape == (0, 4, 4)
    np.testing.assert_array_equal(infos[2].symmetries_discrete, [np.reshape(_FLIP, (4, 4))])
    assert infos[2].symmetries_discrete.dtype == np.float64
    ((axis, offset),) = infos[1].symmetries_continuous
    np.testing.assert_array_equal(axis, [0, 0, 1])
    np.testing.assert_array_equal(offset, [0, 0, 3.5])
    assert infos[2].symmetries_continuous == []


@pytest.mark.parametrize(
    ("info", "words"),
    [
        ({"1": {"min_x": 1.0}}, "object 1 has no 'diameter'"),
        ({"1": {"diameter": -3}}, "diameter of object 1 must be positive"),
        ({"one": {"diameter": 3}}, "object id 'one'"),
        ({"1": {"diameter": 3, "symmetries_discrete": [_FLIP[:15]]}}, "16 numbers, got 15"),
        (
            {"1": {"diameter": 3, "symmetries_discrete": [[2, *_FLIP[1:]]]}},
            "rotation of symmetries_discrete of object 1[0] is not a rotation",
        ),
        (
            {
                "1": {
                    "diameter": 3,
                    "symmetries_continuous": [{"axis": [0, 0, 0], "offset": [0] * 3}],
                }
            },
            "axis of symmetries_continuous of object 1[0] is zero",
        ),
        (
            {"1": {"diameter": 3, "symmetries_continuous": [{"axis": [0, 0, 1]}]}},
            "has no 'offset'",
        ),
    ],
)
def test_bad_models_info(tmp_path, info, words, assert_bop_error):
    path = _write_info(tmp_path, info)
    with pytest.raises(BopError) as error:
        load_models_info(tmp_path)
    assert_bop_error(error, path, words)


def test_missing_models_info(tmp_path, assert_bop_error):
    with pytest.raises(BopError) as error:
        load_models_info(tmp_path)
    assert_bop_error(error, tmp_path / "models" / "models_info.json", "missing file")


def test_model_points_are_the_ply_vertices(tmp_path):
    (tmp_path / "models").mkdir()
    mesh = trimesh.creation.box(extents=[40.0, 20.0, 10.0])
    mesh.apply_translation([1.5, -2.0, 3.0])
    mesh.export(tmp_path / "models" / "obj_000003.ply")
    points = load_model_points(tmp_path, 3)
    assert points.dtype == np.float64 and points.shape == mesh.vertices.shape
    np.testing.assert_allclose(points, mesh.vertices, rtol=0, atol=1e-5)  # PLY stores float32


def test_missing_and_broken_ply(tmp_path, assert_bop_error):
    path = tmp_path / "models" / "obj_000001.ply"
    with pytest.raises(BopError) as error:
        load_model_points(tmp_path, 1)
    assert_bop_error(error, path, "missing file")
    path.parent.mkdir()
    path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 5\n")
    with pytest.raises(BopError) as error:
        load_model_points(tmp_path, 1)
    assert_bop_error(error, path)
