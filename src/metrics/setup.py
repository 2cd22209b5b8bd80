from setuptools import find_packages, setup

package_name = 'metrics'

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
    description='Control-accuracy metrics S_t and S_f (paper Eq. 12), the scorer and rosbag2 recorder nodes, and bag analysis.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'scorer = metrics.scorer_node:main',
            'recorder = metrics.recorder_node:main',
            'live = metrics.live_node:main',
        ],
    },
)
