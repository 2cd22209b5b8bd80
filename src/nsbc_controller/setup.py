from setuptools import find_packages, setup

package_name = 'nsbc_controller'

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
    description='NSBC and IBC shake-table controllers (paper Eq. 13-15): linear model, feed-forward, nonlinear-signal feedback, ground-motion records (pure numpy/scipy) and the nsbc_controller node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'nsbc_controller = nsbc_controller.node:main',
        ],
    },
)
