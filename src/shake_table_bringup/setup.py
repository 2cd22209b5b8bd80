from glob import glob

from setuptools import Extension, find_packages, setup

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
    # The offline simulation's step loop, compiled (plain C on the CPython API: no dependency). Without fused
    # multiply-adds, so that its arithmetic rounds as Python's does and its numbers are the Python loop's.
    ext_modules=[Extension('shake_table_bringup._offline_loop', ['shake_table_bringup/_offline_loop.c'],
                           extra_compile_args=['-O2', '-ffp-contract=off', '-fno-fast-math', '-std=c99'])],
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
