"""The one exception family for errors a user can cause and fix.

Anything raised as :class:`JacctlError` reaches the terminal as one line and a
non-zero exit code (see :mod:`jacctl.cli`); every other exception is a bug and
keeps its traceback.
"""


class JacctlError(Exception):
    """A user-fixable problem: unknown plugin, bad value, missing extra, no device."""


class ConfigError(JacctlError):
    """A configuration value or file that cannot be used."""


class PluginError(JacctlError):
    """A plugin that is unknown or cannot be loaded."""
