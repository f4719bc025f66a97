"""Fuzzing the mesh readers and the command's parameters: no traceback, no hang, no exit 0 with a mesh check rejects.

The cloud readers (text, PLY, PCD) are fuzzed in test_readers.py.
"""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scanmesh.cli import main
from scanmesh.errors import InputError
from scanmesh.io.meshes import read_mesh
from scanmesh.tools.samples import sample, write_cloud

FUZZ = settings(
    max_examples=60, deadline=5000, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
_GOOD_ASCII = (
    b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
    b"endsolid t\n"
)


def _only_input_errors(path):
    try:
        facets, normals, header = read_mesh(path)
    except InputError:
        return
    assert facets.ndim == 3 and facets.shape[1:] == (3, 3) and len(facets) > 0


@FUZZ
@given(st.binary(max_size=600), st.integers(0, 300))
def test_fuzz_binary_stl(tmp_path, tail, cut):
    rec = np.zeros(3, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    rec["v"] = np.random.default_rng(1).random((3, 3, 3))
    good = b"x" * 80 + np.uint32(3).tobytes() + rec.tobytes()
    p = tmp_path / "f.stl"
    p.write_bytes(good[:cut] + tail if cut < len(good) else good + tail)
    _only_input_errors(p)


@FUZZ
@given(st.binary(max_size=200), st.integers(0, len(_GOOD_ASCII)), st.booleans())
def test_fuzz_ascii_stl(tmp_path, tail, cut, upper):
    good = _GOOD_ASCII.upper() if upper else _GOOD_ASCII
    p = tmp_path / "f.stl"
    p.write_bytes(good[:cut] + tail)
    _only_input_errors(p)


@FUZZ
@given(
    st.lists(
        st.sampled_from(["v", "f", "vn", "1", "-1", "2", "3", "-4", "0", "0.5", "1e999", "nan", "1/2/3", "#", "x"]),
        max_size=60,
    ),
    st.integers(1, 6),
)
def test_fuzz_obj(tmp_path, tokens, width):
    lines = [" ".join(tokens[i : i + width]) for i in range(0, len(tokens), width)]
    p = tmp_path / "f.obj"
    p.write_text("\n".join(lines))
    _only_input_errors(p)


@pytest.fixture(scope="module")
def small_cloud(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzzcli")
    write_cloud(d / "c.xyz", sample("first", 3000, seed=9) * [0.2, 0.2, 0.2])
    return d


_NUMBERS = st.one_of(
    st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1e999", "1e-300", "0.5", "1", "7", "abc", "", "2x3", "0x0"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)
_OPTIONS = st.dictionaries(
    st.sampled_from(
        [
            "--precision",
            "--nseg",
            "--cells",
            "--seg-length",
            "--area-min",
            "--percent-subd",
            "--ratio-height",
            "--min-hole",
            "--origin",
            "--pixel-size",
        ]
    ),
    _NUMBERS,
    max_size=3,
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_OPTIONS, st.sampled_from(["ours", "paper"]), st.booleans())
def test_fuzz_triangulate_parameters(small_cloud, options, method, top):
    d = small_cloud
    argv = ["triangulate", str(d / "c.xyz"), "-o", str(d / "o.stl"), "--json", str(d / "o.json"), "--quiet"]
    for k, v in options.items():
        argv.append(f"{k}={v}")
    argv += ["--method", method] + (["--top-surface"] if top else [])
    for p in (d / "o.stl", d / "o.json"):
        p.unlink(missing_ok=True)
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusal of a value it cannot convert: exit status 2
        code = exc.code
    assert code in (0, 1, 2)
    if code == 2:
        assert not (d / "o.stl").exists()
        return
    stats = json.loads((d / "o.json").read_text())
    checked = main(
        ["check", str(d / "o.stl"), str(d / "c.xyz"), "--precision", str(stats["precision"]), "--quiet"]
        + (["--top-surface"] if top else [])
    )
    if code == 0:
        assert checked == 0, argv  # exit 0 promises a mesh the referee accepts
