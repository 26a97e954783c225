"""Middleware settings of the node: the Fast DDS profile in ``config/fastdds_profile.xml``.

Fast DDS reads its XML profiles when the first participant is created (``rclpy.init``), from the
file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` (Fast DDS 2, ROS 2 Jazzy) or
``FASTDDS_DEFAULT_PROFILES_FILE`` (Fast DDS 3), else from ``DEFAULT_FASTRTPS_PROFILES.xml`` in the
working directory (unless ``SKIP_DEFAULT_XML_FILE=1``). :func:`use_fastdds_profile` points both
variables at the node's profile unless the user has chosen a profile in one of these ways (a
variable set to an empty string counts as not set, as for Fast DDS) or has set
``SKIP_DEFAULT_XML_FILE=1`` (asked for no default profile file); other middlewares ignore them.
Imports no ROS.
"""

from __future__ import annotations

import os
from pathlib import Path

from parachute_sim.physics.parameters import config_dir

PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
WORKING_DIRECTORY_PROFILE = "DEFAULT_FASTRTPS_PROFILES.xml"


def use_fastdds_profile(environ=None, cwd: str | None = None) -> str | None:
    """Set the profile variables in ``environ`` (default ``os.environ``) to the node's profile
    and return its path; change nothing and return None when the user's own profile applies."""
    environ = os.environ if environ is None else environ
    if any(environ.get(name) for name in PROFILE_VARIABLES) or environ.get(
            "SKIP_DEFAULT_XML_FILE") == "1":
        return None
    try:
        if (Path(cwd or os.getcwd()) / WORKING_DIRECTORY_PROFILE).exists():
            return None
        path = config_dir() / "fastdds_profile.xml"
    except OSError:                               # no working directory, no config: the node
        return None                               # reports the missing config itself
    if not path.is_file():                        # a user's config directory without one
        return None
    path = str(path)
    for name in PROFILE_VARIABLES:
        environ[name] = path
    return path
