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

__all__ = ["ConfigError", "check_int"]


class ConfigError(ValueError):
    """Invalid user input: the message is one line naming the field and its allowed range."""


def check_int(name: str, value, lo: int, hi: int, unit: str = "") -> int:
    """``value`` as an int if it is an integer in ``[lo, hi]``, else :class:`ConfigError` naming ``name``.

    Examples
    --------
    >>> check_int("n", 5, 1, 10, "runs")
    5
    >>> check_int("n", 0, 1, 10, "runs")
    Traceback (most recent call last):
    ...
    analysis.errors.ConfigError: n = 0: must be an integer in [1, 10] runs
    """
    import numbers

    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= value <= hi:
        raise ConfigError(f"{name} = {value!r}: must be an integer in [{lo}, {hi}] {unit}".rstrip())
    return int(value)
