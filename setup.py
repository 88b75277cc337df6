"""ament_python build of scara_smc (colcon build, or pip install into a virtual environment)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'scara_smc'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.rviz')),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    # colcon test runs pytest only for a package that declares it (else unittest: 0 tests)
    extras_require={'test': ['pytest'],
                    # sweep --workers / --scheduler (scara_smc.distributed)
                    'distributed': ['dask[distributed]']},
    zip_safe=True,
    maintainer='scara_smc maintainers',
    maintainer_email='maintainers@scara-smc.invalid',
    description='Chattering-free sliding-mode control of a direct-drive SCARA arm as a '
                'ROS 2 node graph',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = scara_smc.nodes.plant_node:main',
            'trajectory = scara_smc.nodes.trajectory_node:main',
            'controller = scara_smc.nodes.controller_node:main',
            'composed = scara_smc.nodes.composed:main',
            'simulate = scara_smc.tools.simulate_cli:main',
            'experiment = scara_smc.tools.experiment:main',
            'report = scara_smc.tools.report:main',
            'recorder = scara_smc.tools.recorder:main',
            'compare = scara_smc.tools.compare:main',
            'sweep = scara_smc.tools.sweep_cli:main',
            'bag_recover = scara_smc.tools.bag_recover:main',
            'write_urdf = scara_smc.tools.write_urdf:main',
        ],
    },
)
