"""What a command shows: the live status line, and the closing tables in the paper's terms."""

import sys

from ..io.conventions import unit_label


class Progress:
    """Live status line on stderr: stage, triangles so far, error against precision."""

    def __init__(self, precision, quiet):
        self.precision = precision
        self.unit = "mm"  # the cloud's, once it is read
        self.status = None
        if not quiet and sys.stderr.isatty():
            from rich.console import Console

            self.status = Console(stderr=True).status("reading")
            self.status.start()

    def __call__(self, stage, triangles=0, round=0, error=None, **_):
        if self.status is None:
            return
        goal = "" if self.precision is None else f" / {self.precision:g}"
        err = "" if error is None else f", error {error:.5g}{goal} {self.unit}"
        self.status.update(f"{stage}: round {round}, {triangles:,} triangles{err}")

    def stop(self):
        if self.status is not None:
            self.status.stop()


class StageProgress:
    """Live "stage: done of total" line on stderr for long toolpath runs."""

    def __init__(self, quiet):
        self.status = None
        if not quiet and sys.stderr.isatty():
            from rich.console import Console

            self.status = Console(stderr=True).status("reading")
            self.status.start()

    def __call__(self, stage, done=0, total=0):
        if self.status is not None:
            self.status.update(f"{stage}: {done:,} of {total:,}")

    def stop(self):
        if self.status is not None:
            self.status.stop()


def summary(stats, path):
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"scanmesh -> {path}", show_header=False)
    t.add_column("", style="bold")
    t.add_column("")
    ok = "met" if stats.precision_met else "NOT met"
    unit = unit_label(stats.units)
    t.add_row(f"Error ({unit})", f"{stats.error:.5f}  (precision {stats.precision:g}: {ok})")
    t.add_row(f"Vertex error ({unit})", vertex_text(stats))
    t.add_row("Number of triangles and vertices", f"{stats.triangles:,}  {stats.vertices:,}")
    if stats.output_format:
        t.add_row("Written", written_text(stats))
    if getattr(stats, "printed", None):
        p = stats.printed
        size = " x ".join(f"{c:.1f}" for c in p["size_mm"])
        t.add_row(
            "Print size", f"{size} mm; 1 mm is {p['ground_units_per_mm']:.6g} {p['ground_unit']}, z x{p['z_scale']:g}"
        )
    if stats.max_triangles is not None:
        t.add_row("Triangle budget", f"{stats.max_triangles:,} ({stats.budget_runs} runs searched the precision)")
    t.add_row("Ratio T_height/P_height", f"{stats.ratio_height_max:.2f}")
    t.add_row("Points covered", f"{stats.points_covered:,} of {stats.points:,} ({100 * stats.covered_fraction:.3f}%)")
    if stats.unreachable_triangles:
        t.add_row(
            "Precision not reachable here",
            f"{stats.unreachable_triangles} triangles ({stats.unreachable_points:,} points), "
            f"max error {stats.unreachable_max_error:.5f}",
        )
    removed = {k: v for k, v in stats.points_removed.items() if v}
    if removed:
        t.add_row("Points removed", ", ".join(f"{k} {v:,}" for k, v in removed.items()))
    if stats.units or stats.units_source:
        source = f" ({stats.units_source})" if stats.units_source else ""
        t.add_row("Coordinate units", f"{unit_label(stats.units)}{source}")
    if stats.non_height_field_points or stats.outlier_points:
        t.add_row("Points no height field holds", named_text(stats))
    if stats.pinned_points:
        t.add_row("Points pinned as vertices", f"{stats.pinned_points:,}")
    if stats.min_hole is not None and stats.gaps_meshed is not None:
        t.add_row(
            "Holes",
            f"{stats.holes_opened} opened; {stats.gaps_meshed} gaps narrower than "
            f"--min-hole {stats.min_hole:.4g} ({10:g} point spacings by default) stay meshed",
        )
    if stats.precision_below_noise or not stats.precision_met:
        t.add_row(
            "Precision the data supports",
            f"about {stats.supported_precision:g} (noise RMS {stats.noise_rms:.3g} from local quadratic fits)",
        )
    if any(stats.origin):
        fmt = (getattr(stats, "output_format", None) or "stl").upper()
        t.add_row(f"{fmt} origin", ", ".join(f"{v:g}" for v in stats.origin))
    stages = "  ".join(f"{k} {v:.2f}" for k, v in stats.stage_seconds.items())
    t.add_row("Processing time", f"{stats.seconds:.2f} s  ({stages})")
    Console().print(t)


def vertex_text(stats):
    """The other side: the mesh's vertices against the data's own surface."""
    text = f"{stats.max_vertex_error:.5f} over {stats.vertices_measured:,} vertices inside the data"
    if stats.vertices_outside:
        text += f"; {stats.vertices_outside:,} outside it within their points' range"
        if stats.vertex_outside_excess > 0:
            text += f" ({stats.vertex_outside_excess:.3g} beyond at most)"
    if stats.vertices_over:
        text += f"; {stats.vertices_over:,} over the precision"
    return text


