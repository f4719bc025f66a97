"""The typed views the kernels take: the mesh arrays as one ``MeshArrays`` (M) and the refinement's
parameters as one ``Params`` (prm). Compiled, their fields are C arrays and doubles (views.pxd);
as plain Python, plain attributes."""

import cython

MESH_FIELDS = ("px", "py", "pz", "vx", "vy", "vpin", "tv", "tn", "ts", "tc", "tplane", "terr", "tstat", "tflag")
MESH_FIELDS += ("tlast", "queue", "ctr")


@cython.cclass
class MeshArrays:
    """The arrays of a Mesh (core/mesh.py) as the kernels see them: M.tv, M.px, ... Made again after
    the arrays grow (``Mesh.arrays``); only the arrays that grow with the mesh are in it (a kernel
    takes the heights vz apart)."""

    def __init__(self, px, py, pz, vx, vy, vpin, tv, tn, ts, tc, tplane, terr, tstat, tflag, tlast, queue, ctr):
        self.px, self.py, self.pz = px, py, pz
        self.vx, self.vy, self.vpin = vx, vy, vpin
        self.tv, self.tn, self.ts, self.tc = tv, tn, ts, tc
        self.tplane, self.terr, self.tstat, self.tflag, self.tlast = tplane, terr, tstat, tflag, tlast
        self.queue, self.ctr = queue, ctr


PARAMS = ("precision", "area_min", "percent", "area_floor", "xshift", "yshift", "zshift", "tcap_limit")
PARAMS += ("min_close", "strict", "lepp", "min_hole", "seam_x0", "seam_x1", "seam_y0", "seam_y1", "seam_lock")
# strict: 1.0 for the paper's termination (a child must hold 3 points off a line), 0.0 for ours; lepp: 1.0
# for longest-edge propagation in category 5, 0.0 for the paper's plain split; min_hole: holes narrower than
# this (4 area / perimeter) stay meshed; seam_x0, seam_x1, seam_y0, seam_y1: the lines of a tiled run's
# seams (tiles/; NaN: none) that no triangle may cross, and with seam_lock 1.0 (a tile, whose seams were
# decided before it) that no move may put a vertex on.
PARAM_DEFAULTS = dict(seam_x0=float("nan"), seam_x1=float("nan"), seam_y0=float("nan"), seam_y1=float("nan"))
PARAM_DEFAULTS["seam_lock"] = 0.0


@cython.cclass
class Params:
    """The refinement kernels' parameters (every one a double): ``Params(precision=..., ...)``."""

    def __init__(self, **fields):
        unknown = set(fields) - set(PARAMS)
        missing = set(PARAMS) - set(fields) - set(PARAM_DEFAULTS)
        if unknown or missing:
            raise TypeError(f"Params: unknown {sorted(unknown)}, missing {sorted(missing)}")
        for name in PARAMS:
            setattr(self, name, float(fields.get(name, PARAM_DEFAULTS.get(name))))

    def _replace(self, **fields):
        """A copy with some fields changed (as a named tuple's)."""
        return Params(**dict(self._asdict(), **fields))

    def _asdict(self):
        return {name: getattr(self, name) for name in PARAMS}

    def __repr__(self):
        return "Params(" + ", ".join(f"{k}={v!r}" for k, v in self._asdict().items()) + ")"
