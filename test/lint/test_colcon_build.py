"""
Build the package with colcon (as an ament_python package) and check the install tree.

No ROS distro is needed: colcon-core, colcon-ros and ament_package from PyPI
(the ``test`` extra) are enough to build it, and the build runs with the
Python interpreter that runs the tests.
"""

import glob
import importlib.util
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

PACKAGE = 'cnf_fuzzy_ros'
PACKAGE_ROOT = Path(__file__).resolve().parents[2]
SOURCE_ITEMS = [
    'package.xml', 'setup.py', 'setup.cfg', 'README.md',
    'resource', PACKAGE, 'config',
]
CONSOLE_SCRIPTS = {
    'cnf_fuzzy_sim': 'cnf_fuzzy_ros.apps.simulate',
    'cnf_fuzzy_bringup': 'cnf_fuzzy_ros.apps.bringup',
    'cnf_fuzzy_analyze': 'cnf_fuzzy_ros.apps.analyze',
    'cnf_fuzzy_bench': 'cnf_fuzzy_ros.benchmarks.bench',
    'plant_sim': 'cnf_fuzzy_ros.ros.plant_node',
    'trajectory_generator': 'cnf_fuzzy_ros.ros.trajectory_node',
    'cnf_controller': 'cnf_fuzzy_ros.ros.controller_node',
    'bag_recorder': 'cnf_fuzzy_ros.ros.recorder_node',
    'cnf_fuzzy_lifecycle': 'cnf_fuzzy_ros.ros.lifecycle_client',
}
COLCON_MAIN = 'import sys; from colcon_core.command import main; sys.exit(main())'
BUILD_TIMEOUT_S = 600
RUN_TIMEOUT_S = 120

CHECK_MAIN = """
import importlib
import sys

module = importlib.import_module(sys.argv[1])
assert callable(getattr(module, 'main', None)), module.__name__ + '.main is not callable'
assert module.__file__.startswith(sys.argv[2]), module.__file__ + ' is not installed'
"""


def _missing_colcon():
    for module, dist in (('colcon_core', 'colcon-core'),
                         ('colcon_ros', 'colcon-ros'),
                         ('ament_package', 'ros-jazzy-ament-package')):
        if importlib.util.find_spec(module) is None:
            return (f'{module} is not importable: install {dist} '
                    "(pip install -e '.[test]') to build with colcon")
    return None


def _copy_sources(destination):
    destination.mkdir(parents=True)
    ignore = shutil.ignore_patterns('__pycache__', '*.pyc', '*.egg-info')
    for name in SOURCE_ITEMS:
        source = PACKAGE_ROOT / name
        if source.is_dir():
            shutil.copytree(source, destination / name, ignore=ignore)
        elif source.is_file():
            shutil.copy2(source, destination / name)


class Workspace:
    """Paths of a colcon workspace built in a temporary directory."""

    def __init__(self, root):
        self.root = root
        self.src = root / 'src'
        self.build = root / 'build'
        self.install = root / 'install'
        self.log = root / 'log'
        self.prefix = self.install / PACKAGE
        self.lib = self.prefix / 'lib' / PACKAGE
        self.share = self.prefix / 'share' / PACKAGE

    def site_packages(self):
        found = glob.glob(str(self.prefix / 'lib' / 'python*' / 'site-packages'))
        assert len(found) == 1, f'expected one site-packages in {self.prefix}: {found}'
        return Path(found[0])

    def run_env(self, base):
        """Return ``base`` plus the variables that make the install tree usable."""
        env = dict(base)
        env['PYTHONPATH'] = os.pathsep.join(
            [str(self.site_packages())] + [p for p in [base.get('PYTHONPATH')] if p])
        env['AMENT_PREFIX_PATH'] = os.pathsep.join([str(self.prefix), sys.prefix])
        return env


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    reason = _missing_colcon()
    if reason:
        pytest.skip(reason)
    ws = Workspace(tmp_path_factory.mktemp('colcon_ws'))
    _copy_sources(ws.src / PACKAGE)
    env = dict(os.environ)
    env['PATH'] = os.pathsep.join([os.path.dirname(sys.executable), env.get('PATH', '')])
    # Keep user-level colcon defaults and mixins out of the build.
    env['COLCON_HOME'] = str(ws.root / 'colcon_home')
    env.pop('COLCON_DEFAULTS_FILE', None)
    cmd = [
        sys.executable, '-c', COLCON_MAIN,
        '--log-base', str(ws.log),
        'build',
        '--base-paths', str(ws.src),
        '--build-base', str(ws.build),
        '--install-base', str(ws.install),
        '--event-handlers', 'console_direct+',
    ]
    result = subprocess.run(
        cmd, cwd=ws.root, env=env, stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        timeout=BUILD_TIMEOUT_S)
    assert result.returncode == 0, (
        f'colcon build failed ({result.returncode}):\n{result.stdout[-8000:]}')
    return ws


def test_console_scripts_installed(workspace):
    missing = [name for name in CONSOLE_SCRIPTS
               if not os.access(workspace.lib / name, os.X_OK)]
    assert not missing, f'not installed in {workspace.lib}: {missing}'


def test_share_files_installed(workspace):
    assert (workspace.share / 'package.xml').is_file()
    assert (workspace.share / 'config' / 'paper.yaml').is_file()
    marker = (workspace.prefix / 'share' / 'ament_index' / 'resource_index'
              / 'packages' / PACKAGE)
    assert marker.is_file()


def test_ament_index_finds_installed_package(workspace, ros_env):
    if importlib.util.find_spec('ament_index_python') is None:
        pytest.skip('ament_index_python is not importable')
    code = ('from ament_index_python.packages import get_package_share_directory; '
            f'print(get_package_share_directory({PACKAGE!r}))')
    result = subprocess.run(
        [sys.executable, '-c', code], cwd=workspace.root,
        env=workspace.run_env(ros_env), stdin=subprocess.DEVNULL, capture_output=True, text=True,
        timeout=RUN_TIMEOUT_S)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()) == workspace.share


@pytest.mark.parametrize('script', sorted(CONSOLE_SCRIPTS))
def test_entry_point_main_is_callable(workspace, ros_env, script):
    result = subprocess.run(
        [sys.executable, '-c', CHECK_MAIN, CONSOLE_SCRIPTS[script],
         str(workspace.site_packages())],
        cwd=workspace.root, env=workspace.run_env(ros_env), stdin=subprocess.DEVNULL,
        capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert result.returncode == 0, result.stdout + result.stderr


def test_installed_cnf_fuzzy_sim_help(workspace, ros_env):
    result = subprocess.run(
        [str(workspace.lib / 'cnf_fuzzy_sim'), '--help'],
        cwd=workspace.root, env=workspace.run_env(ros_env), stdin=subprocess.DEVNULL,
        capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip(), 'cnf_fuzzy_sim --help printed nothing'
