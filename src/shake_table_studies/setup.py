from setuptools import find_packages, setup

package_name = 'shake_table_studies'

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
    description="Campaigns, studies and reports of the NDE lab: the paper's tables and YAML matrices on dask.distributed, robustness, delay and record studies with their figures, the system identification workflow and the HTML report.",
    license='Apache-2.0',
)
