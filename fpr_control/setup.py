"""Setup script of the fpr_control ROS 2 package (ament_python), with its compiled bridge to Pinocchio's C++."""
import os
import subprocess
import sys
from pathlib import Path

from pybind11.setup_helpers import Pybind11Extension, build_ext
from setuptools import find_packages, setup

PACKAGE_NAME = 'fpr_control'

data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
    (os.path.join('share', PACKAGE_NAME), ['package.xml']),
]
# setuptools rejects empty file lists on some versions: drop them.
data_files = [(dest, files) for dest, files in data_files if files]


def cmeel_prefix() -> Path:
    """Where Pinocchio's PyPI wheels (pin, cmeel-eigen, cmeel-boost) keep their headers and libraries."""
    paths = subprocess.check_output([sys.executable, '-m', 'cmeel', 'cmake'], text=True).strip()
    return Path(paths.split(os.pathsep)[0])


PREFIX = cmeel_prefix()
pinocchio_bridge = Pybind11Extension(
    # colcon runs this file from build/fpr_control (a symlink farm): name the source by its real path
    'fpr_control._pinocchio_bridge', [str(Path(__file__).resolve().parent / 'src' / 'pinocchio_bridge.cpp')],
    include_dirs=[str(PREFIX / 'include'), str(PREFIX / 'include' / 'eigen3')],
    library_dirs=[str(PREFIX / 'lib')], runtime_library_dirs=[str(PREFIX / 'lib')],
    libraries=['pinocchio_default', 'boost_serialization'],
    # pinocchio::pinocchio_default's compile definitions (its CMake export), in a release build
    define_macros=[('NDEBUG', None), ('PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION', None),
                   ('BOOST_MPL_LIMIT_LIST_SIZE', '30'), ('BOOST_MPL_LIMIT_VECTOR_SIZE', '30'),
                   ('BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS', None), ('BOOST_FUSION_INVOKE_MAX_ARITY', '12')],
    extra_compile_args=['-O2', '-Wno-deprecated-declarations'], cxx_std=17)

setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=data_files,
    ext_modules=[pinocchio_bridge],
    cmdclass={'build_ext': build_ext},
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
