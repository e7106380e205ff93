"""The example notebooks run top to bottom without errors (nbclient).

Each notebook is executed by nbclient in a child process: a browser test of the same pytest
session leaves Playwright's event loop in this process, and nbclient's synchronous wrapper
then waits forever for a kernel that is already idle.
"""
import base64
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

_EXECUTE = """
import sys
import nbformat
from nbclient import NotebookClient
nb = nbformat.read(sys.argv[1], as_version=4)
NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": sys.argv[3]}}).execute()
nbformat.write(nb, sys.argv[2])
"""


def execute(path: Path, tmp_path: Path):
    """The notebook at ``path`` after nbclient ran it (in a child process, bounded in time)."""
    out = tmp_path / path.name
    subprocess.run([sys.executable, "-c", _EXECUTE, str(path), str(out), str(tmp_path)], check=True, timeout=900)
    return nbformat.read(out, as_version=4)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["quickstart.ipynb", "zwidth.ipynb", "sweep.ipynb"])
def test_notebook_runs(name, tmp_path):
    nb = execute(EXAMPLES / name, tmp_path)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert errors == []
    # the result objects showed themselves as HTML (report fragments)
    html = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
            if "text/html" in o.get("data", {})]
    assert html
    # figures display inline (the notebooks do not force a non-interactive backend)
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert images
    if name == "zwidth.ipynb":
        check_zwidth_controls(nb, images)


def check_zwidth_controls(nb, images):
    """The Z-width notebook shows live controls, and its code drove them in the kernel."""
    views = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
             if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
    assert views, "the explorer's widgets were not displayed"
    state = nb.metadata["widgets"]["application/vnd.jupyter.widget-state+json"]["state"]
    models = {m["state"].get("description"): m for m in state.values() if m["state"].get("description")}
    for d in ("K [N m/rad]", "B [N m s/rad]", "delay d [samples]", "T [s]", "J [kg m^2]", "b [N m s/rad]",
              "brake B_b [N m s/rad]", "simulate this point"):
        assert d in models, f"no control {d!r} in {sorted(models)}"
    # the last explorer.update(K=60, ...) moved the slider itself
    assert models["K [N m/rad]"]["state"]["value"] == 60.0
    # the figures the callbacks drew went into the Output widgets (the live panels, the simulation)
    outs = [m for m in state.values() if m["model_name"] == "OutputModel"]
    assert len(outs) == 2 and all(any("image/png" in o.get("data", {}) for o in m["state"]["outputs"]) for m in outs)
    # the explorer's snapshots kept in the cells (the panels at three settings, the simulation), full size
    widths = [int.from_bytes(base64.b64decode(o["data"]["image/png"])[16:20], "big") for o in images]
    assert sum(w >= 800 for w in widths) >= 4, widths
