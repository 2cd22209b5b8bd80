import sys
from pathlib import Path

from setuptools import Extension, find_packages, setup

HERE = Path(__file__).resolve().parent
try:
    from discrete_time.kernel_build import extension_args
except ImportError:          # discrete_time not installed yet (a build outside colcon): its source beside this one
    sys.path.insert(0, str(HERE.parent / 'discrete_time'))
    from discrete_time.kernel_build import extension_args

package_name = 'numerical_structure'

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
    ext_modules=[Extension('numerical_structure._kernels', ['numerical_structure/_kernels.c'],
                           **extension_args(HERE, 'discrete_time'))],
    package_data={'numerical_structure': ['*_kernel.h', '_kernels.c']},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Shake-table NDE lab maintainers',
    maintainer_email='maintainers@shake-table-lab.org',
    description='Numerical structures for the NDE: linear and Eq. 11 trilinear hysteretic SDOF models, Eq. 6 velocity fusion (pure numpy) and the numerical_structure node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'numerical_structure = numerical_structure.node:main',
        ],
    },
)
