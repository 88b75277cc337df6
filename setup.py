"""ament_python build of scara_smc (colcon build, or pip install into a virtual environment)."""
import runpy
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

package_name = 'scara_smc'
# the executables (scara_smc/registry.py, read before the package is installed)
TARGETS = runpy.run_path(str(Path(__file__).resolve().parent / package_name / 'registry.py'),
                         run_name='scara_smc_registry')['package_targets']()

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.rviz')
         + glob('config/*.xml')),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    # colcon test runs pytest only for a package that declares it (else unittest: 0 tests)
    extras_require={'test': ['pytest'],
                    # sweeps with compiled dynamics (scara_smc.sim.compiled)
                    'compiled': ['numba'],
                    # sweep --workers / --scheduler (scara_smc.sim.distributed)
                    'distributed': ['dask[distributed]']},
    zip_safe=True,
    maintainer='scara_smc maintainers',
    maintainer_email='maintainers@scara-smc.invalid',
    description='Chattering-free sliding-mode control of a direct-drive SCARA arm as a '
                'ROS 2 node graph',
    license='Apache-2.0',
    # scara_smc.entry handles SIGINT/SIGTERM before the tool's imports, then calls its main()
    entry_points={
        'console_scripts': [f'{name} = scara_smc.entry:{name}' for name in TARGETS],
    },
)
