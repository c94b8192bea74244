"""Shipped results: the robust ``bsrvh-ff`` gains (``robust_n2.toml``, ``robust_n3.toml``), the Pareto fronts they
were chosen from (``pareto_<law>_n<N>.json``, the ``to_dict()`` of :class:`analysis.studies.pareto.ParetoResult`)
and the start of the N = 3 search (``seed_n3.toml``; docs/robust.md says why).

Examples
--------
>>> from analysis.config.params import load_config
>>> load_config(robust_config_path(2)).bsrvh.feedforward
True
"""

from __future__ import annotations

import json
from importlib import resources

__all__ = ["pareto_front_data", "robust_config_path"]


def robust_config_path(N: int) -> str:
    """File path of the shipped robust configuration for ``N`` trailers (2 or 3), for ``load_config`` / ``--config``."""
    if N not in (2, 3):
        raise ValueError(f"N = {N!r}: robust gains are shipped for N = 2 and 3")
    return str(resources.files("analysis.data").joinpath(f"robust_n{N}.toml"))


def pareto_front_data(law: str, N: int) -> dict | None:
    """The shipped Pareto search of ``law`` (``"bsrvh"`` or ``"bsrvh-ff"``) for ``N`` trailers, or None."""
    f = resources.files("analysis.data").joinpath(f"pareto_{law}_n{N}.json")
    return json.loads(f.read_text(encoding="utf-8")) if f.is_file() else None
