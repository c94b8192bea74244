"""The one gain-name map of BS-RVH: names, the gain vector of a configuration, and overrides.

Gain order (every gain row, parameter vector and grid in the package):
``K_ct`` (1/s), ``K_soft`` (m/s), ``K_head`` (1/s), ``K_psi1`` .. ``K_psiN`` (1/s); the names are
those of the symbols in :func:`derivations.bsrvh.bsrvh_law`.

Examples
--------
>>> gain_names(3)
['K_ct', 'K_soft', 'K_head', 'K_psi1', 'K_psi2', 'K_psi3']
>>> from analysis.config.params import load_config
>>> cfg = load_config()
>>> gain_vector(cfg).tolist()
[1.0, 0.5, 1.0, 2.0, 1.0]
>>> gain_overrides(cfg, {"K_psi2": 3.0})
{'bsrvh': {'K_psi': [2.0, 3.0]}}
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from analysis.config.params import Config
from analysis.errors import ConfigError

__all__ = ["gain_names", "gain_overrides", "gain_vector", "gains_to_overrides"]


def gain_names(N: int) -> list[str]:
    """Names of the BS-RVH gains for ``N`` trailers, in gain-vector order."""
    return ["K_ct", "K_soft", "K_head", *[f"K_psi{i}" for i in range(1, N + 1)]]


def gain_vector(cfg: Config) -> np.ndarray:
    """The configuration's gains in :func:`gain_names` order (1/s, m/s)."""
    g = cfg.bsrvh
    return np.array([g.K_ct, g.K_soft, g.K_head, *g.K_psi], dtype=np.float64)


def gains_to_overrides(row: Sequence[float]) -> dict:
    """``Config.with_overrides`` argument for one full gain row in :func:`gain_names` order."""
    r = [float(x) for x in row]
    return {"bsrvh": {"K_ct": r[0], "K_soft": r[1], "K_head": r[2], "K_psi": r[3:]}}


def gain_overrides(cfg: Config, gains: Mapping[str, float]) -> dict:
    """``Config.with_overrides`` argument for gains given by name (the others keep ``cfg``'s values).

    Raises
    ------
    ConfigError
        For a name that is not one of :func:`gain_names` ``(cfg.N)``.
    """
    names = gain_names(cfg.N)
    out: dict = {}
    kpsi = list(cfg.bsrvh.K_psi)
    for k, v in gains.items():
        if k not in names:
            raise ConfigError(f"gain {k!r}: unknown; choose one of {', '.join(names)}")
        if k.startswith("K_psi"):
            kpsi[int(k[5:]) - 1] = float(v)
        else:
            out[k] = float(v)
    if kpsi != list(cfg.bsrvh.K_psi):
        out["K_psi"] = kpsi
    return {"bsrvh": out}
