from glob import glob

from setuptools import find_packages, setup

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
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Shake-table NDE lab maintainers',
    maintainer_email='maintainers@shake-table-lab.org',
    description='Bring-up of the NDE lab: the shake-table command (its parser and handlers) and the parameter files.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'shake-table = shake_table_bringup.cli:main',
        ],
    },
)
