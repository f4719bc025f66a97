"""Every output format, read back by an independent library (trimesh, plyfile, pygltflib, lib3mf, the
standard library's XML), holds the vertices and triangles of the STL; our own readers (check,
render, toolpath) read each one back; the format comes from -o's extension or --format."""

import json
import os
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest

from helpers import needs
from scanmesh import triangulate
from scanmesh.cli import main
from scanmesh.io.conventions import facing_up
from scanmesh.io.meshes import open_mesh
from scanmesh.tools.samples import sample

FORMATS = ("stl", "obj", "ply", "glb", "3mf", "xml")
UTM = np.array([512_345.0, 4_123_456.0, 250.0])  # coordinates float32 cannot hold: an origin is needed


@pytest.fixture(scope="module")
def cloud():
    return _second() + UTM


def _second():
    """20,000 points of the ``second`` surface (holes and a trimmed outline)."""
    return sample("second", 20000, seed=3)


@pytest.fixture(scope="module")
def result(cloud):
    return triangulate(cloud, precision=0.05)


@pytest.fixture(scope="module")
def written(result, tmp_path_factory):
    d = tmp_path_factory.mktemp("formats")
    for ext in FORMATS:
        result.write(d / f"m.{ext}", units="metre")
    return d


def _absolute(result):
    """The vertices in the cloud's frame and the triangles as the surface writers turn them (up)."""
    return result.vertices + result.stats.origin, facing_up(result.vertices, result.triangles)


def _stl_facets(path):
    import trimesh

    mesh = trimesh.load(path, process=False)
    return np.asarray(mesh.vertices)[np.asarray(mesh.faces)]


def test_the_result_has_an_origin(result):
    assert np.any(result.stats.origin)  # the UTM coordinates made one: each format must carry it


def test_stl_read_by_trimesh_holds_the_triangles(result, written):
    needs("trimesh", "test")
    v, t = result.vertices, facing_up(result.vertices, result.triangles)
    got = _stl_facets(written / "m.stl")
    assert np.array_equal(got, v[t].astype(np.float32).astype(np.float64))


def test_obj_read_by_trimesh_holds_the_vertices_relative_to_the_stated_origin(result, written):
    # as the STL: a float32 reader (PrusaSlicer, FreeCAD) keeps every digit of a UTM mesh
    trimesh = needs("trimesh", "test")
    mesh = trimesh.load(written / "m.obj", process=False, maintain_order=True)
    v, t = _absolute(result)
    vertices = np.asarray(mesh.vertices)
    assert np.array_equal(vertices, result.vertices)  # %.17g: the float64 values exactly
    assert np.array_equal(vertices.astype(np.float32).astype(np.float64), vertices)  # float32 holds them
    assert np.array_equal(np.asarray(mesh.faces), t)
    origin = ",".join("%.17g" % o for o in result.stats.origin)
    assert (written / "m.obj").read_text().startswith(f"# scanmesh OBJ, units m. origin {origin};")


def test_ply_read_by_plyfile_holds_double_vertices_relative_to_the_stated_origin(result, written):
    import plyfile

    ply = plyfile.PlyData.read(str(written / "m.ply"))
    assert not ply.text and ply.byte_order == "<"
    vert = ply["vertex"].data
    assert vert.dtype["x"] == np.dtype("<f8")
    v, t = _absolute(result)
    assert np.array_equal(np.column_stack([vert["x"], vert["y"], vert["z"]]), result.vertices)
    assert np.array_equal(np.vstack(ply["face"].data["vertex_indices"]), t)
    origin = ",".join("%.17g" % o for o in result.stats.origin)
    assert ply.comments[0].startswith(f"scanmesh PLY, units m. origin {origin};")


