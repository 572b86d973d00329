"""Find executables and package files through the ament index, as ``ros2 run`` does.

An ament_python package installs its executables in ``<prefix>/lib/<package>/``
(setup.cfg's ``install_scripts``) and registers itself with a marker under
``<prefix>/share/ament_index/resource_index/packages``.
"""

from __future__ import annotations

import os
import pathlib

from ament_index_python.packages import PackageNotFoundError as AmentPackageNotFound
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from cell_bringup.errors import ConfigError, ExecutableNotFoundError, PackageNotFoundError

PACKAGE_URI = 'package://'


def _prefix(package: str) -> pathlib.Path:
    try:
        return pathlib.Path(get_package_prefix(package))
    except (AmentPackageNotFound, ValueError) as error:
        searched = os.environ.get('AMENT_PREFIX_PATH', '')
        raise PackageNotFoundError(
            f'package {package!r} not found in the ament index (AMENT_PREFIX_PATH={searched!r}); '
            'is the workspace built and install/setup.bash sourced?') from error


def package_executables(package: str) -> list[str]:
    """Names of the executables a package installs in ``lib/<package>``."""
    directory = _prefix(package) / 'lib' / package
    if not directory.is_dir():
        return []
    return sorted(
        entry.name for entry in directory.iterdir()
        if entry.is_file() and os.access(entry, os.X_OK))


def find_executable(package: str, executable: str) -> pathlib.Path:
    """The path of ``executable`` of ``package``, as ``ros2 run package executable`` runs it."""
    path = _prefix(package) / 'lib' / package / executable
    # A name, not a path: ros2 run looks only among the package's own executables.
    if '/' not in executable and path.is_file() and os.access(path, os.X_OK):
        return path
    available = ', '.join(package_executables(package)) or 'none'
    raise ExecutableNotFoundError(
        f'package {package!r} has no executable {executable!r} (it has: {available})')


def resolve_path(reference: str, base: pathlib.Path) -> pathlib.Path:
    """A file named in a config: ``package://<pkg>/<path>`` (in the package's share
    directory), an absolute path, or a path relative to ``base``."""
    if reference.startswith(PACKAGE_URI):
        package, _, relative = reference[len(PACKAGE_URI):].partition('/')
        if not package or not relative:
            raise ConfigError(f'{reference!r}: expected package://<package>/<path>')
        try:
            share = pathlib.Path(get_package_share_directory(package))
        except (AmentPackageNotFound, ValueError) as error:
            raise PackageNotFoundError(
                f'{reference!r}: package {package!r} not found in the ament index') from error
        return share / relative
    path = pathlib.Path(reference).expanduser()
    return path if path.is_absolute() else base / path
