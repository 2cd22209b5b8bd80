import sys
from pathlib import Path

from setuptools import Extension, find_packages, setup

HERE = Path(__file__).resolve().parent
try:
    from discrete_time.kernel_build import extension_args
except ImportError:          # discrete_time not installed yet (a build outside colcon): its source beside this one
    sys.path.insert(0, str(HERE.parent / 'discrete_time'))
    from discrete_time.kernel_build import extension_args

package_name = 'shake_table_experiment'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    # The offline simulation's step loop, compiled (plain C on the CPython API: no dependency): the cores'
    # compiled steps (their *_kernel.h) in the lockstep order.
    ext_modules=[Extension('shake_table_experiment._offline_loop', ['shake_table_experiment/_offline_loop.c'],
                           **extension_args(HERE, 'discrete_time', 'numerical_structure', 'nsbc_controller',
                                            'table_plant'))],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Shake-table NDE lab maintainers',
    maintainer_email='maintainers@shake-table-lab.org',
    description='The experiment of the NDE lab: the case (what one run is), its pre-flight, the offline simulation with its compiled step loop, the run and campaign directories, the ROS domain lock and the printed summaries.',
    license='Apache-2.0',
)
