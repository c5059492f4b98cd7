# shellcheck shell=bash
# fpr workspace environment. Source it (bash):   source scripts/env.sh
#
# Sets up, in this order:
#   * /opt/ros/jazzy/setup.bash if that exists (system mode; FPR_USE_ROS_WHEELS=1 disables;
#     FPR_ROS_DISTRO_PREFIX names another ROS prefix);
#   * the venv (.venv, or $FPR_VENV): PATH, VIRTUAL_ENV;
#   * wheels mode: the venv as the ROS prefix: AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH,
#     LD_LIBRARY_PATH (+ .venv/lib);
#   * ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (unless already set, e.g. to SUBNET on purpose)
#     and RMW_IMPLEMENTATION=rmw_fastrtps_cpp (unless already set);
#   * the built workspace, install/setup.bash (skipped with FPR_ENV_NO_WORKSPACE=1).
# Quiet with FPR_ENV_QUIET=1. Returns non-zero if the venv is missing (run `make setup`).

_fpr_src="${BASH_SOURCE[0]:-$0}"
_fpr_root="$(cd "$(dirname "$_fpr_src")/.." && pwd)"
_fpr_venv="${FPR_VENV:-$_fpr_root/.venv}"

_fpr_prepend() {  # _fpr_prepend VAR DIR: put DIR first in the colon list VAR, once
  local var="$1" dir="$2" cur
  cur="${!var:-}"
  case ":$cur:" in
    *":$dir:"*) ;;
    *) export "$var"="$dir${cur:+:$cur}" ;;
  esac
}

if [ ! -x "$_fpr_venv/bin/python" ]; then
  echo "fpr env: no virtual environment at $_fpr_venv; run 'make setup' (scripts/setup.sh) first" >&2
  unset _fpr_src _fpr_root _fpr_venv
  unset -f _fpr_prepend
  return 1 2>/dev/null || exit 1
fi

_fpr_ros="${FPR_ROS_DISTRO_PREFIX:-/opt/ros/jazzy}"
if [ -f "$_fpr_ros/setup.bash" ] && [ "${FPR_USE_ROS_WHEELS:-0}" != "1" ]; then
  FPR_ROS_MODE=system
  # ROS's setup scripts are not `set -u` clean
  case $- in *u*) _fpr_had_u=1; set +u ;; *) _fpr_had_u=0 ;; esac
  # shellcheck disable=SC1091
  source "$_fpr_ros/setup.bash"
  [ "$_fpr_had_u" = 1 ] && set -u
  unset _fpr_had_u
else
  FPR_ROS_MODE=wheels
fi
export FPR_ROS_MODE

# venv (like bin/activate, without its prompt handling)
export VIRTUAL_ENV="$_fpr_venv"
_fpr_prepend PATH "$_fpr_venv/bin"
unset PYTHONHOME

if [ "$FPR_ROS_MODE" = wheels ]; then
  # The venv is the ROS prefix: the wheels install share/<pkg>, lib/lib*.so, include/ and
  # share/<pkg>/cmake directly under it. (The wheels' own ros_wheels_bootstrapper also adds
  # .venv/lib to LD_LIBRARY_PATH by re-executing each Python once; setting it here too makes
  # non-Python tools work.)
  _fpr_prepend AMENT_PREFIX_PATH "$_fpr_venv"
  _fpr_prepend CMAKE_PREFIX_PATH "$_fpr_venv"
  _fpr_prepend LD_LIBRARY_PATH "$_fpr_venv/lib"
fi

export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export FPR_ROOT="$_fpr_root"

if [ "${FPR_ENV_NO_WORKSPACE:-0}" != "1" ]; then
  if [ -f "$_fpr_root/install/setup.bash" ]; then
    case $- in *u*) _fpr_had_u=1; set +u ;; *) _fpr_had_u=0 ;; esac
    # shellcheck disable=SC1091
    source "$_fpr_root/install/setup.bash"
    [ "$_fpr_had_u" = 1 ] && set -u
    unset _fpr_had_u
    # The suite's command-line tools (fpr-*) live with the nodes in install/<pkg>/lib/<pkg>;
    # put those folders on PATH so `fpr-paper-sim`, `fpr-launch`, ... work as typed.
    for _fpr_bin in "$_fpr_root"/install/fpr_*/lib/fpr_*; do
      [ -d "$_fpr_bin" ] && _fpr_prepend PATH "$_fpr_bin"
    done
    unset _fpr_bin
  elif [ "${FPR_ENV_QUIET:-0}" != "1" ]; then
    echo "fpr env: workspace not built yet ($_fpr_root/install missing); run 'make setup'" >&2
  fi
fi

if [ "${FPR_ENV_QUIET:-0}" != "1" ]; then
  echo "fpr env: mode=$FPR_ROS_MODE venv=$_fpr_venv RMW=$RMW_IMPLEMENTATION discovery=$ROS_AUTOMATIC_DISCOVERY_RANGE" >&2
fi
unset _fpr_src _fpr_root _fpr_venv _fpr_ros
unset -f _fpr_prepend
