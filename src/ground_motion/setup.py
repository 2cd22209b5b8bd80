from setuptools import find_packages, setup

package_name = 'ground_motion'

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
    description='The experiment\'s reference: ground-motion records read, converted, resampled, scaled and windowed, '
                'the same for every controller, the scorer, the recorder and the offline simulation.',
    license='Apache-2.0',
)
