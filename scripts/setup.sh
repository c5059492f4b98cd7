#!/usr/bin/env bash
# fpr workspace set-up (called by `make setup`; idempotent, safe to re-run).
#
#  1. creates the virtual environment .venv (python3 -m venv) if it is absent;
#  2. installs requirements.txt into it, but only when requirements.txt (or the mode, the
#     Python version, or scripts/fix_ros_wheel_cmake.py) changed since the last successful
#     install: stamp file .venv/.fpr-requirements.sha256;
#  3. right after such an install, rewrites the build-machine paths (/opt/python/cp311-cp311/...)
#     that the ROS wheels' exported CMake files still name (scripts/fix_ros_wheel_cmake.py);
#  4. runs `colcon build --symlink-install` of the workspace's packages with .venv as the
#     ROS prefix (AMENT_PREFIX_PATH = CMAKE_PREFIX_PATH = .venv; see scripts/env.sh), unless its
#     inputs are those of the last build (stamp build/.fpr-build-inputs.sha256);
#  5. compiles the numba kernels into their on-disk cache (scripts/warm_kernels.py).
#
# Two modes:
#  * wheels (default here): ROS 2 Jazzy from the PyPI wheels in requirements.txt, .venv is
#    the ROS prefix;
#  * system: /opt/ros/jazzy exists -> it is sourced, the ros-jazzy-* wheels are skipped, the
#    other requirements go into a venv made with --system-site-packages (numpy is held at
#    the system's version, which the ROS message extensions were compiled against).
#    FPR_USE_ROS_WHEELS=1 forces the wheels mode even then.
#
# Options:  --no-build   stop after the venv / pip step
#           --force-pip  re-install even if the stamp matches
#           --build-only skip the requirements check when a stamped venv exists
# Environment: FPR_PYTHON (interpreter for the venv, default python3, /usr/bin/python3 in
#              system mode), FPR_VENV (default <repo>/.venv), COLCON_ARGS (extra colcon args),
#              FPR_ROS_DISTRO_PREFIX (the system ROS, default /opt/ros/jazzy),
#              FPR_USE_ROS_WHEELS=1 (wheels even if the system ROS exists).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${FPR_VENV:-$ROOT/.venv}"
ROS_SYSTEM="${FPR_ROS_DISTRO_PREFIX:-/opt/ros/jazzy}"
DO_BUILD=1
FORCE_PIP=0
BUILD_ONLY=0
for arg in "$@"; do
  case "$arg" in
    --no-build) DO_BUILD=0 ;;
    --force-pip) FORCE_PIP=1 ;;
    --build-only) BUILD_ONLY=1 ;;
    -h|--help) sed -n '2,30p' "$0"; exit 0 ;;
    *) echo "setup.sh: unknown option $arg" >&2; exit 2 ;;
  esac
done

log() { echo "[fpr setup] $*"; }
t_start=$(date +%s%N)

if [ -f "$ROS_SYSTEM/setup.bash" ] && [ "${FPR_USE_ROS_WHEELS:-0}" != "1" ]; then
  MODE=system
  PY="${FPR_PYTHON:-/usr/bin/python3}"
else
  MODE=wheels
  PY="${FPR_PYTHON:-python3}"
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

# One set-up at a time per work tree (several people / make targets may share it).
exec 9>"$ROOT/.fpr-setup.lock"
if ! flock -n 9; then
  log "another set-up runs in this tree; waiting for it..."
  flock 9
fi

# ---------------------------------------------------------------- 1. virtual environment
want_system_site=false
[ "$MODE" = system ] && want_system_site=true
if [ -x "$VENV/bin/python" ]; then
  have_system_site=$(sed -n 's/^include-system-site-packages *= *//p' "$VENV/pyvenv.cfg" 2>/dev/null || true)
  if [ "$have_system_site" != "$want_system_site" ]; then
    log "venv $VENV was made for the other mode (system-site-packages=$have_system_site); recreating"
    rm -rf "$VENV"
  fi
fi
if [ ! -x "$VENV/bin/python" ]; then
  log "creating venv $VENV with $("$PY" -c 'import sys; print(sys.executable, sys.version.split()[0])') (mode: $MODE)"
  if [ "$MODE" = system ]; then
    "$PY" -m venv --system-site-packages "$VENV"
  else
    "$PY" -m venv "$VENV"
  fi
