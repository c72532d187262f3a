"""Build script of the rotor_monitor ament_python package."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'rotor_monitor'

# pip ignores setup.cfg's install_scripts, so the executables that `ros2 run` looks for in
# <prefix>/lib/rotor_monitor are shipped as small wrapper scripts through data_files; they
# work the same after `pip install` and after a colcon build, and keep generic names such
# as `sim` off the user's PATH.
setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
        (os.path.join('share', package_name, 'launch'), glob('launch/*.launch.py')),
        (os.path.join('lib', package_name), ['scripts/sim', 'scripts/detector']),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'numba', 'matplotlib',
                      'rerun-sdk>=0.23.1,<0.47', 'mcap', 'mcap-ros2-support', 'tqdm',
                      'pyyaml', 'dask[distributed]', 'pyarrow', 'pillow'],
    extras_require={'test': ['pytest', 'hypothesis']},
    zip_safe=False,
    maintainer='rotor_monitor maintainers',
    maintainer_email='maintainers@rotor-monitor.dev',
    description='Friction-induced backward whirl monitoring: Filippov rotor/stator '
                'simulator, probe driver and detector nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'rotor-monitor = rotor_monitor.core.cli:main',
        ],
    },
)
