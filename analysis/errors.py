"""The one exception type for invalid user input.

Every bad value (a configuration field, a path file, a CLI argument) raises :class:`ConfigError`
with a one-line message naming the field and its allowed range; the CLI prints that line and
exits with code 2.

Examples
--------
>>> raise ConfigError("run.dt_s = -1.0: must be a finite number in (0, 1] s")
Traceback (most recent call last):
...
analysis.errors.ConfigError: run.dt_s = -1.0: must be a finite number in (0, 1] s
"""

from __future__ import annotations

__all__ = ["ConfigError"]


class ConfigError(ValueError):
    """Invalid user input: the message is one line naming the field and its allowed range."""
