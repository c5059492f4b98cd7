"""Where the shipped parameter and mission files are: the installed fpr_bringup share folder, else the source tree."""
from __future__ import annotations

from pathlib import Path


def config_path(name: str) -> Path:
    """Path of `fpr_bringup/config/<name>`; FileNotFoundError naming the places looked at."""
    looked = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            candidate = Path(get_package_share_directory("fpr_bringup")) / "config" / name
            looked.append(str(candidate))
            if candidate.is_file():
                return candidate
        except PackageNotFoundError:
            pass
    except ImportError:  # running from source without a ROS environment
        pass
    for parent in Path(__file__).resolve().parents:
        candidate = parent / "fpr_bringup" / "config" / name
        if candidate.is_file():
            return candidate
        looked.append(str(candidate))
    raise FileNotFoundError(f"config file '{name}' not found; looked at: {', '.join(looked[:4])} ...")
