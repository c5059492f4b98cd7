"""The C++ bridge builds against a Pinocchio outside the pip wheel's cmeel layout (CMake package or pkg-config)."""
import ctypes
import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1]
WHEEL_PREFIX = (
    Path(pin.__file__).resolve().parents[4]
)  # <site-packages>/cmeel.prefix/lib/python3.X/site-packages/pinocchio
DEFINES = ['PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION', 'BOOST_MPL_LIMIT_LIST_SIZE=30', 'BOOST_MPL_LIMIT_VECTOR_SIZE=30',
           'BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS', 'BOOST_FUSION_INVOKE_MAX_ARITY=12']

pytestmark = pytest.mark.skipif(shutil.which('cmake') is None or not (WHEEL_PREFIX / 'include' / 'pinocchio').is_dir(),
                                reason='needs cmake and the pin wheel (the headers and libraries re-homed here)')


def plain_prefix(root: Path) -> Path:
    """The wheel's Pinocchio, Eigen and Boost placed under root/{include,lib} as a distribution installs them."""
    (root / 'include').mkdir(parents=True)
    (root / 'lib').mkdir()
    for name in ('pinocchio', 'boost'):
        (root / 'include' / name).symlink_to(WHEEL_PREFIX / 'include' / name)
    (root / 'include' / 'eigen3').symlink_to(WHEEL_PREFIX / 'include' / 'eigen3')
    for library in (WHEEL_PREFIX / 'lib').glob('lib*.so*'):
        (root / 'lib' / library.name).symlink_to(library)
    return root


def write_cmake_package(prefix: Path) -> None:
    """A pinocchioConfig.cmake as a system install has it: an imported pinocchio::pinocchio_default."""
    folder = prefix / 'lib' / 'cmake' / 'pinocchio'
    folder.mkdir(parents=True)
    (folder / 'pinocchioConfig.cmake').write_text(f"""
add_library(pinocchio::pinocchio_default SHARED IMPORTED)
set_target_properties(pinocchio::pinocchio_default PROPERTIES
  IMPORTED_LOCATION "{prefix}/lib/libpinocchio_default.so"
  INTERFACE_INCLUDE_DIRECTORIES "{prefix}/include;{prefix}/include/eigen3"
  INTERFACE_COMPILE_DEFINITIONS "{';'.join(DEFINES)}"
  INTERFACE_LINK_LIBRARIES "{prefix}/lib/libboost_serialization.so")
""")


def write_pkg_config(prefix: Path) -> None:
    """A pinocchio.pc as a system install has it."""
    folder = prefix / 'lib' / 'pkgconfig'
    folder.mkdir(parents=True)
    (folder / 'pinocchio.pc').write_text(f"""prefix={prefix}
Name: pinocchio
Description: rigid body dynamics (re-homed for a test)
Version: {pin.__version__}
Cflags: -I${{prefix}}/include -I${{prefix}}/include/eigen3 {' '.join('-D' + d for d in DEFINES)}
Libs: -L${{prefix}}/lib -Wl,-rpath,${{prefix}}/lib -lpinocchio_default -lboost_serialization
""")


def build_bridge(tmp_path: Path, env: dict) -> tuple[Path, str]:
    """setup.py build_ext into tmp_path: the module built and the build's output."""
    done = subprocess.run([sys.executable, 'setup.py', 'build_ext', '--build-temp', str(tmp_path / 'build'),
                           '--build-lib', str(tmp_path / 'lib_out')],
                          cwd=PACKAGE_DIR, env=env, capture_output=True, text=True, timeout=3000)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    (module,) = (tmp_path / 'lib_out' / 'fpr_control' / 'maths').glob('_pinocchio_bridge*.so')
    return module, done.stdout + done.stderr


def load_module(path: Path):
    spec = importlib.util.spec_from_file_location('_pinocchio_bridge', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.parametrize('how', ['cmake', 'pkg-config'])
def test_the_bridge_builds_and_runs_against_a_pinocchio_found_outside_the_wheel(tmp_path, how):
    prefix = plain_prefix(tmp_path / 'prefix')
    env = dict(os.environ)
    if how == 'cmake':
        write_cmake_package(prefix)
        env['CMAKE_PREFIX_PATH'] = f"{prefix}{os.pathsep}{env.get('CMAKE_PREFIX_PATH', '')}"
        expected_source = f'CMake package {prefix}/lib/cmake/pinocchio'
    else:
        write_pkg_config(prefix)
        env['PKG_CONFIG_PATH'] = str(prefix / 'lib' / 'pkgconfig')
        expected_source = f'pkg-config pinocchio.pc {prefix}'

    module_path, log = build_bridge(tmp_path, env)

    assert f'Pinocchio from {expected_source}' in log
    linked = subprocess.run(['ldd', str(module_path)], capture_output=True, text=True, check=True).stdout
    assert f'libpinocchio_default.so => {prefix}/lib/' in linked.replace('\t', '')
    bridge = load_module(module_path)
    assert bridge.pinocchio_version == pin.__version__
    # its ABA, called as the kernels call it (by address), against Python's Pinocchio
    model = pin.buildSampleModelManipulator()
    handle = bridge.Handle(model.saveToString())
    aba = ctypes.CFUNCTYPE(None, ctypes.c_void_p, *[ctypes.c_void_p] * 4)(bridge.symbols()['fpr_aba'])
    rng = np.random.default_rng(3)
    q, v, tau = (rng.normal(size=model.nv) for _ in range(3))
    out = np.zeros(model.nv)
    aba(handle.address, q.ctypes.data, v.ctypes.data, tau.ctypes.data, out.ctypes.data)
    np.testing.assert_allclose(out, pin.aba(model, model.createData(), q, v, tau), rtol=1e-12, atol=1e-12)


def test_a_build_without_any_pinocchio_names_every_place_it_looked(tmp_path):
    env = {key: value for key, value in os.environ.items() if key not in ('CMAKE_PREFIX_PATH', 'PKG_CONFIG_PATH')}
    done = subprocess.run(['cmake', '-S', str(PACKAGE_DIR / 'src'), '-B', str(tmp_path),
                           f'-DPython_EXECUTABLE={sys.executable}', f'-DFPR_BRIDGE_OUTPUT_DIR={tmp_path}',
                           f'-DFPR_WHEEL_PREFIXES={tmp_path / "no-wheel"}'],
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode != 0
    message = ' '.join(done.stderr.split())
    assert 'fpr_control needs Pinocchio' in message
    for place in (
        'CMAKE_PREFIX_PATH',
        'PKG_CONFIG_PATH',
        f'FPR_WHEEL_PREFIXES=\'{tmp_path / "no-wheel"}\'',
        'rosdep install',
    ):
        assert place in message
