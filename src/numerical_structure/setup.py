from setuptools import find_packages, setup

package_name = 'numerical_structure'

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
    description='Numerical structures for the NDE: linear and Eq. 11 trilinear hysteretic SDOF models, Eq. 6 velocity fusion (pure numpy) and the numerical_structure node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'numerical_structure = numerical_structure.node:main',
        ],
    },
)
