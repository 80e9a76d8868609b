# SPDX-License-Identifier: Apache-2.0
"""The ``rosbags`` type store of ROS 2 Jazzy plus this project's own messages.

``ffm_dynamics_msgs`` is registered from the ``.msg`` files its installed package ships
(found through the ament index), so the definitions written into bags are the package's own,
never a copy.
"""

from functools import lru_cache
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

__all__ = ['MSG_PACKAGES', 'typestore']

#: Packages of this project whose ``msg/*.msg`` files are registered.
MSG_PACKAGES = ('ffm_dynamics_msgs',)


def _package_types(package: str) -> dict:
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError as exc:
        raise RuntimeError(f'package {package} is not installed (source env.sh)') from exc
    types = {}
    for path in sorted((share / 'msg').glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'{package}/msg/{path.stem}'))
    return types


@lru_cache(maxsize=1)
def typestore():
    """The Jazzy type store with :data:`MSG_PACKAGES` registered (built once, then shared)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for package in MSG_PACKAGES:
        store.register(_package_types(package))
    return store
