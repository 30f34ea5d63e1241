"""The base of every error that a user can cause and fix (bad files, bad arguments).

Each module defines its own subclass; the CLI turns any of them into one line on stderr and exit
code 2, and the ROS node into a throttled warning.
"""


class EpigraphError(Exception):
    """A known, user-facing failure. The message is one line and names the file where there is one."""
