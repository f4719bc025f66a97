"""The Python API: the names a user imports, conditioning in the library, the stage line's stops."""

import subprocess
import sys

import numpy as np
import pytest

import scanmesh
from conftest import plane_cloud
from scanmesh import pipeline
from scanmesh.options import DEFAULTS, Options


def test_the_old_flat_module_names_still_import():
    """README's scanmesh.check.check_mesh and scanmesh.read_mesh.read_mesh, without importing them first
    and as `import` / `from ... import` statements, give the modules at their new places."""
    code = (
        "import scanmesh; f = scanmesh.check.check_mesh; "
        "from scanmesh.read_mesh import read_mesh; import scanmesh.samples as s; from scanmesh.write import write_stl; "
        "import scanmesh.referee.check, scanmesh.io.meshes, scanmesh.tools.samples; "
        "assert f is scanmesh.referee.check.check_mesh and read_mesh is scanmesh.io.meshes.read_mesh; "
        "assert s is scanmesh.tools.samples; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr
    with pytest.raises(AttributeError):
        scanmesh.no_such_module  # noqa: B018


def test_triangulate_takes_its_defaults_from_options():
    import inspect

    sig = inspect.signature(scanmesh.triangulate)
    for name, p in sig.parameters.items():
        if name in ("points", "progress"):
            continue
        assert p.default == getattr(DEFAULTS, name), name
    assert set(sig.parameters) - {"points", "progress"} == {f.name for f in Options.__dataclass_fields__.values()}


def test_conditioning_is_in_the_library():
    """up="-z" meshes the cloud seen from below; dedupe, the outlier filter and top_surface report what
    they removed, as the CLI does."""
    cloud = plane_cloud(8000)
    flipped = cloud * np.array([1.0, -1.0, -1.0])  # what --up=-z undoes
    a = scanmesh.triangulate(cloud, precision=0.01, nseg=(4, 2))
    b = scanmesh.triangulate(flipped, precision=0.01, nseg=(4, 2), up="-z")
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.triangles, b.triangles)
    twice = np.vstack([cloud, cloud[:100]])
    s = scanmesh.triangulate(twice, precision=0.01, nseg=(4, 2), dedupe=True, top_surface=True).stats
    assert s.points_removed["duplicates"] == 100 and "hidden" in s.points_removed and "same_xy" in s.points_removed
    assert s.points == len(cloud) and s.precision_met and "condition" in s.stage_seconds
    with pytest.raises(scanmesh.ParameterError, match="--up"):
        scanmesh.triangulate(cloud, up="w")


def test_the_stage_line_stops_after_any_stage():
    """run(until=STAGE) returns the state after that stage; the full line gives the Triangulation."""
    cloud = plane_cloud(5000)
    o = Options(precision=0.01, nseg=(4, 2))
    s = pipeline.run(cloud, 0, o, until="grid")
    assert s.mesh is not None and s.heights is None and s.mesh.nt == 16
    s = pipeline.run(cloud, 0, o, until="subdivide")
    assert s.refinement is not None and s.heights.error <= 0.01 and s.trim is None
    r = pipeline.run(cloud, 0, o)
    assert r.stats.triangles == len(r.triangles) and r.stats.precision_met


def test_the_kernels_run_compiled_and_a_stale_build_is_named(tmp_path):
    """Every kernel module is the extension Cython built from the source beside it (a test of
    plain Python would hide a build that does not compile), and a source edited since is named."""
    import hashlib
    import importlib
    import json

    from scanmesh import _kernels

    for name in _kernels.KERNELS:
        mod = importlib.import_module("scanmesh." + name.replace("/", "."))
        assert not mod.__file__.endswith(".py"), name
    assert _kernels.unbuilt() == []
    (tmp_path / "core").mkdir()
    src = tmp_path / "core" / "mesh.py"
    src.write_text("X = 1\n")
    assert "core/mesh" in _kernels.unbuilt(str(tmp_path))  # not built
    (tmp_path / "core" / "mesh.cpython-311-x86_64-linux-gnu.so").write_text("")
    digest = hashlib.sha256(src.read_bytes()).hexdigest()
    (tmp_path / "_built.json").write_text(json.dumps({"core/mesh": digest}))
    assert "core/mesh" not in _kernels.unbuilt(str(tmp_path))  # built from this source
    src.write_text("X = 2\n")
    assert "core/mesh" in _kernels.unbuilt(str(tmp_path))  # edited since


def test_the_compiled_constants_are_the_python_ones():
    """The integer constants the kernels size their C arrays by (core/*.pxd enums) equal layout.py's
    and tolerances.py's."""
    import re
    from pathlib import Path

    from scanmesh.core import layout, tolerances

    core = Path(scanmesh.__file__).parent / "core"
    for mod in (layout, tolerances):
        text = (core / (mod.__name__.rsplit(".", 1)[1] + ".pxd")).read_text()
        pairs = re.findall(r"^\s+([A-Z_0-9]+) = (\w+)$", text, re.M)
        assert len(pairs) > 5
        for name, value in pairs:
            assert getattr(mod, name) == int(value, 0), name


def test_importing_scanmesh_leaves_numpys_test_packages_unloaded_until_used():
    import subprocess
    import sys

    code = (
        "import sys, importlib.util, scanmesh\n"
        "names = ('numpy.f2py', 'numpy.testing')\n"
        "lazy = [n for n in names if isinstance(sys.modules[n], importlib.util._LazyModule)]\n"
        "import numpy as np\n"
        "np.testing.assert_allclose(1.0, 1.0)\n"
        "print(','.join(lazy), type(sys.modules['numpy.testing']).__name__)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["numpy.f2py,numpy.testing", "module"]
