"""Setup script of the fpr_sim ROS 2 package (ament_python)."""
import os

from setuptools import find_packages, setup

PACKAGE_NAME = 'fpr_sim'

data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
    (os.path.join('share', PACKAGE_NAME), ['package.xml']),
]
# setuptools rejects empty file lists on some versions: drop them.
data_files = [(dest, files) for dest, files in data_files if files]

setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=data_files,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='fpr maintainers',
    maintainer_email='fpr@example.com',
    description='Plant of the fpr flying parallel robot: 18-DoF Pinocchio model, integrator, simulator node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'fpr-paper-sim = fpr_sim.paper_sim:main',
            'fpr-sweep = fpr_sim.ray_runner:main',
            'fpr-tune = fpr_sim.tune:main',
            'fpr-robustness = fpr_sim.robustness:main',
            'px4_simulator = fpr_sim.px4_sim_node:main',
            'simulator = fpr_sim.simulator_node:main',
        ],
    },
)
