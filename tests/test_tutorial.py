"""docs/tutorial.ipynb runs from top to bottom in a fresh kernel and shows its figures."""

import pathlib
import time

import nbclient
import nbformat

NOTEBOOK = pathlib.Path(__file__).resolve().parents[1] / "docs" / "tutorial.ipynb"


def test_the_tutorial_runs_and_shows_its_figures():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")  # stored without outputs
    start = time.perf_counter()
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3").execute()  # raises on any cell's error
    elapsed = time.perf_counter() - start
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 4  # the runs, the study, the recovery panels, the convergence
    assert elapsed < 120, elapsed
