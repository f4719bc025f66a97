"""scanmesh: dense scanned point clouds to light STL meshes within a vertical tolerance, for 3-axis CNC.

    scanmesh triangulate CLOUD -o OUT.stl [--precision P] [--max-triangles N] [params] [--json METRICS.json]
    scanmesh check MESH.stl CLOUD [--precision P] [--json OUT.json]
    scanmesh render MESH [--cloud CLOUD] -o view.png
    scanmesh toolpath MESH -o PART.nc [--tool ball:3] [--strategy parallel-x|parallel-y|waterline]
    scanmesh sample NAME -n N -o CLOUD

Exit status: 0 done (for triangulate: every covered point within the
precision), 1 done but not met (triangulate: the mesh is written and one line
on stderr says why; check: the mesh fails), 2 refused (one line on stderr,
nothing half-written).
"""

import argparse
import logging
import os
import re
import sys
import warnings

from ..core.threads import free_cores
from ..errors import ScanmeshError
from .args import add_check, add_render, add_sample, add_toolpath, add_triangulate
from .check import cmd_check
from .process import no_hugepages, on_sigterm, terminated
from .render import cmd_render
from .sample import cmd_sample
from .toolpath import cmd_toolpath
from .triangulate import cmd_triangulate


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (and exit status 2), and takes a negative
    number in any notation (-1e30, -.5, -inf) as an option's value, not as an option."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$", re.I)

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} (see --help)\n")


def main(argv=None):
    from .. import __version__

    parser = Parser(prog="scanmesh", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"scanmesh {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    add_triangulate(sub)
    add_check(sub)
    add_render(sub)
    add_toolpath(sub)
    add_sample(sub)
    args = parser.parse_args(_signed_values(sys.argv[1:] if argv is None else list(argv)))
    # the command speaks in its own one-line messages: library warnings (matplotlib glyphs, numpy casts)
    # would be more lines on stderr for the same run
    warnings.filterwarnings("ignore")
    # ... and the libraries' log lines (tifffile on a damaged TIFF, asyncio as Dask stops on a signal):
    # with a handler on the root logger, Python's last-resort printer stays silent
    if not logging.getLogger().handlers:
        logging.getLogger().addHandler(logging.NullHandler())
    no_hugepages()
    previous = on_sigterm(terminated)  # SIGTERM cleans up as Ctrl-C does
    try:
        commands = dict(
            triangulate=cmd_triangulate, check=cmd_check, render=cmd_render, toolpath=cmd_toolpath, sample=cmd_sample
        )
        with free_cores():
            return commands[args.command](args)
    except ScanmeshError as exc:
        msg = " ".join(str(exc).split())  # libraries' messages may span lines: one line, always
        # a very long path is shortened in the middle, so the reason after it is never cut off
        msg = re.sub(r"\S{120,}", lambda m: m.group(0)[:50] + "..." + m.group(0)[-60:], msg)
        print(f"scanmesh {args.command}: {msg[:2000]}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"scanmesh {args.command}: out of memory", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"scanmesh {args.command}: interrupted", file=sys.stderr)
        return 130
    except SystemError as exc:
        # a signal that lands inside a compiled kernel's call can come back wrapped: still an interrupt
        if isinstance(exc.__context__, KeyboardInterrupt) or isinstance(exc.__cause__, KeyboardInterrupt):
            print(f"scanmesh {args.command}: interrupted", file=sys.stderr)
            return 130
        raise
    finally:
        on_sigterm(previous)


def _signed_values(argv):
    """``--up -z`` as ``--up=-z``: argparse takes a value that starts with a minus for an option."""
    out = []
    k = 0
    while k < len(argv):
        a = str(argv[k])
        if a == "--up" and k + 1 < len(argv) and re.fullmatch(r"[-+][xyzXYZ]", str(argv[k + 1])):
            out.append(f"--up={argv[k + 1]}")
            k += 2
            continue
        out.append(argv[k])
        k += 1
    return out


def entry():
    """The ``scanmesh`` command: main(), then out without the interpreter's teardown (unloading
    numpy, scipy and the kernels costs a noticeable part of a short run: docs/decisions.md). By then
    every output is written and closed, and a Dask cluster shut."""
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe: nothing more can be said
        pass
    os._exit(code if isinstance(code, int) else 1)


if __name__ == "__main__":
    entry()
