"""Setup script of the fpr_sim ROS 2 package (ament_python), with its compiled plant step (src/plant_step.cpp)."""
import os
from glob import glob
import sys
from pathlib import Path

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

PACKAGE_NAME = 'fpr_sim'
# colcon runs this file from build/fpr_sim (a symlink farm): name the sources by their real path
SOURCE_DIR = Path(__file__).resolve().parent / 'src'


def fpr_control_cmake_dir() -> str:
    """share/fpr_control/cmake on the ament prefixes: the recipe of the suite's compiled extensions (fpr_control's)."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        folder = os.path.join(prefix, 'share', 'fpr_control', 'cmake')
        if prefix and os.path.isfile(os.path.join(folder, 'cmake_extension.py')):
            return folder
    raise RuntimeError('fpr_sim builds with fpr_control installed (share/fpr_control/cmake on AMENT_PREFIX_PATH): '
                       'build the workspace with colcon (make build), or source install/setup.bash first')


sys.path.insert(0, fpr_control_cmake_dir())
from cmake_extension import cmake_build_ext  # noqa: E402

data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
    (os.path.join('share', PACKAGE_NAME), ['package.xml']),
    # the PX4-in-the-loop file, the sample sweep and gain search
    (os.path.join('share', PACKAGE_NAME, 'config'), sorted(glob('config/*.yaml'))),
    # the example scenes the tool may touch (fpr_sim/plant/scene.py), named by their stem (--scene wall)
    (os.path.join('share', PACKAGE_NAME, 'config', 'scenes'), sorted(glob('config/scenes/*.yaml'))),
]

setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=data_files,
    ext_modules=[Extension('fpr_sim.plant._plant_step', sources=[])],
    cmdclass={'build_ext': cmake_build_ext(build_ext, SOURCE_DIR, ['plant_step.cpp'])},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='fpr maintainers',
    maintainer_email='fpr@example.com',
    description='Plant of the fpr flying parallel robot: 18-DoF Pinocchio model, integrator, simulator node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'fpr-paper-sim = fpr_sim.loop.paper_sim:main',
            'fpr-sweep = fpr_sim.batch.sweep_runner:main',
            'fpr-tune = fpr_sim.batch.tune:main',
            'fpr-robustness = fpr_sim.batch.robustness:main',
            'px4_simulator = fpr_sim.nodes.px4_sim_node:main',
            'simulator = fpr_sim.nodes.simulator_node:main',
            'viewer = fpr_sim.nodes.viewer_node:main',
        ],
    },
)
