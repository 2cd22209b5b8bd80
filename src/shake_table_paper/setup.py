from setuptools import find_packages, setup

package_name = 'shake_table_paper'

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
    description='The values of Enokida, Ikago & Kajiwara (2022): the parameters of its Sections 3-5 and its Tables 1-3.',
    license='Apache-2.0',
)
