from setuptools import find_packages, setup

package_name = 'shake_table_graph'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['fastdds_profile.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Shake-table NDE lab maintainers',
    maintainer_email='maintainers@shake-table-lab.org',
    description="The NDE graph's plumbing: topic names and QoS, run identity, the node runtime and registry, the "
                'answer protocol and parameter declaration.',
    license='Apache-2.0',
)
