from setuptools import find_packages, setup

package_name = 'discrete_time'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    package_data={'discrete_time': ['kernel_io.h']},   # the kernels' shared header (kernel_build.py)
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Shake-table NDE lab maintainers',
    maintainer_email='maintainers@shake-table-lab.org',
    description='Discrete-time design the cores share at run time, on numpy alone: the zero-order hold, transfer '
                'function and state-space conversions, Butterworth filters, polyphase resampling.',
    license='Apache-2.0',
)
