"""Markdown report and PNG plots from benchmarks/run.py's results."""

import os

import numpy as np

from paper import PAPER, PAPER_REDUCTION, PAPER_TIME, PAPER_TRIANGLES


def _yes(ok):
    return "yes" if ok else "**no**"


def _fmt_case(nseg):
    return f"{nseg[0]}x{nseg[1]}"


def _table_section(name, sec, lines):
    spec = PAPER[name]
    rows = sec.get("table")
    if not rows:
        return
    lines += [
        f"### `{name}`: the paper's {'Table 3' if name == 'first' else 'Table 7' if name == 'second' else 'Table 9'}",
        "",
    ]
    head = "| | " + " | ".join(f"Case {i + 1}: Nseg {_fmt_case(c)}" for i, c in enumerate(spec["cases"])) + " |"
    lines += [head, "|---" * (len(spec["cases"]) + 1) + "|"]
    per_case = len(spec["precisions"]) + 1
    by_case = [rows[i * per_case : (i + 1) * per_case] for i in range(len(spec["cases"]))]
    for k, label in enumerate(["Regular triangulation"] + [f"Precision = {p} mm" for p in spec["precisions"]]):
        lines.append(f"| **{label}** |" + " |" * len(spec["cases"]))
        cells = [r[k] for r in by_case]
        lines.append(
            "| Error (mm, checked) | "
            + " | ".join(f"{c['error']:.5f}" + ("" if k == 0 or c["met"] else " (not met)") for c in cells)
            + " |"
        )
        lines.append(
            "| Triangles, vertices | " + " | ".join(f"{c['triangles']:,} {c['vertices']:,}" for c in cells) + " |"
        )
        if k > 0:
            p = spec["precisions"][k - 1]
            lines.append("| Paper's triangles | " + " | ".join(f"{t:,}" for t in PAPER_TRIANGLES[name][p]) + " |")
        paper = sec.get("table_paper")
        if k > 0 and paper:
            pc = [paper[i * len(spec["precisions"]) + k - 1] for i in range(len(spec["cases"]))]
            lines.append(
                "| `--method paper`: error, triangles | "
                + " | ".join(f"{c['error']:.5f}{'' if c['met'] else ' (not met)'}, {c['triangles']:,}" for c in pc)
                + " |"
            )
        lines.append("| Ratio T_height/P_height | " + " | ".join(f"{c['ratio']:.2f}" for c in cells) + " |")
        lines.append("| Covered points | " + " | ".join(f"{100 * c['covered']:.3f}%" for c in cells) + " |")
        if k > 0:
            lines.append("| Unreachable triangles | " + " | ".join(str(c["unreachable"]) for c in cells) + " |")
        lines.append("| Time (s) | " + " | ".join(f"{c['seconds']:.2f}" for c in cells) + " |")
        if k > 0:
            p = spec["precisions"][k - 1]
            lines.append("| Paper's time (s, 10-core i9) | " + " | ".join(str(t) for t in PAPER_TIME[name][p]) + " |")
    lines.append("")


def _regular_section(name, sec, lines):
    reg = sec.get("smallest_regular")
    rows = sec.get("table")
    if not reg or not rows:
        return
    spec = PAPER[name]
    per_case = len(spec["precisions"]) + 1
    lines += [
        f"### `{name}`: reduction against the smallest regular grid ({'Table 4' if name == 'first' else 'Table 8'})",
        "",
        "The smallest proportional Nseg whose regular triangulation the referee finds within the precision "
        "(bisection), and the reduction in triangles of each adaptive case against it.",
        "",
        "| precision | smallest regular grid | triangles | "
        + " | ".join(f"reduction, case {i + 1}" for i in range(len(spec["cases"])))
        + " |",
        "|---|---|---|" + "---|" * len(spec["cases"]),
    ]
    for j, p in enumerate(spec["precisions"]):
        best = reg.get(str(p))
        if best is None:
            lines.append(f"| {p} | none up to 2048 | | |")
            continue
        red = []
        for i in range(len(spec["cases"])):
            m = rows[i * per_case + 1 + j]
            red.append(f"{100 * (1 - m['triangles'] / best['triangles']):.1f}%" + ("" if m["met"] else " (not met)"))
        lines.append(f"| {p} | {_fmt_case(best['nseg'])} | {best['triangles']:,} | " + " | ".join(red) + " |")
    if name in PAPER_REDUCTION:
        lines.append(
            "| paper, 0.005 | "
            + ("500x250 | 250,000 | " if name == "first" else "700x350 | 377,231 | ")
            + " | ".join(f"{r}%" for r in PAPER_REDUCTION[name])
            + " |"
        )
    lines.append("")


