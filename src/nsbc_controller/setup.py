import sys
from pathlib import Path

from setuptools import Extension, find_packages, setup

HERE = Path(__file__).resolve().parent
try:
    from discrete_time.kernel_build import extension_args
except ImportError:          # discrete_time not installed yet (a build outside colcon): its source beside this one
    sys.path.insert(0, str(HERE.parent / 'discrete_time'))
    from discrete_time.kernel_build import extension_args

package_name = 'nsbc_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    # The compiled steps of the cores, beside them (*_kernel.h; _kernels.c runs them for the per-core equality
    # tests): plain C on the CPython API, the offline loop's parts.
    ext_modules=[Extension('nsbc_controller._kernels', ['nsbc_controller/_kernels.c'],
                           **extension_args(HERE, 'discrete_time'))],
    package_data={'nsbc_controller': ['*_kernel.h', '_kernels.c']},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Shake-table NDE lab maintainers',
    maintainer_email='maintainers@shake-table-lab.org',
    description='NSBC and IBC shake-table controllers (paper Eq. 13-15): linear model, feed-forward, nonlinear-signal feedback, ground-motion records (pure numpy/scipy) and the nsbc_controller node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'nsbc_controller = nsbc_controller.node:main',
        ],
    },
)
