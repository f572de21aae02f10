"""The package's Fast DDS profile: a reliable writer's heartbeat every 0.1 s, not every 3 s.

A reliable reader hands samples over in order: after one is lost on the way (a stalled
reader's shared-memory port holds 512 messages; a recorder of ten 500 Hz topics fills it in
0.1 s) it holds every later sample back until the writer sends the lost one again, which it
does only when the reader asks, in answer to the writer's periodic heartbeat. Fast DDS's
default period is 3 s; a writer that ends before then (a controller at the end of a run)
takes all of it with it. Measured here (a reader stopped for 1.5 s in a 500 Hz stream of
1500 samples): default 512 received and the writer's ``wait_for_all_acked`` timed out after
2 s; with this profile 1500 received, acknowledged 16 ms after the last.

:func:`use_package_profiles` points ``FASTRTPS_DEFAULT_PROFILES_FILE`` at
:data:`PROFILES_FILE` before a process makes its first node (Fast DDS reads it then, once),
unless the user chose a profile file of their own (that variable set, or Fast DDS's
``DEFAULT_FASTRTPS_PROFILES.xml`` in the working directory) or another RMW. Children inherit
it. No rclpy here.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import MutableMapping

#: The profile file shipped with the package (package data).
PROFILES_FILE = Path(__file__).with_name("fastdds_profiles.xml")
#: The variable Fast DDS 2.x (ROS 2 Jazzy) reads its profile file from.
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: The file Fast DDS loads from the working directory when that variable is unset.
WORKING_DIRECTORY_PROFILES = "DEFAULT_FASTRTPS_PROFILES.xml"
#: The RMW implementations that read it (unset: Jazzy's default, Fast DDS).
FASTDDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")


def use_package_profiles(environ: MutableMapping[str, str] | None = None) -> bool:
    """Set ``environ`` (default: this process's) to load :data:`PROFILES_FILE`; True if it
    now does, False when the user's own profile or another RMW is left in place."""
    env = os.environ if environ is None else environ
    if env.get(PROFILES_VARIABLE) == str(PROFILES_FILE):
        return True
    if (env.get(PROFILES_VARIABLE) or env.get("RMW_IMPLEMENTATION", "") not in FASTDDS_RMWS
            or Path(WORKING_DIRECTORY_PROFILES).exists()):
        return False
    env[PROFILES_VARIABLE] = str(PROFILES_FILE)
    return True
