"""Seeded, curvature-continuous random reference paths for the benchmark (#19): the suite ``random100``.

Each path is a lead-in line and then ``turns`` turns, each a clothoid in, an arc and a clothoid out, separated by
lines. The curvature is continuous (every curvature change is a clothoid). The lengths, radii and turn angles are
drawn from :data:`RANGES` by ``numpy.random.default_rng([seed, index, attempt])``. A draw is kept only if it passes
the feasibility checker (:func:`analysis.config.feasibility.check_path`: steering angle, steering rate and hitch
angles within the limits) for every configuration it is checked against, by default the embedded N = 2 and N = 3
defaults at their speeds; otherwise the next attempt is drawn. The manifest records the generator version, the
ranges, and per path the seed, attempt and segments, so that anyone can regenerate the suite bit for bit.

Examples
--------
>>> suite = random_suite(3, seed=7)
>>> [p.name for p in suite.paths]
['random-007-000', 'random-007-001', 'random-007-002']
>>> suite.manifest["generator_version"], len(suite.manifest["paths"])
(1, 3)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.config.paths import ReferencePath, Segment, from_profile
from analysis.errors import ConfigError

__all__ = ["GENERATOR_VERSION", "RANGES", "PathSuite", "random_path", "random_suite"]

#: Bumped whenever a change would draw different paths from the same seed.
GENERATOR_VERSION = 1
#: Ranges of the draws (uniform): metres, degrees, and the number of turns.
RANGES = {"lead_in_m": (8.0, 15.0), "line_m": (4.0, 20.0), "radius_m": (14.0, 60.0), "turn_deg": (20.0, 120.0),
          "clothoid_m": (3.0, 8.0), "turns": (3, 6), "lead_out_m": (6.0, 12.0)}
#: Attempts per path before the generator gives up.
MAX_ATTEMPTS = 200


@dataclass
class PathSuite:
    """Reference paths with the manifest that regenerates them."""

    name: str
    paths: list
    manifest: dict


def _segments(rng: np.random.Generator) -> list[Segment]:
    u = lambda key: float(rng.uniform(*RANGES[key]))  # noqa: E731
    segs = [Segment(u("lead_in_m"), 0.0, 0.0)]
    turns = int(rng.integers(RANGES["turns"][0], RANGES["turns"][1] + 1))
    for k in range(turns):
        radius, turn, clo = u("radius_m"), math.radians(u("turn_deg")), u("clothoid_m")
        kappa = float(rng.choice([-1.0, 1.0])) / radius
        arc = turn * radius - clo  # two half-weight clothoids turn as much as one clothoid length of arc
        if arc <= 1.0:
            clo = max(0.5 * turn * radius - 0.5, 0.5)
            arc = max(turn * radius - clo, 1.0)
        segs += [Segment(clo, 0.0, kappa), Segment(arc, kappa, kappa), Segment(clo, kappa, 0.0)]
        segs.append(Segment(u("line_m") if k < turns - 1 else u("lead_out_m"), 0.0, 0.0))
    return segs


def random_path(index: int, seed: int, ds: float, cfgs: list | None = None) -> tuple[ReferencePath, dict]:
    """Path ``index`` of the suite with ``seed``, sampled every ``ds`` m, and its manifest entry.

    Raises
    ------
    ConfigError
        If no feasible draw is found in :data:`MAX_ATTEMPTS` attempts.
    """
    from analysis.config.feasibility import check_path
    from analysis.config.params import load_config

    if cfgs is None:
        cfgs = [load_config(trailers=2), load_config(trailers=3)]
    name = f"random-{seed:03d}-{index:03d}"
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng([seed, index, attempt])
        segs = _segments(rng)
        path = from_profile(name, segs, ds)
        if all(not check_path(c, path).violations for c in cfgs):
            entry = dict(name=name, seed=seed, index=index, attempt=attempt, length_m=float(path.s[-1]),
                         segments=[[s.length, s.k0, s.k1] for s in segs])
            return path, entry
    raise ConfigError(f"path suite: no feasible draw for path {index} (seed {seed}) in {MAX_ATTEMPTS} attempts")


def random_suite(count: int = 100, seed: int = 0, ds: float = 0.01, cfgs: list | None = None) -> PathSuite:
    """``count`` seeded random paths (module docstring), feasible for every configuration of ``cfgs``."""
    if not 1 <= count <= 10_000:
        raise ConfigError(f"path suite count {count}: must be an integer in [1, 10000]")
    paths, entries = [], []
    for i in range(count):
        p, e = random_path(i, seed, ds, cfgs)
        paths.append(p)
        entries.append(e)
    manifest = dict(suite=f"random{count}", generator="analysis.config.path_suite", generator_version=GENERATOR_VERSION,
                    seed=seed, ds_m=ds, ranges={k: list(v) for k, v in RANGES.items()},
                    feasibility="analysis.config.feasibility.check_path against the embedded N = 2 and N = 3 "
                                "defaults" if cfgs is None else "the configurations given",
                    paths=entries)
    return PathSuite(f"random{count}", paths, manifest)
