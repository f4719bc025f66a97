"""The reference meshes: whole commands whose STL bytes a change must keep (or explain).

    python benchmarks/reference.py            # run every case, compare with results/reference.json
    python benchmarks/reference.py --quick    # the cases under a million points only
    python benchmarks/reference.py --write    # record this code's hashes as the reference

Each case runs ``scanmesh triangulate`` as a user does (a fresh process) and
hashes the STL it writes. The synthetic clouds are made once under
``benchmarks/.cache``; the real ones are read from ``../shared/data`` and
skipped when it is absent. Exit status 1 when a hash differs.
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CACHE = os.path.join(HERE, ".cache")
DATA = os.path.join(HERE, "..", "..", "shared", "data")
RESULTS = os.path.join(HERE, "results", "reference.json")
BIG = 1_000_000

# (name, cloud, options): a cloud is "sample:NAME:N" (made once) or a path under ../shared/data
CASES = [
    ("first-200k-paper", "sample:first:200000", "--precision 0.05 --nseg 5x5 --method paper"),
    ("first-200k-regular", "sample:first:200000", "--precision 0.05 --nseg 5x5 --regular"),
    ("first-200k-budget", "sample:first:200000", "--max-triangles 2000"),
    ("first-1m", "sample:first:1000000", "--precision 0.01"),
    ("second-1m", "sample:second:1000000", "--precision 0.05"),
    ("second-1m-tiles", "sample:second:1000000", "--precision 0.05 --tiles 2x2"),
    ("mask-1m-0.5", "sample:mask:1000000", "--precision 0.5"),
    ("mask-1m-0.05", "sample:mask:1000000", "--precision 0.05"),
    ("first-13.9m", "sample:first:13936807", "--precision 0.005 --nseg 100x50"),
    ("autzen-ground", "autzen-trim/autzen_trim.laz", "--precision 0.5 --classes 2"),
    ("hexbin-ground", "pdal-hexbin-crop/hexbin-crop.las", "--precision 0.25 --classes 2"),
    ("samp11-ground", "isprs-samp11/samp11-utm-ground.pcd", "--precision 0.5 --top-surface"),
    ("samp11-full", "isprs-samp11/samp11-utm.pcd", "--precision 0.5 --top-surface --remove-outliers"),
    ("mug", "pcl-mug-stereo/table_scene_mug_stereo_textured.pcd", "--precision 0.005 --up=-z --top-surface"),
    ("fuji-30", "fuji-terrain-rgb/fuji.png", "--precision 30 --pixel-size 30"),
    ("fuji-5", "fuji-terrain-rgb/fuji.png", "--precision 5 --pixel-size 30"),
]


def scanmesh(*args):
    return [sys.executable, "-m", "scanmesh.cli", *map(str, args)]


def cloud_path(spec):
    """The cloud file of a case (None when its real data is absent), and its size in points (None: real)."""
    if not spec.startswith("sample:"):
        path = os.path.join(DATA, spec)
        return (path if os.path.exists(path) else None), None
    _, name, n = spec.split(":")
    path = os.path.join(CACHE, f"{name}-{n}.npy")
    if not os.path.exists(path):
        os.makedirs(CACHE, exist_ok=True)
        subprocess.run(scanmesh("sample", name, "-n", n, "-o", path), check=True)
    return path, int(n)


def run_case(cloud, options, folder):
    """(sha256 of the STL, triangles, exit status, seconds) of one command."""
    out = os.path.join(folder, "m.stl")
    meta = os.path.join(folder, "m.json")
    t0 = time.perf_counter()
    proc = subprocess.run(scanmesh("triangulate", cloud, "-o", out, "--json", meta, "--quiet", *options.split()))
    seconds = time.perf_counter() - t0
    if not os.path.exists(out):
        return None, None, proc.returncode, seconds
    with open(out, "rb") as fh:
        digest = hashlib.sha256(fh.read()).hexdigest()
    with open(meta) as fh:
        triangles = json.load(fh)["triangles"]
    os.remove(out)
    return digest, triangles, proc.returncode, seconds


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only the cases under a million points")
    ap.add_argument("--write", action="store_true", help="record the hashes as the reference")
    ap.add_argument("--only", default=None, help="comma-separated case names")
    args = ap.parse_args()
    known = json.load(open(RESULTS)) if os.path.exists(RESULTS) else {}
    only = set(args.only.split(",")) if args.only else None
    changed = 0
    with tempfile.TemporaryDirectory() as folder:
        for name, spec, options in CASES:
            if only and name not in only:
                continue
            if args.quick and spec.startswith("sample:") and int(spec.split(":")[2]) >= BIG:
                continue
            cloud, _ = cloud_path(spec)
            if cloud is None:
                print(f"{name:20s} skipped: {spec} is not in ../shared/data")
                continue
            digest, triangles, code, seconds = run_case(cloud, options, folder)
            ref = known.get(name)
            same = ref is not None and ref["sha256"] == digest
            verdict = "new" if ref is None else ("same" if same else "CHANGED")
            changed += ref is not None and not same
            tri = f"{triangles:,}" if triangles is not None else "-"
            was = "" if same or ref is None else f" (was {ref['triangles']:,} triangles)"
            print(f"{name:20s} {verdict:8s} exit {code} {tri:>10s} triangles{was}  {seconds:6.1f} s", flush=True)
            if args.write:
                known[name] = dict(sha256=digest, triangles=triangles, exit=code, options=options, cloud=spec)
    if args.write:
        with open(RESULTS, "w") as fh:
            json.dump(known, fh, indent=1, sort_keys=True)
            fh.write("\n")
    return 1 if changed and not args.write else 0


if __name__ == "__main__":
    sys.exit(main())
