"""The command line's words: each command's flags (defaults from options.DEFAULTS), and the
helpers every command shares to read them."""

import json

import numpy as np

from ..errors import ScanmeshError
from ..options import DEFAULTS, Options


def add_triangulate(sub):
    p = sub.add_parser("triangulate", help="turn a point cloud into an STL within a vertical tolerance")
    p.add_argument(
        "cloud", help="XYZ/TXT/CSV/ASC, PLY, LAS/LAZ, NPY, PCD, E57 point cloud, or a PNG/GeoTIFF/ESRI grid/SRTM DEM"
    )
    p.add_argument("-o", "--output", required=True, help="output mesh: .stl, .obj, .ply, .glb, .3mf or .xml (LandXML)")
    p.add_argument(
        "--precision",
        type=float,
        default=None,
        help="max vertical error, in the cloud's unit: mm unless the file says otherwise "
        f"(default {DEFAULTS.precision:g}; with --max-triangles, the finest error wanted, default none)",
    )
    p.add_argument(
        "--max-triangles",
        type=int,
        default=None,
        metavar="N",
        help="the finest mesh of at most N triangles (whole runs at precisions found by bisection)",
    )
    _add_mesh_options(p)
    add_input_options(p)
    add_condition_options(p)
    _add_tile_options(p)
    _add_output_options(p)
    p.add_argument("--json", default=None, help="write the metrics to this JSON file")
    p.add_argument(
        "--report",
        default=None,
        metavar="DIR",
        help="write DIR/report.html: summary, parameters, pictures and a 3D view, opens offline",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display and no summary")


def _add_mesh_options(p):
    """The paper's Table 1 and ours, their defaults from options.DEFAULTS."""
    d = DEFAULTS
    p.add_argument("--cells", default=d.cells, help="bucketing cells NXxNY (default 200 along the longer side)")
    p.add_argument("--nseg", default=d.nseg, help="initial grid rectangles NXxNY (default from --seg-length)")
    p.add_argument(
        "--seg-length",
        default=d.seg_length,
        help="initial segment length LX[xLY] (default 5, longer for sparse clouds)",
    )
    p.add_argument(
        "--area-min",
        type=float,
        default=d.area_min,
        help=f"area_min_tr, an area in the cloud's unit squared (default {d.area_min:g})",
    )
    p.add_argument(
        "--percent-subd",
        type=float,
        default=d.percent_subd,
        help=f"percent_subd, a fraction (default {d.percent_subd:.2f})",
    )
    p.add_argument(
        "--ratio-height",
        type=float,
        default=d.ratio_height,
        help=f"T_height/P_height limit (default {d.ratio_height:g})",
    )
    p.add_argument("--origin", default=None, help="X,Y,Z subtracted from the STL coordinates (default: automatic)")
    p.add_argument("--regular", action="store_true", help="stop after the initial regular triangulation")
    p.add_argument(
        "--below-noise",
        action="store_true",
        help="mesh even when the precision is so far below the data's noise that most points would be vertices",
    )
    p.add_argument(
        "--method",
        default=d.method,
        choices=["ours", "paper"],
        help="ours (default: meets the precision on any height field) or the paper's method exactly",
    )
    p.add_argument(
        "--min-hole",
        type=float,
        default=d.min_hole,
        metavar="D",
        help="empty regions enclosed by data narrower than D stay meshed (default 10 point spacings)",
    )


def _add_output_options(p):
    p.add_argument(
        "--format",
        default=None,
        choices=["stl", "obj", "ply", "glb", "3mf", "landxml"],
        help="the output's format (default: from -o's extension; none: STL)",
    )
    p.add_argument("--ascii", action="store_true", help="write an ASCII STL (default binary)")
    p.add_argument(
        "--print-size",
        default=None,
        metavar="W[xD]",
        help="write it at print size: the longer side W mm (or fitted in W x D), XY centred, the base at z 0, mm",
    )
    p.add_argument(
        "--z-scale",
        type=float,
        default=None,
        metavar="F",
        help="vertical exaggeration (before the base); a local frame",
    )
    p.add_argument(
        "--solid",
        action="store_true",
        help="close the mesh into a watertight solid: walls down from every boundary loop to a flat base",
    )
    p.add_argument("--base-z", type=float, default=None, metavar="Z", help="with --solid: the base's height")
    p.add_argument(
        "--base-thickness",
        type=float,
        default=None,
        metavar="T",
        help="with --solid: the base this far below the lowest vertex (default 10%% of the z range, "
        "at least one point spacing)",
    )


def _add_tile_options(p):
    p.add_argument(
        "--tiles",
        default=None,
        metavar="AUTO|NXxNY",
        help="mesh in tiles on Dask, the input streamed (AUTO: as many as --memory needs); the seams conform",
    )
    p.add_argument("--memory", default=None, help="with --tiles: the memory budget of the run, e.g. 4GB (default 4GB)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="with --tiles: a Dask scheduler (tcp://host:8786) whose workers share this file system "
        "(default: a local cluster, one worker per core)",
    )


def add_input_options(p):
    p.add_argument(
        "--units",
        default=None,
        choices=("mm", "cm", "m", "in", "ft", "us-ft"),
        help="the cloud's unit (default: what the file says, else metres for LAS, PCD, E57 and DEMs, "
        "millimetres for text, NPY and PLY)",
    )
    p.add_argument("--classes", default=None, help="LAS/LAZ: keep these classification codes, e.g. 2,9")
    p.add_argument("--returns", default="all", choices=["all", "first", "last"], help="LAS/LAZ: which returns to keep")
    p.add_argument(
        "--dem-encoding",
        default="auto",
        choices=["auto", "grey", "terrain-rgb"],
        help="rasters: how a pixel holds its height (auto: grey for one band, Terrain-RGB for RGB)",
    )
    p.add_argument(
        "--pixel-size",
        type=float,
        default=None,
        help="rasters: ground size of a pixel (default: the GeoTIFF's, else 1)",
    )


def add_condition_options(p):
    p.add_argument(
        "--up",
        default="+z",
        help="the tool axis of the cloud: +z (default), -z, +y, -y, +x, -x",
    )
    p.add_argument("--dedupe", action="store_true", help="collapse exactly repeated points")
    p.add_argument(
        "--remove-outliers",
        action="store_true",
        help="drop statistical outliers (mean distance to 8 neighbours > mean + 2 sigma), "
        "and the gross outliers the mesher names",
    )
    p.add_argument(
        "--top-surface",
        action="store_true",
        help="keep only points seen from the tool axis (drops vertical walls and undercuts, "
        "and the points the mesher finds no height field can hold)",
    )


def add_check(sub):
    p = sub.add_parser("check", help="measure any mesh against a cloud, trusting nothing of the mesher")
    p.add_argument("mesh", help="STL (binary or ASCII), OBJ, PLY, glTF binary, 3MF or LandXML mesh")
    p.add_argument("cloud", help="the point cloud the mesh should approximate")
    p.add_argument("--precision", type=float, default=None, help="fail (exit 1) when the max error exceeds this")
    p.add_argument(
        "--min-covered",
        type=float,
        default=0.999,
        help="fail (exit 1) when the mesh covers less of the cloud than this fraction (default 0.999)",
    )
    p.add_argument(
        "--solid",
        action="store_true",
        help="the mesh is a closed solid: check it is closed, manifold and outward, and measure its top",
    )
    p.add_argument(
        "--exclude",
        default=None,
        metavar="FILE.removed.npy",
        help="leave out (and count) the points triangulate left out: the .removed.npy beside its --json",
    )
    p.add_argument("--json", default=None, help="write every figure to this JSON file")
    p.add_argument("--origin", default=None, help="X,Y,Z added to the mesh (default: read from a scanmesh STL header)")
    add_input_options(p)
    add_condition_options(p)
    p.add_argument("--quiet", action="store_true", help="no summary")


def add_render(sub):
    p = sub.add_parser("render", help="pictures of a mesh: shaded view, triangles, and error against a cloud")
    p.add_argument("mesh", help="STL (binary or ASCII), OBJ, PLY, glTF binary, 3MF or LandXML mesh")
    p.add_argument("--cloud", default=None, help="a cloud to map the vertical error of")
    p.add_argument("-o", "--output", required=True, help="output PNG")
    p.add_argument("--precision", type=float, default=None, help="error colour scale and histogram line")
    p.add_argument("--origin", default=None, help="X,Y,Z added to the mesh (default: read from a scanmesh STL header)")
    add_input_options(p)
    p.add_argument("--up", default="+z", help="the tool axis of the cloud")


def add_toolpath(sub):
    p = sub.add_parser("toolpath", help="3-axis roughing and finishing G-code over a mesh (OpenCAMLib)")
    p.add_argument("mesh", help="STL (binary or ASCII), OBJ, PLY, glTF binary, 3MF or LandXML mesh, Z the tool axis")
    p.add_argument("-o", "--output", required=True, help="output G-code (.nc, .ngc, .gcode)")
    p.add_argument("--tool", default="ball:3", help="ball:D, flat:D or bull:D:R in mm (default ball:3)")
    p.add_argument("--strategy", default="parallel-x", help="finishing: parallel-x, parallel-y or waterline")
    p.add_argument("--stepover", type=float, default=0.2, help="distance between finishing lines (default 0.2)")
    p.add_argument("--sampling", type=float, default=0.1, help="largest step along a line (default 0.1)")
    p.add_argument("--step-down", type=float, default=1.0, help="z between roughing and waterline levels (1)")
    p.add_argument("--allowance", type=float, default=0.3, help="material roughing leaves on (default 0.3)")
    p.add_argument("--no-roughing", action="store_true", help="finishing only")
    p.add_argument("--stock", type=float, default=None, help="stock top Z (default mesh top + 1)")
    p.add_argument("--safe-z", type=float, default=None, help="rapid height (default stock top + 5)")
    p.add_argument("--feed", type=float, default=1000.0, help="cutting feed, mm/min (default 1000)")
    p.add_argument("--plunge-feed", type=float, default=300.0, help="plunge feed, mm/min (default 300)")
    p.add_argument("--rapid", type=float, default=5000.0, help="rapid rate for the time estimate (5000)")
    p.add_argument("--spindle", type=float, default=12000.0, help="spindle speed, rpm (0: no spindle word)")
    p.add_argument("--dialect", default="linuxcnc", help="linuxcnc, grbl or fanuc (default linuxcnc)")
    p.add_argument("--preview", default=None, help="write a PNG of the path over the mesh")
    p.add_argument("--json", default=None, help="write every figure to this JSON file")
    p.add_argument("--origin", default=None, help="X,Y,Z the mesh is relative to (default: its STL header's)")
    p.add_argument("--quiet", action="store_true", help="no progress display and no summary")


def add_sample(sub):
    from ..tools.samples import SAMPLES

    p = sub.add_parser("sample", help="write a synthetic benchmark cloud")
    p.add_argument("name", choices=sorted(SAMPLES))
    p.add_argument("-n", type=float, default=None, help="number of points (default: the paper's)")
    p.add_argument("-o", "--output", required=True, help="output cloud (.npy, .xyz/.txt/.csv, .ply)")
    p.add_argument("--noise", type=float, default=0.0, help="Gaussian z noise sigma in mm")
    p.add_argument("--outliers", type=float, default=0.0, help="fraction of points made outliers")
    p.add_argument("--seed", type=int, default=0)


def load_options(args):
    classes = None
    if args.classes:
        try:
            classes = [int(c) for c in args.classes.split(",")]
        except ValueError:
            raise ScanmeshError(f"--classes must be comma-separated integers, got {args.classes!r}") from None
    return dict(classes=classes, returns=args.returns, dem_encoding=args.dem_encoding, pixel_size=args.pixel_size)


def parse_origin(text):
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != 3 or not np.all(np.isfinite(vals)):
        raise ScanmeshError(f"--origin must be X,Y,Z numbers, got {text!r}")
    return tuple(vals)


def write_json(path, data):
    from ..io.outputs import atomic_write
    from ..stats import json_safe

    text = json.dumps(json_safe(data), indent=2, sort_keys=True, allow_nan=False).encode()  # NaN is not JSON: null
    atomic_write(path, lambda fh: fh.write(text))


def check_before_reading(args):
    """Every parameter that can be wrong whatever the cloud, refused before a 50 M-line file is read."""
    from ..io.axes import up_axis
    from ..io.load import check_load_options

    up_axis(args.up)
    opts = load_options(args)  # --classes
    check_load_options(opts["returns"], opts["dem_encoding"], opts["pixel_size"])
    parse_origin(args.origin)
    if args.command != "triangulate":
        return
    if args.tiles is None and (args.memory is not None or args.scheduler is not None):
        raise ScanmeshError("--memory and --scheduler go with --tiles")
    if args.tiles is not None:
        from ..tiles.plan import parse_memory, parse_tiles

        parse_tiles(args.tiles)
        parse_memory(args.memory)
    if args.precision is None and args.max_triangles is None:
        args.precision = DEFAULTS.precision
    mesh_options(args).check()
    check_output_options(args)


def check_output_options(args):
    """The output's format and the solid's options, refused before any work."""
    from ..io.writers import output_format, stl_origin_fits
    from ..tools.solid import check_base

    if output_format(args.output, args.format, args.ascii, args.solid) == "stl" and getattr(args, "origin", None):
        stl_origin_fits(parse_origin(args.origin), None)  # the unit is not known yet: mm, the shortest
    if not args.solid and (args.base_z is not None or args.base_thickness is not None):
        raise ScanmeshError("--base-z and --base-thickness go with --solid")
    check_base(args.base_z, args.base_thickness)
    from ..tools.printed import check_z_scale, parse_print_size

    parse_print_size(args.print_size)
    check_z_scale(args.z_scale)


def write_options(args, units):
    """The keywords of Triangulation.write from the command line."""
    return dict(
        fmt=args.format,
        ascii=args.ascii,
        units=units,
        solid=args.solid,
        base_z=args.base_z,
        base_thickness=args.base_thickness,
        print_size=args.print_size,
        z_scale=args.z_scale,
    )


def mesh_options(args, meta=None):
    """triangulate's Options from the command line: --top-surface and --remove-outliers condition the
    cloud and leave out of the error what the mesher names; a raster's pixel size from its reader."""
    raster = tuple(meta["pixel_size"]) if meta is not None and "raster_shape" in meta else None
    return Options(
        precision=args.precision,
        cells=args.cells,
        nseg=args.nseg,
        seg_length=args.seg_length,
        area_min=args.area_min,
        percent_subd=args.percent_subd,
        ratio_height=args.ratio_height,
        origin=parse_origin(args.origin),
        regular=args.regular,
        method=args.method,
        min_hole=args.min_hole,
        max_triangles=args.max_triangles,
        below_noise=args.below_noise,
        remove_non_height_field=args.top_surface,
        remove_outliers=args.remove_outliers,
        raster=raster,
        **_conditioning(args),
    )


def condition_options(args):
    """The conditioning of check and render (as triangulate's, so both read the same cloud)."""
    return Options(precision=args.precision, **_conditioning(args))


def _conditioning(args):
    return dict(
        up=args.up,
        dedupe=getattr(args, "dedupe", False),
        outlier_filter=getattr(args, "remove_outliers", False),
        top_surface=getattr(args, "top_surface", False),
    )
