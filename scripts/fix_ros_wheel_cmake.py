#!/usr/bin/env python3
"""Rewrite the build-machine paths baked into the ROS 2 PyPI wheels' CMake files.

Why
---
The ``ros-jazzy-*`` wheels on PyPI were built in a manylinux container whose
Python lived under ``/opt/python/cp3XX-cp3XX``. Their exported CMake targets
(e.g. ``share/std_msgs/cmake/export_std_msgs__rosidl_generator_pyExport.cmake``)
still name that interpreter's include folder and its numpy include folder in
``INTERFACE_INCLUDE_DIRECTORIES``::

    /opt/python/cp311-cp311/include/python3.11
    /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include

CMake refuses to generate a build that links against an imported target whose
include folder does not exist, so building any rosidl package that depends on
those messages (our ``fpr_msgs``) fails with
``Imported target "std_msgs::std_msgs__rosidl_generator_py" includes
non-existent path``. This script replaces those paths with the ones of the
Python that runs it (the workspace venv) and of its numpy.

What it does
------------
* scans every ``*.cmake`` file under ``<prefix>/share/*/cmake`` and
  ``<prefix>/lib/cmake`` (``<prefix>`` = ``sys.prefix`` = the venv, or
  ``--prefix``);
* in each, replaces (longest first)
    - ``/opt/python/cpXY-cpXY/lib/pythonX.Y/site-packages/numpy/_core/include``
      (and the numpy-1 ``numpy/core/include`` form) -> ``numpy.get_include()``
    - ``/opt/python/cpXY-cpXY/include/pythonX.Y`` -> the running Python's
      include folder (``sysconfig.get_paths()["include"]``)
    - ``/opt/python/cpXY-cpXY/lib/libpythonX.Y*.so*`` -> this Python's shared
      libpython, if it has one (none seen in 7.1.6-era wheels, handled anyway)
    - ``/opt/python/cpXY-cpXY/lib/pythonX.Y/site-packages`` -> this venv's
      site-packages
* leaves everything else alone and reports any ``/opt/python`` occurrence it
  could not map (exit code 0 still; ``--strict`` makes that an error);
* is idempotent: a second run finds nothing to do and says so.

It does not touch ``share/ament_index/resource_index/parent_prefix_path/*``
(these name the build prefix too, but only ament's prefix-chaining shell
scripts read them, and this workspace sets ``AMENT_PREFIX_PATH`` itself).

Usage: ``.venv/bin/python scripts/fix_ros_wheel_cmake.py [--prefix P] [--dry-run] [--strict]``
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import sys
import sysconfig

BUILD_ROOT_RE = r"/opt/python/cp3\d+-cp3\d+"


def _numpy_include() -> str | None:
    try:
        import numpy  # noqa: PLC0415
    except ImportError:
        return None
    return numpy.get_include()


def _libpython() -> str | None:
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    ldlib = sysconfig.get_config_var("LDLIBRARY") or ""
    path = os.path.join(libdir, ldlib)
    if ldlib.endswith(".so") or ".so." in ldlib:
        if os.path.exists(path):
            return path
    return None


def build_rules(prefix: str) -> list[tuple[re.Pattern, str, str]]:
    """Return (pattern, replacement, label) triples, most specific first."""
    site = sysconfig.get_paths(vars={"base": prefix, "platbase": prefix})["purelib"]
    rules: list[tuple[re.Pattern, str, str]] = []
    np_inc = _numpy_include()
    if np_inc:
        rules.append((
            re.compile(BUILD_ROOT_RE + r"/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include"),
            np_inc, "numpy include"))
    rules.append((re.compile(BUILD_ROOT_RE + r"/include/python3\.\d+m?"),
                  sysconfig.get_paths()["include"], "Python include"))
    lib = _libpython()
    if lib:
        rules.append((re.compile(BUILD_ROOT_RE + r"/lib/libpython3\.\d+m?\.so(?:\.[\d.]+)?"),
                      lib, "libpython"))
    rules.append((re.compile(BUILD_ROOT_RE + r"/lib/python3\.\d+/site-packages"),
                  site, "site-packages"))
    return rules


def cmake_files(prefix: str) -> list[str]:
    pats = [os.path.join(prefix, "share", "*", "cmake", "**", "*.cmake"),
            os.path.join(prefix, "lib", "cmake", "**", "*.cmake")]
    files: set[str] = set()
    for p in pats:
        files.update(glob.glob(p, recursive=True))
    return sorted(f for f in files if os.path.isfile(f))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--prefix", default=sys.prefix,
                    help="ROS prefix holding share/ and lib/cmake (default: this venv, %(default)s)")
    ap.add_argument("--dry-run", action="store_true", help="report only, write nothing")
    ap.add_argument("--strict", action="store_true",
                    help="exit 1 if an /opt/python path is left that no rule maps")
    args = ap.parse_args(argv)

    prefix = os.path.abspath(args.prefix)
    rules = build_rules(prefix)
    for pat, repl, label in rules:
        if not os.path.exists(repl):
            print(f"fix_ros_wheel_cmake: warning: {label} target {repl} does not exist", file=sys.stderr)

    leftover_re = re.compile(BUILD_ROOT_RE + r"[^;\"\s)]*")
    changed = 0
    counts: dict[str, int] = {}
    leftovers: list[tuple[str, str]] = []
    files = cmake_files(prefix)
    for path in files:
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError):
            continue
        if "/opt/python/" not in text:
            continue
        new = text
        for pat, repl, label in rules:
            new, n = pat.subn(repl.replace("\\", "\\\\"), new)
            if n:
                counts[label] = counts.get(label, 0) + n
        for m in leftover_re.finditer(new):
            leftovers.append((path, m.group(0)))
        if new != text:
            changed += 1
            rel = os.path.relpath(path, prefix)
            print(f"fix_ros_wheel_cmake: {'would rewrite' if args.dry_run else 'rewrote'} {rel}")
            if not args.dry_run:
                tmp = path + ".fprtmp"
                with open(tmp, "w", encoding="utf-8") as fh:
                    fh.write(new)
                os.replace(tmp, path)

    summary = ", ".join(f"{n} x {label}" for label, n in counts.items()) or "nothing to rewrite"
    print(f"fix_ros_wheel_cmake: scanned {len(files)} CMake files under {prefix}; "
          f"{changed} file(s) {'to rewrite' if args.dry_run else 'rewritten'} ({summary})")
    for pat, repl, label in rules:
        if counts.get(label):
            print(f"fix_ros_wheel_cmake:   {label} -> {repl}")
    for path, p in leftovers:
        print(f"fix_ros_wheel_cmake: warning: unmapped build path {p} in {os.path.relpath(path, prefix)}",
              file=sys.stderr)
    return 1 if (args.strict and leftovers) else 0


if __name__ == "__main__":
    sys.exit(main())
