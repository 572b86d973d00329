"""Point the ROS wheels' CMake exports at this venv's Python (ENVIRONMENT.md, trap 1).

The wheels were built on a machine whose Python lived in /opt/python/cp311-cp311;
about twenty files under <venv>/share/*/cmake/ still name its include dir and
numpy's. `colcon build` of an interface package then stops in CMake's generate
step. This rewrites those paths to the venv's own; running it twice is harmless.

Usage: python tools/fix_cmake_exports.py <venv>
"""

from __future__ import annotations

import pathlib
import sys
import sysconfig

import numpy

BUILD_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILD_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def fix(venv: pathlib.Path) -> int:
    """Rewrite the build machine's paths in every CMake file of the venv; return files changed."""
    replacements = {
        BUILD_NUMPY_INCLUDE: numpy.get_include(),
        BUILD_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    changed = 0
    for path in sorted((venv / "share").glob("*/cmake/**/*")):
        if not path.is_file() or path.suffix not in {".cmake", ".txt", ".in"}:
            continue
        text = path.read_text(errors="surrogateescape")
        new = text
        for old, replacement in replacements.items():
            new = new.replace(old, replacement)
        if new != text:
            path.write_text(new, errors="surrogateescape")
            changed += 1
    return changed


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    venv = pathlib.Path(sys.argv[1])
    changed = fix(venv)
    leftover = [
        str(p)
        for p in (venv / "share").glob("*/cmake/**/*")
        if p.is_file() and "/opt/python/cp311-cp311" in p.read_text(errors="surrogateescape")
    ]
    if leftover:
        sys.exit(f"fix_cmake_exports: build-machine paths remain in {leftover}")
    print(f"fix_cmake_exports: rewrote {changed} CMake files")


if __name__ == "__main__":
    main()
