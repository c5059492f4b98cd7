"""Every import of each ament_python package is declared in its package.xml (rosdep keys), and nothing unused is."""
import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PYTHON_PACKAGES = ('fpr_control', 'fpr_sim', 'fpr_bringup')

# import name -> the rosdep key that provides it (ros/rosdistro: rosdep/python.yaml, jazzy/distribution.yaml)
ROSDEP_KEY = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib',
    'numba': 'python3-numba', 'llvmlite': 'python3-numba',   # numba's own code generator, installed with it
    'pinocchio': 'pinocchio', 'pymavlink': 'python3-pymavlink-pip', 'rosbags': 'python3-rosbags-pip',
    'mcap': 'mcap-ros2-support', 'mcap_ros2': 'mcap-ros2-support', 'pytest': 'python3-pytest',
    **{name: name for name in (   # ROS packages: the key is the package's name
        'rclpy', 'launch', 'launch_ros', 'ament_index_python', 'rosidl_parser', 'builtin_interfaces',
        'rcl_interfaces', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'nav_msgs', 'visualization_msgs',
        'diagnostic_msgs', 'rosgraph_msgs', 'tf2_msgs', 'fpr_msgs', 'fpr_control', 'fpr_sim', 'fpr_bringup')},
}
# imports rosdep has no key for: optional features (imported where used), pinned in requirements.txt instead
PIP_ONLY = {'ray': 'ray', 'pyarrow': 'pyarrow', 'meshcat': 'meshcat', 'playwright': 'playwright'}
# declared, though no source imports them: what runs beside the code
NOT_IMPORTED = {
    # build the C++ bridge; tf2_msgs: scene_messages imports it through importlib where installed
    'fpr_control': {'pybind11-dev', 'python3-dev', 'eigen', 'cmake', 'pkg-config', 'tf2_msgs'},
    'fpr_sim': {'pybind11-dev', 'python3-dev', 'eigen', 'cmake', 'pkg-config'},   # build the plant's step
}


def sources(package: str):
    """(file, is_test) of every Python file of the package except setup.py (the build's, not the package's)."""
    for path in sorted((ROOT / package).rglob('*.py')):
        if path.name != 'setup.py' and '__pycache__' not in path.parts:
            yield path, 'test' in path.relative_to(ROOT / package).parts


def third_party_imports(path: Path) -> set:
    """Top-level names `path` imports, less the standard library, modules beside it and the shared test-support
    modules of fpr_bringup/test (on every test's path through the root conftest.py)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name.split('.')[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split('.')[0])
    return {name for name in names
            if name not in sys.stdlib_module_names and not (path.parent / f'{name}.py').exists()
            and not (ROOT / 'fpr_bringup' / 'test' / f'{name}.py').exists()}


def declared(package: str) -> tuple[set, set]:
    """(run-time keys, test-only keys) of the package's package.xml."""
    root = ET.parse(ROOT / package / 'package.xml').getroot()
    keys = lambda *tags: {element.text.strip() for tag in tags for element in root.iter(tag)}  # noqa: E731
    return keys('depend', 'exec_depend', 'build_export_depend'), keys('test_depend')


