"""Setup script of the fpr_control ROS 2 package (ament_python), with its compiled bridge to Pinocchio's C++."""
import os
from glob import glob
import sys
from pathlib import Path

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

PACKAGE_NAME = 'fpr_control'
# colcon runs this file from build/fpr_control (a symlink farm): name the sources by their real path
SOURCE_DIR = Path(__file__).resolve().parent / 'src'
sys.path.insert(0, str(SOURCE_DIR))
from cmake_extension import cmake_build_ext  # noqa: E402 (src/ holds the build recipe that fpr_sim reuses)

data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
    (os.path.join('share', PACKAGE_NAME), ['package.xml']),
    # the robot's parameter files and missions
    (os.path.join('share', PACKAGE_NAME, 'config'), sorted(glob('config/*.yaml'))),
    # the recipe of a compiled extension, for fpr_sim's setup.py
    (os.path.join('share', PACKAGE_NAME, 'cmake'), ['src/cmake_extension.py', 'src/pinocchio_module.cmake']),
]


setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=data_files,
    ext_modules=[Extension('fpr_control.maths._pinocchio_bridge', sources=[])],
    cmdclass={'build_ext': cmake_build_ext(build_ext, SOURCE_DIR, ['pinocchio_bridge.cpp'])},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='fpr maintainers',
    maintainer_email='fpr@example.com',
    description='Control side of the fpr flying parallel robot: model, trajectories, controllers, nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'fpr-singularity-map = fpr_control.maths.singularity_map:main',
            'passive_controller = fpr_control.nodes.passive_controller_node:main',
            'attitude_controller = fpr_control.nodes.attitude_controller_node:main',
            'attitude_controllers = fpr_control.nodes.composed_controllers:main_attitude_controllers',
            'controllers = fpr_control.nodes.composed_controllers:main_controllers',
            'state_estimator = fpr_control.nodes.state_estimator_node:main',
        ],
    },
)
