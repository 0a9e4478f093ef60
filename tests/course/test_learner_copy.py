import nbformat
import pytest

from nerffeat_lite.course.learner_copy import learner_notebook, learner_source, main, solution_count

SOLVED = """def transmittance(alpha):
    \"\"\"Light left before each sample.\"\"\"
    # BEGIN SOLUTION
    shifted = 1 - alpha
    return shifted.cumprod(0)
    # END SOLUTION


# BEGIN SOLUTION
threshold = 4.0
# END SOLUTION
print(threshold)"""


def test_each_block_becomes_a_stub_at_its_indentation():
    source, blocks = learner_source(SOLVED)
    assert blocks == 2
    assert source == (
        'def transmittance(alpha):\n    """Light left before each sample."""\n'
        '    raise NotImplementedError("your solution here")\n\n\n'
        'raise NotImplementedError("your solution here")\nprint(threshold)'
    )


def test_the_stub_raises_where_the_solution_ran():
    namespace = {}
    exec(learner_source(SOLVED.split("\n\n\n")[0])[0], namespace)
    with pytest.raises(NotImplementedError):
        namespace["transmittance"](None)


@pytest.mark.parametrize(
    "source, problem",
    [
        ("# BEGIN SOLUTION\nx = 1", "without # END"),
        ("x = 1\n# END SOLUTION", "line 2: # END SOLUTION without"),
        ("# BEGIN SOLUTION\n# BEGIN SOLUTION\n# END SOLUTION", "line 2: # BEGIN SOLUTION inside"),
    ],
)
def test_unbalanced_markers_are_reported_with_their_line(source, problem):
    with pytest.raises(ValueError, match=problem):
        learner_source(source)


def _notebook():
    notebook = nbformat.v4.new_notebook()
    code = nbformat.v4.new_code_cell(SOLVED, execution_count=3)
    code.outputs = [nbformat.v4.new_output("stream", text="4.0\n")]
    notebook.cells = [nbformat.v4.new_markdown_cell("# BEGIN SOLUTION in prose stays"), code]
    return notebook


def test_the_copy_clears_outputs_and_keeps_the_original():
    notebook = _notebook()
    copy = learner_notebook(notebook)
    assert solution_count(notebook) == 2 and solution_count(copy) == 0
    assert copy.cells[0].source == notebook.cells[0].source
    assert copy.cells[1].outputs == [] and copy.cells[1].execution_count is None
    assert "threshold = 4.0" in notebook.cells[1].source


def test_the_command_writes_one_copy_per_notebook(tmp_path, capsys):
    folder = tmp_path / "notebooks"
    folder.mkdir()
    nbformat.write(_notebook(), folder / "01_lesson.ipynb")
    nbformat.write(_notebook(), folder / "scratch.ipynb")
    assert main([str(tmp_path / "out"), "--notebooks", str(folder)]) == 0
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["01_lesson.ipynb"]
    assert "2 exercise stubs" in capsys.readouterr().out


def test_the_command_names_the_notebook_with_broken_markers(tmp_path):
    folder = tmp_path / "notebooks"
    folder.mkdir()
    broken = _notebook()
    broken.cells[1].source = "# BEGIN SOLUTION\nx = 1"
    nbformat.write(broken, folder / "02_broken.ipynb")
    with pytest.raises(SystemExit, match="02_broken.ipynb: # BEGIN SOLUTION without"):
        main([str(tmp_path / "out"), "--notebooks", str(folder)])
    assert not (tmp_path / "out").exists()