def requirement_names() -> set:
    lines = (ROOT / 'requirements.txt').read_text().splitlines()
    return {
        re.split(r'[=<>!\[ ]', line.strip())[0].lower() for line in lines if line.strip() and not line.startswith('#')
    }


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_every_import_is_declared_by_its_rosdep_key(package):
    run_keys, test_keys = declared(package)
    missing, unknown = [], []
    for path, is_test in sources(package):
        for name in third_party_imports(path):
            where = f'{name} ({path.relative_to(ROOT)})'
            if name in PIP_ONLY:
                if PIP_ONLY[name] not in requirement_names():
                    missing.append(f'{where}: pip package {PIP_ONLY[name]} not in requirements.txt')
            elif name not in ROSDEP_KEY:
                unknown.append(where)
            elif name in PYTHON_PACKAGES and name != package and package in declared(name)[0]:
                if not is_test:   # a test may use a package above it, which colcon cannot list (a cycle)
                    missing.append(f'{where}: a cycle, {name} depends on {package} (layering goes one way)')
            elif ROSDEP_KEY[name] != package and ROSDEP_KEY[name] not in run_keys | (test_keys if is_test else set()):
                missing.append(f'{where}: <{"test_depend" if is_test else "exec_depend"}>{ROSDEP_KEY[name]}')
    assert not unknown, f'imports with no rosdep key in this test\'s table (add one): {sorted(set(unknown))}'
    assert not missing, f'{package}/package.xml lacks: {sorted(set(missing))}'


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_every_declared_dependency_is_used(package):
    run_keys, test_keys = declared(package)
    imported_keys = {ROSDEP_KEY.get(name) for path, _ in sources(package) for name in third_party_imports(path)}
    root = ET.parse(ROOT / package / 'package.xml').getroot()
    build_keys = {element.text.strip() for tag in ('build_depend', 'buildtool_depend') for element in root.iter(tag)}
    unused = (run_keys | test_keys | build_keys) - imported_keys - NOT_IMPORTED.get(package, set())
    assert not unused, f'{package}/package.xml declares what nothing uses: {sorted(unused)}'


def test_the_import_scan_sees_lazy_imports_and_skips_the_standard_library_and_test_helpers(tmp_path):
    (tmp_path / 'helper.py').write_text('')
    module = tmp_path / 'module.py'
    module.write_text('import os, numpy.linalg\nfrom . import sibling\nimport helper\n'
                      'def f():\n    from pymavlink.dialects import v20\n')
    assert third_party_imports(module) == {'numpy', 'pymavlink'}


# the subpackages of each package, lowest first: a module imports only from its own subpackage and those before it
SUBPACKAGE_ORDER = {
    'fpr_control': ('common', 'maths', 'controllers', 'interface', 'nodes'),
    'fpr_sim': ('plant', 'view', 'loop', 'batch', 'px4', 'nodes'),
}


def package_imports(path: Path, package: str) -> set:
    """The subpackages of `package` that `path` imports from (every import, lazy ones too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names = [alias.name for alias in node.names] if isinstance(node, ast.Import) else (
            [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else [])
        found |= {name.split('.')[1] for name in names if name.startswith(package + '.')}
    return found


def layering_violations(package: str) -> list:
    order = SUBPACKAGE_ORDER[package]
    violations = []
    for path in sorted((ROOT / package / package).rglob('*.py')):
        sub = path.relative_to(ROOT / package / package).parts[0]
        if sub not in order:   # the package's own __init__.py
            assert sub == '__init__.py', f'{path}: a module outside the subpackages {order}'
            continue
        above = {name for name in package_imports(path, package) if order.index(name) > order.index(sub)}
        violations += [f'{path.relative_to(ROOT)} imports {package}.{name}' for name in sorted(above)]
    return violations


@pytest.mark.parametrize('package', sorted(SUBPACKAGE_ORDER))
def test_every_import_inside_a_package_points_down_its_subpackages(package):
    assert set(path.name for path in (ROOT / package / package).iterdir() if path.is_dir()
               and path.name != '__pycache__') == set(SUBPACKAGE_ORDER[package])
    assert not layering_violations(package)


def test_the_layering_scan_sees_an_import_that_points_up(tmp_path, monkeypatch):
    tree = tmp_path / 'fpr_sim' / 'fpr_sim'
    for sub in SUBPACKAGE_ORDER['fpr_sim']:
        (tree / sub).mkdir(parents=True)
    (tree / '__init__.py').write_text('')
    (tree / 'plant' / 'model.py').write_text('def f():\n    from fpr_sim.batch.sweep import run_case\n')
    (tree / 'batch' / 'sweep.py').write_text('import fpr_sim.plant.model\n')
    monkeypatch.setattr(sys.modules[__name__], 'ROOT', tmp_path)
    assert layering_violations('fpr_sim') == ['fpr_sim/fpr_sim/plant/model.py imports fpr_sim.batch']