fi
# colcon must not take the wheels' share/*/package.xml for workspace packages.
touch "$VENV/COLCON_IGNORE"

# ---------------------------------------------------------------- 2. requirements
STAMP="$VENV/.fpr-requirements.sha256"
stamp_value=$( {
  echo "mode=$MODE"
  "$VENV/bin/python" -c 'import sys; print(sys.version)'
  cat "$ROOT/requirements.txt"
  cat "$ROOT/scripts/fix_ros_wheel_cmake.py"
} | sha256sum | cut -d' ' -f1)

if [ "$BUILD_ONLY" = 1 ] && [ -f "$STAMP" ]; then
  log "--build-only: not checking the requirements"
elif [ "$FORCE_PIP" = 1 ] || [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$stamp_value" ]; then
  t_pip=$(date +%s)
  rm -f "$STAMP"
  REQ="$ROOT/requirements.txt"
  PIP_EXTRA=()
  if [ "$MODE" = system ]; then
    # The system's ROS (its rclpy, message modules) replaces the ros-jazzy-* wheels, and its
    # numpy must stay: the message C extensions of /opt/ros were compiled against it.
    REQ="$VENV/.fpr-requirements.system.txt"
    grep -v -E '^[[:space:]]*(ros-jazzy-|numpy[=<>! ]|numpy$)' "$ROOT/requirements.txt" > "$REQ"
    sys_numpy=$("$PY" -c 'import numpy; print(numpy.__version__)' 2>/dev/null || true)
    if [ -n "$sys_numpy" ]; then
      echo "numpy==$sys_numpy" > "$VENV/.fpr-constraints.system.txt"
      PIP_EXTRA=(-c "$VENV/.fpr-constraints.system.txt")
      log "system mode: keeping the system numpy $sys_numpy"
    fi
  fi
  log "installing $(basename "$REQ") into $VENV (stamp changed or absent)"
  "$VENV/bin/python" -m pip install --disable-pip-version-check --no-input --progress-bar off -q \
      -r "$REQ" ${PIP_EXTRA[@]+"${PIP_EXTRA[@]}"} \
      2> >(grep -v "^WARNING: Location 'file:" >&2)   # this machine's empty local index dirs
  if [ "$MODE" = wheels ]; then
    log "rewriting the wheels' CMake build paths"
    "$VENV/bin/python" "$ROOT/scripts/fix_ros_wheel_cmake.py" --prefix "$VENV"
  fi
  echo "$stamp_value" > "$STAMP"
  log "requirements installed in $(( $(date +%s) - t_pip )) s"
else
  log "requirements unchanged (stamp matches), skipping pip"
fi

if [ "$MODE" = wheels ]; then
  # Make the venv a prefix that colcon can chain: install/setup.bash then sources
  # .venv/local_setup.bash, which puts the venv on AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH.
  for sh in sh bash zsh; do
    f="$VENV/local_setup.$sh"
    content="# generated by fpr scripts/setup.sh: this venv is the ROS 2 prefix of the PyPI wheels
_fpr_p=\"$VENV\"
case \":\${AMENT_PREFIX_PATH:-}:\" in *\":\$_fpr_p:\"*) ;; *) AMENT_PREFIX_PATH=\"\$_fpr_p\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}\"; export AMENT_PREFIX_PATH ;; esac
case \":\${CMAKE_PREFIX_PATH:-}:\" in *\":\$_fpr_p:\"*) ;; *) CMAKE_PREFIX_PATH=\"\$_fpr_p\${CMAKE_PREFIX_PATH:+:\$CMAKE_PREFIX_PATH}\"; export CMAKE_PREFIX_PATH ;; esac
case \":\${LD_LIBRARY_PATH:-}:\" in *\":\$_fpr_p/lib:\"*) ;; *) LD_LIBRARY_PATH=\"\$_fpr_p/lib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}\"; export LD_LIBRARY_PATH ;; esac
case \":\${PATH:-}:\" in *\":\$_fpr_p/bin:\"*) ;; *) PATH=\"\$_fpr_p/bin\${PATH:+:\$PATH}\"; export PATH ;; esac
unset _fpr_p"
    if [ ! -f "$f" ] || [ "$(cat "$f")" != "$content" ]; then
      printf '%s\n' "$content" > "$f"
    fi
  done
fi

[ "$DO_BUILD" = 1 ] || { log "done (no build)"; exit 0; }

# ---------------------------------------------------------------- 3. colcon build
set +u
# environment without the workspace's own install/ (never build with it sourced)
FPR_ENV_NO_WORKSPACE=1 FPR_ENV_QUIET=1 source "$ROOT/scripts/env.sh"
set -u
cd "$ROOT"
# setuptools under colcon's symlink install does not see an edited C++ source or CMake recipe: an
# extension older than its source or the shared recipe (fpr_control/src/pinocchio_module.cmake) is
# removed with its build folder, so colcon compiles it again.
rebuild_if_stale() {  # package module source
  local so
  for so in "$ROOT/$1/$1/$2"*.so; do
    if [ -f "$so" ] && { [ "$ROOT/$1/src/$3" -nt "$so" ] || [ "$ROOT/fpr_control/src/pinocchio_module.cmake" -nt "$so" ]; }; then
      log "$1/src/$3 or its CMake recipe changed: rebuilding $1's C++ extension $2"
      rm -rf "$so" "$ROOT/build/$1/build"
    fi
  done
}
rebuild_if_stale fpr_control _pinocchio_bridge pinocchio_bridge.cpp
rebuild_if_stale fpr_sim _plant_step plant_step.cpp
# --symlink-install: Python sources, config/*.yaml and launch/*.py are linked, not copied, so edits
# to them need no rebuild; only new files (modules, entry points, data files) and edited interfaces,
# package manifests, setup files or C++ sources do. So a build whose inputs are those of the last
# one (the packages' file list and the contents of everything else colcon reads) is skipped: a
# no-op colcon build still takes about 5 s, on every `make demo` and `make test`.
build_inputs() {
  local packages
  packages=$(find . -mindepth 2 -maxdepth 2 -name package.xml -not -path './build/*' -not -path './install/*' \
             -printf '%h\n' | sort)
  {
    echo "prefix ${AMENT_PREFIX_PATH%%:*} args ${COLCON_ARGS:-}"
    # shellcheck disable=SC2086
    find $packages -type f -not -path '*/__pycache__/*' -not -name '*.pyc' | LC_ALL=C sort
    # shellcheck disable=SC2086
    find $packages -type f \( -name package.xml -o -name setup.py -o -name setup.cfg -o -name CMakeLists.txt \
      -o -name '*.msg' -o -name '*.srv' -o -name '*.action' -o -name '*.cpp' -o -name '*.hpp' -o -name '*.cmake' \
      -o -path '*/resource/*' \) -not -path '*/__pycache__/*' -print0 | LC_ALL=C sort -z | xargs -0 sha256sum
  } | sha256sum | cut -d' ' -f1
}
BUILD_STAMP="$ROOT/build/.fpr-build-inputs.sha256"
elapsed() { local ms=$(( ($(date +%s%N) - $1) / 1000000 )); printf '%d.%01d' $((ms / 1000)) $(((ms % 1000) / 100)); }
if [ -f "$BUILD_STAMP" ] && [ -f "$ROOT/install/setup.bash" ] && [ "$(cat "$BUILD_STAMP")" = "$(build_inputs)" ]; then
  log "build inputs unchanged (stamp matches), skipping colcon"
else
  t_build=$(date +%s%N)
  log "colcon build --symlink-install (prefix: ${AMENT_PREFIX_PATH%%:*})"
  rm -f "$BUILD_STAMP"
  # shellcheck disable=SC2086
  colcon build --symlink-install \
    --event-handlers console_cohesion- status- desktop_notification- terminal_title- summary+ \
    ${COLCON_ARGS:-}
  build_inputs > "$BUILD_STAMP"  # after the build: the C++ extensions it wrote are in the file list
  log "build took $(elapsed "$t_build") s"
fi
# The numba kernels compile on first use and are cached next to their modules.
set +u
FPR_ENV_QUIET=1 source "$ROOT/scripts/env.sh"
set -u
python "$ROOT/scripts/warm_kernels.py"
log "set-up done in $(elapsed "$t_start") s; use it with: source scripts/env.sh"
