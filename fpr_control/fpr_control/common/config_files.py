"""Where the shipped parameter and mission files are: a package's installed share folder, else the source tree.

Each package ships the files of its own concern in `<package>/config/`: fpr_control the robot's
parameters and missions, fpr_sim the PX4-in-the-loop file and the sample sweeps, fpr_bringup the
MAVLink bridge's file and the viewers' layouts. A caller names the packages it may read from, its
own and those below it, so that no package looks up into one that depends on it.
"""
from __future__ import annotations

from pathlib import Path

CONTROL_PACKAGE = "fpr_control"


def _share_folder(package: str) -> Path | None:
    """share/<package> of the ament index, None without a ROS environment or with the package not installed."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # running from source without a ROS environment
        return None
    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        return None


def config_path(name: str, *packages: str) -> Path:
    """Path of `<package>/config/<name>` for the first of `packages` (default fpr_control) that ships it;
    FileNotFoundError naming the places looked at."""
    looked = []
    for package in packages or (CONTROL_PACKAGE,):
        share = _share_folder(package)
        candidates = [share / "config" / name] if share else []
        # the source tree: <repository>/<package>/config/<name>, this file being <repository>/fpr_control/...
        candidates += [parent / package / "config" / name for parent in Path(__file__).resolve().parents]
        for candidate in candidates:
            if candidate.is_file():
                return candidate
            looked.append(str(candidate))
    raise FileNotFoundError(f"config file '{name}' not found; looked at: {', '.join(looked[:4])} ...")