def _sweep_section(sec, lines):
    if "area_min" not in sec:
        return
    reg = sec["sweep_regular"]
    for key, title, unit in (
        ("area_min", "Table 5: area_min_tr", " mm^2"),
        ("percent_subd", "Table 6: percent_subd", ""),
    ):
        paper = [8173, 8433, 8586, 8904, 9448] if key == "area_min" else [8972, 9030, 9044, 9448, 9978]
        lines += [
            f"### `second`, precision 0.05, Nseg 60x30: {title}",
            "",
            "| value | triangles | vertices | checked error | covered | overreach | paper's triangles |",
            "|---|---|---|---|---|---|---|",
            f"| regular | {reg['triangles']:,} | {reg['vertices']:,} | {reg['error']:.5f} "
            f"| {100 * reg['covered']:.3f}% | {100 * reg['overreach']:.2f}% | 2,956 |",
        ]
        for row, pt in zip(sec[key], paper, strict=False):
            lines.append(
                f"| {row['value']}{unit} | {row['triangles']:,} | {row['vertices']:,} | {row['error']:.5f} "
                f"| {100 * row['covered']:.3f}% | {100 * row['overreach']:.2f}% | {pt:,} |"
            )
        lines.append("")


def _peer_section(name, sec, lines):
    peers = sec.get("peers")
    if not peers:
        return
    rows = peers["rows"]
    ours = rows[0]
    lines += [
        f"### `{name}`: peers at a verified max error of {peers['precision']} mm",
        "",
        "| mesher | triangles | checked max error | covered | overreach | valid | time (s) "
        "| triangles / ours | time / ours |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    notes = []
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['name']} | failed: {r['failed']} | | | | | | | |")
            continue
        tr = r["triangles"] / ours["triangles"]
        ti = r["seconds"] / ours["seconds"]
        err = r.get("checked_error", r["error"])
        lines.append(
            f"| {r['name']} | {r['triangles']:,} | {err:.5f} | {100 * r['covered']:.3f}% | "
            f"{100 * r['overreach']:.2f}% | {_yes(r['valid'])} | {r['seconds']:.2f} | {tr:.2f} | {ti:.2f} |"
        )
        if r is not ours and tr < 1:
            notes.append(
                f"{r['name']} needs {100 * (1 - tr):.2f}% fewer triangles than scanmesh here ({r['triangles']:,} vs "
                f"{ours['triangles']:,}): the next target."
            )
        if r is not ours and ti < 1:
            notes.append(f"{r['name']} is {1 / ti:.1f}x faster than scanmesh here.")
    lines += [""] + [f"- {n}" for n in notes] + ([""] if notes else [])


def meets(row, p):
    """A peer meets the bound when the referee finds every point it covers within it. Neither its
    coverage (the raster peers lose ~0.1% of the points at the cloud's edge) nor its validity as a
    height field is asked: the comparison is against the strongest peer, not the fairest."""
    return "failed" not in row and row["checked_error"] <= p * (1 + 1e-9)


def _peer_grid_section(res, lines):
    """Every table precision: ours in each Nseg case against the lightest peer that meets it."""
    if not any(res.get(n, {}).get("peer_grid") for n in ("first", "second", "mask")):
        return
    lines += [
        "## Peers at every precision of Tables 3, 7 and 9",
        "",
        "Each peer driven to the precision as above; ours in each of the table's four Nseg cases. "
        "A peer counts when the referee finds every point it covers within the precision, whatever "
        "its coverage (the raster peers lose ~0.1% of the points at the edge) and whether or not it "
        "is a valid height field: the comparison is against the strongest peer. Targets: our "
        "heaviest case at most 0.7x the lightest such peer, and the four cases within 15% of each "
        "other (spread = heaviest / lightest - 1).",
        "",
        "| surface | precision | ours per Nseg case | spread | lightest peer that meets it | ours (heaviest) / peer |",
        "|---|---|---|---|---|---|",
    ]
    for name in ("first", "second", "mask"):
        for row in res.get(name, {}).get("peer_grid") or []:
            met = [q for q in row["peers"] if meets(q, row["precision"])]
            best = min(met, key=lambda q: q["triangles"]) if met else None
            cases = ", ".join(f"{o['triangles']:,}" + ("" if o["met"] else " (not met)") for o in row["ours"])
            peer, ratio = "none met it", ""
            if best is not None:
                r = max(o["triangles"] for o in row["ours"]) / best["triangles"]
                peer = f"{best['name']}: {best['triangles']:,}"
                ratio = f"{r:.2f}" + ("" if r <= 0.7 else " **over 0.7**")
            spread = f"{100 * row['nseg_spread']:.1f}%" + ("" if row["nseg_spread"] <= 0.15 else " **over 15%**")
            lines.append(f"| `{name}` | {row['precision']} | {cases} | {spread} | {peer} | {ratio} |")
    lines.append("")


