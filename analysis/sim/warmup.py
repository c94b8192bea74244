"""Fill the compiled-code and derivation caches once, ahead of the first real command (``bsrvh warmup``, #20).

numba compiles the simulator's loops on their first call after an install or a code change (10-20 s), and sympy
derives the closed loop on the first call per process unless its disk memo holds it. :func:`warmup` triggers every
one of these on a short run of the built-in straight path, stage by stage, and reports what each cost. A second
call costs the cache loads only. Worker processes (the report's N = 3 worker, Dask workers of ``tune`` and
``benchmark``) then load the code instead of compiling it.

Examples
--------
>>> from analysis.config.params import load_config
>>> res = warmup(load_config(), stages=("simulator: bsrvh",))
>>> [s["stage"] for s in res.stages]
['simulator: bsrvh']
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from analysis.config.params import Config
from analysis.errors import ConfigError

__all__ = ["STAGES", "WarmupResult", "warmup"]


def _simulate(controller: str) -> Callable[[Config], None]:
    def run(cfg: Config) -> None:
        from analysis.sim.simulate import simulate

        simulate(cfg.with_overrides({"run": {"t_max_s": 1.0}}), "straight", controller=controller)

    return run


def _batch(cfg: Config) -> None:
    from analysis.sim.simulate import simulate_batch

    simulate_batch(cfg.with_overrides({"run": {"t_max_s": 1.0}}), "straight")


def _model(cfg: Config) -> None:
    from analysis.model.closed_loop import ClosedLoop

    m = ClosedLoop(cfg)
    m.jacobian(np.zeros(m.n_states), 0.0)


#: Stage name -> what it runs (each on ``cfg``).
STAGES: dict[str, Callable[[Config], None]] = {
    "simulator: bsrvh": _simulate("bsrvh"),
    "simulator: curv": _simulate("curv"),
    "simulator: dse": _simulate("dse"),
    "simulator: lqr": _simulate("lqr"),
    "batch kernel": _batch,
    "closed-loop model (sympy -> CasADi)": _model,
}


@dataclass(frozen=True)
class WarmupResult:
    """Wall time per stage (s) and whether numba's disk cache held the simulator before the call."""

    trailers: int
    cache_was_warm: bool
    stages: list = field(default_factory=list)

    @property
    def total_s(self) -> float:
        return float(sum(s["wall_s"] for s in self.stages))

    def to_dict(self) -> dict:
        return dict(trailers=self.trailers, cache_was_warm=self.cache_was_warm, total_s=round(self.total_s, 3),
                    stages=self.stages)

    def to_text(self) -> str:
        head = (f"warmup, N = {self.trailers}: {self.total_s:.1f} s "
                f"({'caches were warm' if self.cache_was_warm else 'compiled: the caches were empty'})")
        return "\n".join([head, *(f"  {s['stage']:<38} {s['wall_s']:7.2f} s" for s in self.stages)])

    def plot(self):
        """Horizontal bars of the stage times."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 0.45 * len(self.stages) + 1.2), layout="constrained")
        ax.barh([s["stage"] for s in self.stages][::-1], [s["wall_s"] for s in self.stages][::-1], color="#0072B2")
        ax.set_xlabel("wall time [s]")
        ax.set_title(f"bsrvh warmup, N = {self.trailers} ({'warm' if self.cache_was_warm else 'cold'} caches)")
        return fig


def warmup(cfg: Config, stages: tuple[str, ...] | None = None,
           progress: Callable[[str], None] | None = None) -> WarmupResult:
    """Run the warm-up ``stages`` (default all of :data:`STAGES`) on ``cfg``; see the module docstring."""
    from analysis import simulator_compiled

    names = tuple(STAGES) if stages is None else tuple(stages)
    unknown = [s for s in names if s not in STAGES]
    if unknown:
        raise ConfigError(f"warmup stage {unknown[0]!r}: choose from {', '.join(STAGES)}")
    warm = simulator_compiled()
    rows = []
    for name in names:
        if progress is not None:
            progress(name)
        t = time.perf_counter()
        STAGES[name](cfg)
        rows.append(dict(stage=name, wall_s=round(time.perf_counter() - t, 3)))
    return WarmupResult(trailers=cfg.N, cache_was_warm=warm, stages=rows)
