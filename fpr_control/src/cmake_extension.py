"""The setuptools build_ext of the suite's compiled extensions: each package's src/CMakeLists.txt, built with CMake.

fpr_control's setup.py imports it from its src/ folder; fpr_control installs it, with
pinocchio_module.cmake, to share/fpr_control/cmake, where fpr_sim's setup.py finds it. Standard library
only: the caller hands in setuptools' build_ext, and pybind11 is asked for its CMake folder as cmeel is.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

CMAKE_DIR = Path(__file__).resolve().parent   # this file and pinocchio_module.cmake


def wheel_prefixes() -> list:
    """The CMake folders of the pip wheels `pin` (its cmeel prefix) and `pybind11`, those installed (none on ROS)."""
    prefixes = []
    # a ROS install has neither (pybind11-dev's CMake package instead): a failed query adds nothing
    for query in (['cmeel', 'cmake'], ['pybind11', '--cmakedir']):
        found = subprocess.run([sys.executable, '-m', *query], capture_output=True, text=True)
        if found.returncode == 0:
            prefixes += [p for p in found.stdout.strip().split(os.pathsep) if p]
    return prefixes


def cmake_build_ext(build_ext: type, source_dir: Path, sources: list) -> type:
    """A subclass of setuptools' `build_ext` that builds every extension of setup() from source_dir/CMakeLists.txt,
    unless the module is newer than `sources` (names in source_dir), that CMakeLists.txt and the shared recipe."""

    class CMakeBuildExt(build_ext):
        def build_extension(self, ext):
            target = Path(self.get_ext_fullpath(ext.name)).resolve()
            module = ext.name.rsplit('.', 1)[-1]
            inputs = [source_dir / s for s in sources] + [source_dir / 'CMakeLists.txt',
                                                          CMAKE_DIR / 'pinocchio_module.cmake']
            if not self.force and target.exists() and all(s.stat().st_mtime < target.stat().st_mtime for s in inputs):
                return
            build_dir = Path(self.build_temp).resolve() / module
            build_dir.mkdir(parents=True, exist_ok=True)
            output_dir = build_dir / 'module'
            shutil.rmtree(output_dir, ignore_errors=True)
            # --no-warn-unused-cli: fpr_control's CMakeLists.txt includes the recipe beside it, not FPR_CMAKE_DIR's
            subprocess.run(['cmake', '--no-warn-unused-cli', '-S', str(source_dir), '-B', str(build_dir),
                            '-DCMAKE_BUILD_TYPE=Release', f'-DPython_EXECUTABLE={sys.executable}',
                            f'-DFPR_BRIDGE_OUTPUT_DIR={output_dir}', f'-DFPR_CMAKE_DIR={CMAKE_DIR}',
                            '-DFPR_WHEEL_PREFIXES=' + ';'.join(wheel_prefixes())],
                           check=True)
            subprocess.run(['cmake', '--build', str(build_dir), '--parallel', str(os.cpu_count() or 1)], check=True)
            built = sorted(output_dir.glob(module + '*'))
            if len(built) != 1:
                raise RuntimeError(f'the build of {module} left {[b.name for b in built]} in {output_dir}, '
                                   'not one module')
            target.parent.mkdir(parents=True, exist_ok=True)
            target.unlink(missing_ok=True)
            shutil.copy(built[0], target)

    return CMakeBuildExt
