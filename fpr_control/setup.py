"""Setup script of the fpr_control ROS 2 package (ament_python), with its compiled bridge to Pinocchio's C++."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

PACKAGE_NAME = 'fpr_control'
# colcon runs this file from build/fpr_control (a symlink farm): name the sources by their real path
SOURCE_DIR = Path(__file__).resolve().parent / 'src'

data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
    (os.path.join('share', PACKAGE_NAME), ['package.xml']),
]


def wheel_prefixes() -> list:
    """The CMake folders of the pip wheels `pin` (its cmeel prefix) and `pybind11`, those installed; [] on a ROS install."""
    prefixes = []
    cmeel = subprocess.run([sys.executable, '-m', 'cmeel', 'cmake'], capture_output=True, text=True)
    if cmeel.returncode == 0:
        prefixes += [p for p in cmeel.stdout.strip().split(os.pathsep) if p]
    try:
        import pybind11  # noqa: PLC0415 (optional: a ROS install has pybind11-dev's CMake package instead)
        prefixes.append(pybind11.get_cmake_dir())
    except ImportError:
        pass
    return prefixes


class CMakeBuildExt(build_ext):
    """Builds the bridge with src/CMakeLists.txt, against whichever Pinocchio is installed (see that file)."""

    def build_extension(self, ext):
        target = Path(self.get_ext_fullpath(ext.name)).resolve()
        sources = [SOURCE_DIR / 'pinocchio_bridge.cpp', SOURCE_DIR / 'CMakeLists.txt']
        if not self.force and target.exists() and all(s.stat().st_mtime < target.stat().st_mtime for s in sources):
            return
        build_dir = Path(self.build_temp).resolve() / 'pinocchio_bridge'
        build_dir.mkdir(parents=True, exist_ok=True)
        output_dir = build_dir / 'module'
        shutil.rmtree(output_dir, ignore_errors=True)
        subprocess.run(['cmake', '-S', str(SOURCE_DIR), '-B', str(build_dir), '-DCMAKE_BUILD_TYPE=Release',
                        f'-DPython_EXECUTABLE={sys.executable}', f'-DFPR_BRIDGE_OUTPUT_DIR={output_dir}',
                        '-DFPR_WHEEL_PREFIXES=' + ';'.join(wheel_prefixes())], check=True)
        subprocess.run(['cmake', '--build', str(build_dir), '--parallel', str(os.cpu_count() or 1)], check=True)
        built = sorted(output_dir.glob('_pinocchio_bridge*'))
        if len(built) != 1:
            raise RuntimeError(f'the bridge build left {[b.name for b in built]} in {output_dir}, not one module')
        target.parent.mkdir(parents=True, exist_ok=True)
        target.unlink(missing_ok=True)
        shutil.copy(built[0], target)


setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=data_files,
    ext_modules=[Extension('fpr_control._pinocchio_bridge', sources=[])],
    cmdclass={'build_ext': CMakeBuildExt},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='fpr maintainers',
    maintainer_email='fpr@example.com',
    description='Control side of the fpr flying parallel robot: model, trajectories, controllers, nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'fpr-singularity-map = fpr_control.singularity_map:main',
            'passive_controller = fpr_control.passive_controller_node:main',
            'attitude_controller = fpr_control.attitude_controller_node:main',
            'state_estimator = fpr_control.state_estimator_node:main',
        ],
    },
)