def test_glb_read_by_pygltflib_places_the_vertices_in_metres(result, written):
    g = needs("pygltflib", "formats")
    gltf = g.GLTF2().load_binary(str(written / "m.glb"))
    blob = gltf.binary_blob()
    prim = gltf.meshes[0].primitives[0]
    acc = gltf.accessors[prim.attributes.POSITION]
    view = gltf.bufferViews[acc.bufferView]
    assert acc.componentType == g.FLOAT
    pos = np.frombuffer(blob, np.float32, acc.count * 3, view.byteOffset).reshape(-1, 3).astype(np.float64)
    iacc = gltf.accessors[prim.indices]
    iview = gltf.bufferViews[iacc.bufferView]
    assert iacc.componentType == g.UNSIGNED_INT
    idx = np.frombuffer(blob, np.uint32, iacc.count, iview.byteOffset).reshape(-1, 3)
    assert prim.attributes.NORMAL is not None
    v, t = _absolute(result)
    assert np.array_equal(idx, t)
    # the node turns Z-up into glTF's Y-up and moves the part to its place: (x, y, z) -> (x, z, -y)
    node = gltf.nodes[gltf.scenes[0].nodes[0]]
    yup = pos[:, [0, 2, 1]] * [1, 1, -1] + node.translation
    world = yup[:, [0, 2, 1]] * [1, -1, 1]
    assert np.allclose(world, v, rtol=0, atol=1e-9 * np.abs(v).max() + 1e-6)
    assert np.allclose(pos, result.vertices, rtol=1e-7, atol=1e-6)  # float32 of the local coordinates
    assert gltf.asset.extras["scanmesh"]["metres_per_unit"] == 1.0


def test_3mf_read_by_lib3mf_holds_the_triangles_and_the_unit(result, written):
    lib3mf = needs("lib3mf", "formats")
    wrapper = lib3mf.get_wrapper()
    model = wrapper.CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(written / "m.3mf"))
    assert model.GetUnit() == lib3mf.ModelUnit.Meter
    objects = model.GetMeshObjects()
    assert objects.MoveNext()
    mesh = objects.GetCurrentMeshObject()
    pos = np.array([list(p.Coordinates) for p in mesh.GetVertices()], np.float64)
    tri = np.array([list(t.Indices) for t in mesh.GetTriangleIndices()], np.int64)
    _, t = _absolute(result)
    assert np.array_equal(tri, t)
    # text with float32's nine significant digits at the part's size: within one float32 step
    step = np.spacing(np.float32(np.abs(result.vertices).max()))
    assert np.abs(pos - result.vertices).max() <= step
    with zipfile.ZipFile(written / "m.3mf") as z:
        model_xml = z.read("3D/3dmodel.model").decode()
    assert "origin %.17g," % result.stats.origin[0] in model_xml


def test_landxml_read_by_elementtree_holds_the_cloud_frame(result, written):
    root = ElementTree.parse(written / "m.xml").getroot()
    ns = {"l": "http://www.landxml.org/schema/LandXML-1.2"}
    assert root.get("version") == "1.2"
    assert root.find("l:Units/l:Metric", ns).get("linearUnit") == "meter"
    definition = root.find("l:Surfaces/l:Surface/l:Definition", ns)
    assert definition.get("surfType") == "TIN"
    points = {p.get("id"): [float(c) for c in p.text.split()] for p in definition.findall("l:Pnts/l:P", ns)}
    faces = np.array([[int(i) for i in f.text.split()] for f in definition.findall("l:Faces/l:F", ns)])
    v, t = _absolute(result)
    pne = np.array([points[str(k + 1)] for k in range(len(points))])
    assert np.array_equal(pne[:, [1, 0, 2]], v)  # northing easting elevation, in full
    assert np.array_equal(faces - 1, t)


@pytest.mark.parametrize("ext", FORMATS)
def test_our_reader_reads_each_format_back_as_the_stl(result, written, ext):
    stl = open_mesh(written / "m.stl")
    got = open_mesh(written / f"m.{ext}")
    assert got.unit == "m"
    a = stl.facets + stl.origin
    b = got.facets + got.origin
    assert b.shape == a.shape
    assert np.allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max())  # float32 coordinates, placed alike


