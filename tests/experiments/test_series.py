import json

import nbformat
from nbformat.v4 import new_code_cell, new_notebook

from nerffeat_lite.experiments.series import main


def write_notebook(path, cells):
    notebook = new_notebook(cells=[new_code_cell(c) for c in cells])
    notebook.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nbformat.write(notebook, path)


def test_series_executes_notebooks_and_collects_figures_and_metrics(tmp_path, capsys):
    folder = tmp_path / "series"
    folder.mkdir()
    write_notebook(
        folder / "00_first.ipynb",
        [
            "import os\nimport matplotlib.pyplot as plt",
            "from nerffeat_lite.experiments.report import record_metrics\n"
            "record_metrics('00_first', {'answer': 42.0, 'profile_is_quick': "
            "float(os.environ['NERFFEAT_PROFILE'] == 'quick')})",
            "plt.plot([0, 1])\nplt.show()",
        ],
    )
    write_notebook(folder / "01_broken.ipynb", ["raise RuntimeError('gate failed')"])
    out = tmp_path / "out"
    code = main(["--out", str(out), "--notebooks", str(folder), "--profile", "quick"])
    assert code == 1  # the broken notebook fails the run
    assert "01_broken" in capsys.readouterr().err
    executed = nbformat.read(out / "notebooks" / "00_first.ipynb", as_version=4)
    assert all(c.execution_count for c in executed.cells)
    assert list((out / "figures" / "00_first").glob("*.png"))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics == {"00_first": {"answer": 42.0, "profile_is_quick": 1.0}}
    assert "answer" in (out / "summary.md").read_text()
    assert not (out / "notebooks" / "01_broken.ipynb").exists()