def _real_section(res, lines):
    rows = res.get("real")
    if not rows:
        return
    lines += [
        "## Real scans (`../shared/data`), every mesh checked against its cloud",
        "",
        "Each cloud as the CLI reads it (LAS class 2 = ground; `--top-surface` where named), at the precision "
        "in the cloud's own units. scanmesh runs with default parameters, both methods; the greedy Delaunay "
        "insertion peer (`benchmarks/peers.py`) inserts the worst point of every triangle until all are "
        "within the precision; pydelatin runs on a raster's own pixels, its threshold lowered until the "
        "referee agrees.",
        "",
        "| cloud | precision | points | mesher | triangles | checked max error | met | covered | overreach | "
        "holes | time (s) | triangles / ours |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        ours = row["peers"][0]
        for q in row["peers"]:
            head = f"| {row['name']} | {row['precision']:g} | {row['points']:,} |"
            if "failed" in q:
                lines.append(f"{head} {q['name']} | failed: {q['failed']} | | | | | | | |")
                continue
            err = q.get("checked_error", q["error"])
            met = err <= row["precision"] and q["valid"] and q["covered"] >= 0.999
            holes = q.get("holes", "")
            lines.append(
                f"{head} {q['name']} | {q['triangles']:,} | {err:.5g} | {_yes(met)} | {100 * q['covered']:.3f}% "
                f"| {100 * q['overreach']:.2f}% | {holes} | {q['seconds']:.2f} | "
                f"{q['triangles'] / ours['triangles']:.2f} |"
            )
    lines.append("")


def _plots(res, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    names = [n for n in ("first", "second", "mask") if res.get(n, {}).get("table")]
    if names:
        fig, axs = plt.subplots(1, len(names), figsize=(5.5 * len(names), 4.2), squeeze=False)
        for ax, name in zip(axs[0], names, strict=False):
            spec = PAPER[name]
            rows = res[name]["table"]
            per_case = len(spec["precisions"]) + 1
            for i, case in enumerate(spec["cases"]):
                ms = rows[i * per_case + 1 : (i + 1) * per_case]
                (line,) = ax.plot(
                    spec["precisions"], [m["triangles"] for m in ms], "o-", label=f"scanmesh {_fmt_case(case)}"
                )
                ax.plot(
                    spec["precisions"],
                    [PAPER_TRIANGLES[name][p][i] for p in spec["precisions"]],
                    "x--",
                    color=line.get_color(),
                    alpha=0.6,
                    label=f"paper {_fmt_case(case)}",
                )
            reg = res[name].get("smallest_regular")
            if reg:
                ps = [p for p in spec["precisions"] if reg.get(str(p))]
                ax.plot(ps, [reg[str(p)]["triangles"] for p in ps], "s-k", label="smallest regular grid")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("precision (mm)")
            ax.set_ylabel("triangles")
            ax.set_title(f"{name}: triangles needed")
            ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "triangles.png"), dpi=110)
        plt.close(fig)
        made.append("triangles.png")
    if res.get("scaling"):
        rows = res["scaling"]
        n = np.array([r["points"] for r in rows]) / 1e6
        w = np.array([r["wall"] for r in rows])
        mem = np.array([r["peak_mb"] / r["cloud_mb"] for r in rows])
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        slope, icpt = np.polyfit(n, w, 1)
        a.plot(n, w, "o-", label="whole command")
        a.plot(n, slope * n + icpt, "--", label=f"fit: {slope:.3f} s per M points")
        a.set_xlabel("points (millions)")
        a.set_ylabel("wall seconds")
        a.legend()
        a.set_title("first, 0.005 mm, Nseg 100x50")
        b.plot(n, mem, "o-")
        b.axhline(3.0, color="r", ls="--", label="target 3x")
        b.set_xlabel("points (millions)")
        b.set_ylabel("peak memory / cloud float64 array")
        b.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(out, "scaling.png"), dpi=110)
        plt.close(fig)
        made.append("scaling.png")
    return made


