"""BopError: one line, ``"<path>: <problem>"``, a ValueError that survives pickling."""

from __future__ import annotations

import pickle
from pathlib import Path

from nerffeat_lite.bop import BopError


def test_message_and_attributes():
    path = Path("ds/train/000001/scene_camera.json")
    error = BopError(path, "cam_K of image 12 is singular")
    assert isinstance(error, ValueError)
    assert str(error) == "ds/train/000001/scene_camera.json: cam_K of image 12 is singular"
    assert error.path == path
    assert error.problem == "cam_K of image 12 is singular"


def test_problem_is_folded_onto_one_line():
    error = BopError("a.png", "libpng error:\n  read error\r\n")
    assert str(error) == "a.png: libpng error: read error"
    assert error.problem == "libpng error: read error"


def test_pickle_round_trip():
    error = pickle.loads(pickle.dumps(BopError("x.json", "missing file")))
    assert (type(error), error.path, error.problem) == (BopError, "x.json", "missing file")
    assert str(error) == "x.json: missing file"
