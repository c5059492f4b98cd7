"""Setup script of the fpr_bringup ROS 2 package (ament_python)."""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = 'fpr_bringup'

data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
    (os.path.join('share', PACKAGE_NAME), ['package.xml']),
    # parameter files and missions, the RViz config and the Foxglove layout
    (os.path.join('share', PACKAGE_NAME, 'config'), sorted(glob('config/*.yaml') + glob('config/*.rviz')
                                                          + glob('config/*.json'))),
    (os.path.join('share', PACKAGE_NAME, 'launch'), sorted(glob('launch/*.py'))),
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
    description='Bringup of the fpr flying parallel robot: parameters, launch, MAVLink bridge, demo.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'fpr-launch = fpr_bringup.launch_stack:main',
            'fpr-demo = fpr_bringup.demo:main',
            'fpr-mavlink-bridge = fpr_bringup.mavlink.node:main',
            'mavlink_bridge = fpr_bringup.mavlink.node:main',
            'recorder = fpr_bringup.recorder_node:main',
            'fpr_stack = fpr_bringup.single_process:main_stack',
        ],
    },
)
