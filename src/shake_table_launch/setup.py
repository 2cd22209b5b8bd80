from setuptools import find_packages, setup

package_name = 'shake_table_launch'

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
    description="The graph launch of the NDE lab: a case to the nodes' parameters, the nodes started grouped, composed or one per process, the supervisor's bounded waits, the run summary and exit statuses from the bag, the parameter reference.",
    license='Apache-2.0',
)
