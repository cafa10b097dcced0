"""Where the package's shipped files live, in a source checkout and in an installed (colcon/ament) layout."""

from __future__ import annotations

from pathlib import Path


def config_dir() -> Path:
    """The ``config/`` folder: the source tree's when running from a checkout (editable install), else the
    installed ``share/vphmpc_ros/config``.
    """
    source = Path(__file__).resolve().parents[2] / 'config'
    if source.is_dir():
        return source
    from ament_index_python.packages import get_package_share_directory  # here: only the installed layout needs it

    return Path(get_package_share_directory('vphmpc_ros')) / 'config'


def resolve_config_file(name_or_path: str | Path, subdir: str) -> Path:
    """A YAML path as given, or ``config/<subdir>/<name>.yaml`` for a bare name such as ``manta``."""
    candidate = Path(name_or_path)
    if candidate.suffix in ('.yaml', '.yml') or candidate.parent != Path('.'):
        return candidate
    return config_dir() / subdir / f'{candidate}.yaml'