def named_text(stats):
    parts = []
    if stats.non_height_field_points:
        parts.append(
            f"{stats.non_height_field_points:,} at the same XY as points more than twice the precision "
            "away in z (walls, overhangs): --top-surface drops them"
        )
    if stats.outlier_points:
        parts.append(f"{stats.outlier_points:,} gross outliers: --remove-outliers drops them")
    return "; ".join(parts)


def written_text(stats):
    """One line: the output's format and unit, and a solid's figures."""
    what = f"{stats.output_format.upper()} in {stats.output_units}, "
    b = stats.solid
    if b is None:
        return what + "the top surface"
    return what + (
        f"a closed solid: {b['triangles']:,} triangles ({b['wall_triangles']:,} walls, {b['base_triangles']:,} base), "
        f"base at z {b['base_z']:.6g}, volume {b['volume']:.6g} {stats.output_units}\u00b3"
    )


def print_check(r):
    """The referee's figures as a table on stdout."""
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"scanmesh check: {'PASSED' if r['passed'] else 'FAILED'}", show_header=False)
    t.add_column("", style="bold")
    t.add_column("")
    t.add_row("Facets / vertices / boundary edges", f"{r['triangles']:,} / {r['vertices']:,} / {r['boundary_edges']:,}")
    prec = (
        ""
        if r["precision"] is None
        else f"  (precision {r['precision']:g}: {r['points_over_precision']:,} points over)"
    )
    t.add_row("Max / RMS vertical error", f"{r['max_error']:.6f} / {r['rms_error']:.6f}{prec}")
    if r["worst_point"] is not None:
        t.add_row("Worst point", ", ".join(f"{c:.6f}" for c in r["worst_point"]))
    over = "" if r["vertices_over"] is None else f"; {r['vertices_over']:,} vertices over the precision"
    t.add_row(
        "Vertex error (against the data)",
        f"{r['max_vertex_error']:.6f} over {r['vertices_measured']:,} vertices inside the data "
        f"({r['data_surface']}); {r['vertices_outside']:,} outside it, at most "
        f"{r['vertex_outside_excess']:.3g} beyond their facets' points{over}",
    )
    t.add_row(
        "Covered points",
        f"{r['points_covered']:,} of {r['points']:,} ({100 * r['covered_fraction']:.3f}%; "
        f"at least {100 * r['min_covered']:g}% to pass)",
    )
    if r.get("exclude"):
        unmatched = r["exclude_unmatched"]
        t.add_row("Points excluded", f"{r['points_excluded']:,} ({unmatched:,} of the file's matched none)")
    if r["nonfinite_facets"]:
        t.add_row("Facets with NaN or infinite corners", f"{r['nonfinite_facets']:,} (the mesh is invalid)")
    t.add_row(
        "Overlaps / T-junctions / non-manifold", f"{r['overlaps']} / {r['t_junctions']} / {r['non_manifold_edges']}"
    )
    t.add_row(
        "Degenerate / downward / bad normals",
        f"{r['degenerate_facets']} / {r['downward_facets']} / {r['normals_disagree']}",
    )
    t.add_row("Overreach (mesh area over empty XY)", f"{100 * r['overreach_fraction']:.3f}%")
    if r.get("solid"):
        b = r["solid"]
        t.add_row(
            "Solid: closed / manifold / outward",
            f"{_yes(b['closed'])} / {_yes(b['manifold'])} / {_yes(b['outward'])}; volume {b['volume']:.6g}; "
            f"{b['top_facets']:,} top facets measured, {b['side_and_base_facets']:,} walls and base not",
        )
    if not r.get("solid") and r["boundary_edges"] == 0 and r["downward_facets"]:
        t.add_row("A closed mesh", "facets face down and walls stand vertical: check a solid with --solid")
    if r["holes"]:
        sizes = ", ".join(f"{h['width']:.4g}" for h in r["hole_sizes"][:8])
        t.add_row("Holes (interior loops)", f"{r['holes']}; narrowest widths {sizes}")
    else:
        t.add_row("Holes (interior loops)", "none")
    Console().print(t)


def _yes(flag):
    return "yes" if flag else "NO"


def print_toolpath(f):
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"scanmesh toolpath: {f['output']}", show_header=False)
    t.add_column("", style="bold")
    t.add_column("")
    t.add_row("Tool and strategy", f"{f['tool']}, {f['strategy']}, stepover {f['stepover']:g}, {f['dialect']}")
    t.add_row("Facets", f"{f['facets']:,}")
    t.add_row(
        "Cutter locations",
        f"{f['cutter_locations']:,} ({f['roughing_passes']} roughing, {f['finishing_passes']} finishing passes)",
    )
    t.add_row(
        f"Path length ({f['unit']})",
        f"{f['path_length']:,.1f} (cut {f['cut_length']:,.1f}, plunge "
        f"{f['plunge_length']:,.1f}, rapid {f['rapid_length']:,.1f})",
    )
    t.add_row("Estimated machining time", f"{f['machining_minutes']:.1f} min at feed {f['feed']:g}")
    t.add_row(
        "Computing time",
        f"{f['seconds']:.2f} s  (" + "  ".join(f"{k} {v:.2f}" for k, v in f["stage_seconds"].items()) + ")",
    )
    Console().print(t)
