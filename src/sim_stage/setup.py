from glob import glob

from setuptools import find_packages, setup

package_name = 'sim_stage'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/jhu_stage.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='force_control maintainers',
    maintainer_email='maintainers@force-control.invalid',
    description='Simulated velocity-servoed axis with a force sensor (plant, sensor, stage node).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_stage = sim_stage.stage_node:main',
        ],
    },
)