@pytest.mark.parametrize("ext", FORMATS)
def test_check_measures_each_format_against_the_cloud(result, written, cloud, ext, tmp_path, capsys):
    np.save(tmp_path / "c.npy", cloud)
    cj = tmp_path / "c.json"
    argv = ["check", str(written / f"m.{ext}"), str(tmp_path / "c.npy"), "--precision", "0.05", "--json", str(cj)]
    code = main([*argv, "--units", "m"])  # written in metres; an .npy states no unit (mm)
    c = json.loads(cj.read_text())
    assert code == 0, capsys.readouterr().out
    assert c["triangles"] == len(result.triangles) and c["max_error"] <= 0.05


def test_feet_are_stated_in_each_format(tmp_path):
    pts = _second()[:5000] / 0.3048
    r = triangulate(pts, precision=0.5)
    for ext in FORMATS:
        r.write(tmp_path / f"f.{ext}", units="foot")
        assert open_mesh(tmp_path / f"f.{ext}").unit == "ft", ext
    root = ElementTree.parse(tmp_path / "f.xml").getroot()
    assert root.find("{http://www.landxml.org/schema/LandXML-1.2}Units/{*}Imperial").get("linearUnit") == "foot"
    with zipfile.ZipFile(tmp_path / "f.3mf") as z:
        assert 'unit="foot"' in z.read("3D/3dmodel.model").decode()
    g = needs("pygltflib", "formats")
    gltf = g.GLTF2().load_binary(str(tmp_path / "f.glb"))
    assert gltf.asset.extras["scanmesh"]["metres_per_unit"] == 0.3048
    span = np.array(gltf.accessors[0].max) - np.array(gltf.accessors[0].min)
    assert span[0] == pytest.approx(0.3048 * np.ptp(r.vertices[:, 0]), rel=1e-6)  # metres, as glTF requires


def test_the_cli_writes_the_format_of_the_extension_or_of_format(tmp_path, capsys):
    cloud = tmp_path / "c.npy"
    np.save(cloud, sample("first", 3000))
    assert (
        main(["triangulate", str(cloud), "-o", str(tmp_path / "m.glb"), "--quiet", "--json", str(tmp_path / "j")]) == 0
    )
    assert (tmp_path / "m.glb").read_bytes()[:4] == b"glTF"
    j = json.loads((tmp_path / "j").read_text())
    assert j["output_format"] == "glb" and j["output_units"] == "mm" and "solid" not in j
    assert main(["triangulate", str(cloud), "-o", str(tmp_path / "m.mesh"), "--format", "ply", "--quiet"]) == 0
    assert (tmp_path / "m.mesh").read_bytes()[:3] == b"ply"
    assert main(["triangulate", str(cloud), "-o", str(tmp_path / "noext"), "--quiet"]) == 0
    assert len((tmp_path / "noext").read_bytes()) == 84 + 50 * j["triangles"]  # no extension: binary STL


@pytest.mark.parametrize(
    "argv, words",
    [
        (["-o", "m.gltf"], "cannot tell the format"),
        (["-o", "m.obj", "--ascii"], "--ascii is for STL only"),
        (["-o", "m.stl", "--base-z", "0"], "go with --solid"),
        (["-o", "m.stl", "--solid", "--base-z", "0", "--base-thickness", "1"], "not both"),
        (["-o", "m.stl", "--solid", "--base-thickness", "-1"], "must be a positive number"),
        (["-o", "m.stl", "--solid", "--base-z", "nan"], "finite"),
    ],
)
def test_wrong_output_options_are_refused_before_reading(argv, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.xyz").write_text("0 0 0\n1 0 0\n0 1 0\n")
    code = main(["triangulate", "c.xyz", *argv])
    assert code == 2 and words in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["c.xyz"]


def test_a_base_above_the_mesh_is_refused_and_nothing_is_written(tmp_path, capsys):
    cloud = tmp_path / "c.npy"
    np.save(cloud, sample("first", 3000))
    code = main(["triangulate", str(cloud), "-o", str(tmp_path / "m.stl"), "--solid", "--base-z", "1e6", "--quiet"])
    assert code == 2 and "must be below the mesh's lowest vertex" in capsys.readouterr().err
    assert not (tmp_path / "m.stl").exists()
