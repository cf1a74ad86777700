from setuptools import find_packages, setup

package_name = 'force_control_bags'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},  # colcon test runs the package's test/ with pytest
    zip_safe=True,
    maintainer='force_control maintainers',
    maintainer_email='maintainers@force-control.invalid',
    description='Bags of the force controller: bag_recorder, the MCAP writer and reader, analysis, plots, force_bag.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag_recorder = force_control_bags.recorder_node:main',
            'force_bag = force_control_bags.bag_cli:main',
        ],
    },
)
