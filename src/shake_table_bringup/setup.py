import sys
from glob import glob
from pathlib import Path

from setuptools import Extension, find_packages, setup

HERE = Path(__file__).resolve().parent
try:
    from discrete_time.kernel_build import extension_args
except ImportError:          # discrete_time not installed yet (a build outside colcon): its source beside this one
    sys.path.insert(0, str(HERE.parent / 'discrete_time'))
    from discrete_time.kernel_build import extension_args

package_name = 'shake_table_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/foxglove', glob('config/foxglove/*.json')),
    ],
    # The offline simulation's step loop, compiled (plain C on the CPython API: no dependency): the cores'
    # compiled steps (their *_kernel.h) in the lockstep order.
    ext_modules=[Extension('shake_table_bringup._offline_loop', ['shake_table_bringup/_offline_loop.c'],
                           **extension_args(HERE, 'discrete_time', 'numerical_structure', 'nsbc_controller',
                                                     'table_plant'))],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Shake-table NDE lab maintainers',
    maintainer_email='maintainers@shake-table-lab.org',
    description='Bring-up of the NDE lab: parameter files, the shake-table command (simulate, run, analyze), the offline simulation and the graph launcher.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'shake-table = shake_table_bringup.cli:main',
        ],
    },
)