def _target_section(res, lines):
    """The targets table: whole-command time, time over loading, memory, slowest case, linearity."""
    t = res.get("target")
    if t:
        lines += [
            "## Targets",
            "",
            "| target | measured | met |",
            "|---|---|---|",
            f"| `first`, 0.005, Nseg 100x50: whole command <= 5 s | {t['wall']:.2f} s "
            f"({t['triangles']:,} triangles, reported error {t['error']:.5f}) | {_yes(t['wall'] <= 5)} |",
            f"| ... <= 10x loading + bucketing ({t['load_and_cells']:.2f} s) "
            f"| {t['inside'] / t['load_and_cells']:.1f}x (time inside the command / load+cells) "
            f"| {_yes(t['inside'] <= 10 * t['load_and_cells'])} |",
            f"| peak memory <= 3x the cloud ({t['cloud_mb']:.0f} MB) | {t['peak_mb']:.0f} MB = "
            f"{t['peak_mb'] / t['cloud_mb']:.2f}x | {_yes(t['peak_mb'] <= 3 * t['cloud_mb'])} |",
        ]
        cases = [r for n in ("first", "second", "mask") for r in res.get(n, {}).get("table", [])]
        if cases:
            worst = max(cases, key=lambda r: r["seconds"])
            lines.append(
                f"| every case of Tables 3, 7, 9 <= 15 s | slowest {worst['seconds']:.2f} s (Nseg "
                f"{_fmt_case(worst['nseg'])}, precision {worst['precision']}) | {_yes(worst['seconds'] <= 15)} |"
            )
        if res.get("scaling"):
            rows = res["scaling"]
            n = np.array([r["points"] for r in rows]) / 1e6
            w = np.array([r["wall"] for r in rows])
            slope, icpt = np.polyfit(n, w, 1)
            resid = w - (slope * n + icpt)
            r2 = 1 - (resid**2).sum() / ((w - w.mean()) ** 2).sum()
            lines.append(
                f"| time linear in points | slope {slope:.3f} s per million points, intercept {icpt:.2f} s, "
                f"R^2 {r2:.4f} | {_yes(r2 > 0.98)} |"
            )
        lines.append("")


def _peers_intro_and_sections(res, lines):
    """How the peers were driven, then one table per surface."""
    if any(res.get(n, {}).get("peers") for n in ("first", "second", "mask")):
        lines += [
            "## Peers, driven to the same verified max error",
            "",
            "pydelatin and pymartini run on the cloud rasterized at its mean point spacing (mean z per pixel, "
            "empty pixels from their nearest neighbour; pymartini's square 2^k+1 grid is capped at 4097), their "
            "error threshold searched (bisection) until the referee agrees. The Delaunay peer triangulates the "
            "points in XY (scipy) and decimates by quadric edge collapse (fast-simplification) to the smallest "
            "count the referee accepts as a valid height field within the precision; above "
            "2,000,000 points it works on a random subsample (Qhull needs ~35 s per 2 M points here), and is "
            "still checked against the whole cloud. Raster peers bridge holes and cutouts: see overreach.",
            "",
        ]
        for name in ("first", "second", "mask"):
            _peer_section(name, res.get(name, {}), lines)


def _scaling_section(res, lines):
    """Whole-command time and memory against the number of points."""
    if res.get("scaling"):
        lines += [
            "## Scaling (`first`, 0.005 mm, Nseg 100x50, whole command)",
            "",
            "| points | wall (s) | inside (s) | peak memory (MB) | / cloud array | triangles | reported error |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in res["scaling"]:
            lines.append(
                f"| {r['points']:,} | {r['wall']:.2f} | {r['inside']:.2f} | {r['peak_mb']:.0f} | "
                f"{r['peak_mb'] / r['cloud_mb']:.2f}x | {r['triangles']:,} | {r['error']:.5f} |"
            )
        lines.append("")


def write_report(res, out):
    m = res["machine"]
    lines = [
        f"# scanmesh benchmark ({res['scale']} scale)",
        "",
        f"Machine: {m.get('cpu', '?')}, {m['cores']} cores, {m.get('memory_gib', '?')} GiB; Python {m['python']}, "
        f"numpy {m['numpy']}, numba {m['numba']}, scanmesh {m['scanmesh']}.",
        "",
        "Points: " + ", ".join(f"`{k}` {v:,}" for k, v in res["sizes"].items()) + ". Every error, triangle count, "
        "coverage and overreach figure below was measured on the mesh by `scanmesh check` (the referee), not taken "
        "from the mesher. Table times are in-process (cloud already in memory); the target and scaling rows time "
        "the whole command from an .npy file.",
        "",
    ]
    _target_section(res, lines)
    lines += ["## The paper's tables", ""]
    for name in ("first", "second", "mask"):
        sec = res.get(name, {})
        _table_section(name, sec, lines)
        _regular_section(name, sec, lines)
        if name == "second":
            _sweep_section(sec, lines)
    _peers_intro_and_sections(res, lines)
    _peer_grid_section(res, lines)
    _real_section(res, lines)
    _scaling_section(res, lines)
    for png in _plots(res, out):
        lines += [f"![{png}]({png})", ""]
    pictures = [(n, res[n]["picture"]) for n in ("first", "second", "mask") if res.get(n, {}).get("picture")]
    if pictures:
        lines += ["## The meshes (drawn by `scanmesh render`)", ""]
        for name, png in pictures:
            lines += [f"![{name}]({png})", ""]
    with open(os.path.join(out, "REPORT.md"), "w") as fh:
        fh.write("\n".join(lines))
