from setuptools import find_packages, setup

package_name = 'table_plant'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Shake-table NDE lab maintainers',
    maintainer_email='maintainers@shake-table-lab.org',
    description='Shake table plant for the NDE: equivalent closed-loop, inner-loop and mounted-structure table models (pure numpy/scipy) and the table_plant node that owns the 1 kHz clock.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'table_plant = table_plant.node:main',
        ],
    },
)
