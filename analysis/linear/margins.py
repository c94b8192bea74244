"""Classical margins with the loop broken at the steering input, and their nonlinear cross-checks.

The loop transfer is ``L(s) = -K (sI - A_ol)^-1 B`` (:meth:`Linearization.loop`), closed by
negative unit feedback. The open-loop plant is *unstable* in reverse (two jackknife poles at
``+|v0|/L_i``-like rates), so the Nyquist criterion needs encirclements and the loop can be
*conditionally* stable: a gain margin below 1 is a **lower** gain margin (the loop goes unstable
when its gain is reduced by that factor). We therefore report

- python-control's ``stability_margins(..., returnall=True)``: every gain margin at a phase
  crossover and every phase margin at a gain crossover; ``gain_margin`` is python-control's
  headline value (the one closest to 1), ``delay_margin_s = min over crossovers of
  (phase margin mod 360 deg) / w_c``;
- the exact gain interval ``(k_lo, k_hi)`` in which ``A_ol + k B K`` is Hurwitz (eigenvalues,
  bisection), and the exact number of whole Euler steps of pure delay that the *discrete* loop at
  ``dt`` tolerates (spectral radius of the delay-augmented map);
- :func:`analysis.linear.crosscheck.crosscheck`: the same two quantities from the nonlinear simulation (compiled kinematics
  and BS-RVH law of the simulator, with Eq. (28)), with the steering command scaled by ``k``
  about its equilibrium value, or delayed by ``n`` steps, bisected on the sign of the fitted
  growth rate of ``|e_y|``.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.linear.linearize import linearize
>>> m = margins(linearize(load_config()))
>>> round(m.gain_margin, 3), round(m.phase_margin_deg, 1), round(m.delay_margin_s, 3)
(0.922, 48.1, 0.469)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.linear.linearize import Linearization

__all__ = ["Margins", "delay_margin", "exact_delay_steps", "exact_gain_interval", "margins"]


@dataclass(frozen=True)
class Margins:
    """Margins of the loop broken at the steering input (angles in deg, frequencies in rad/s, time in s)."""

    gain_margin: float | None
    gain_margins: list
    phase_crossovers_rad_s: list
    phase_margin_deg: float | None
    phase_margins_deg: list
    gain_crossovers_rad_s: list
    delay_margin_s: float | None
    stability_margin: float | None
    gain_interval: tuple
    gain_interval_dt: tuple
    delay_steps_dt: int | None
    dt: float
    nominal_stable: bool

    def to_dict(self) -> dict:
        return dict(nominal_stable=self.nominal_stable, gain_margin=self.gain_margin, gain_margins=self.gain_margins,
                    phase_crossovers_rad_s=self.phase_crossovers_rad_s, phase_margin_deg=self.phase_margin_deg,
                    phase_margins_deg=self.phase_margins_deg, gain_crossovers_rad_s=self.gain_crossovers_rad_s,
                    delay_margin_s=self.delay_margin_s, stability_margin=self.stability_margin,
                    gain_interval=[_finite(x) for x in self.gain_interval],
                    gain_interval_dt=[_finite(x) for x in self.gain_interval_dt],
                    delay_steps_dt=self.delay_steps_dt, delay_margin_dt_s=(None if self.delay_steps_dt is None
                                                                           else self.delay_steps_dt * self.dt))


    def to_text(self) -> list[str]:
        """Human lines: nothing but the verdict for an unstable loop; else the loop-gain interval that stays
        Hurwitz (in dB; an end beyond the scan of 1e-3..1e3 says so), the phase margin at each gain crossover
        ("inf" without one), the delay margin and the destabilising Euler delay.

        Examples
        --------
        >>> from analysis.config.params import load_config
        >>> from analysis.linear.linearize import linearize
        >>> print(margins(linearize(load_config())).to_text()[0])  # doctest: +ELLIPSIS
        steering loop-gain interval (0.922 (-0.70 dB), > 1000 (the scan's end)): a lower gain margin,
        as the reversing chain is open-loop unstable
        """
        if not self.nominal_stable:
            return ["undefined: the closed loop is not Hurwitz (no gain, phase or delay margin)"]
        lo, hi = self.gain_interval
        lo_t = "< 0.001 (the scan's end)" if lo is None else f"{lo:.3g} ({gain_db(lo):+.2f} dB)"
        hi_t = "> 1000 (the scan's end)" if hi is None else f"{hi:.3g} ({gain_db(hi):+.2f} dB)"
        lines = [f"steering loop-gain interval ({lo_t}, {hi_t})"
                 + ("" if lo is None else ": a lower gain margin, as the reversing chain is open-loop unstable")]
        pm = [f"{p:.1f} deg at {w:.3g} rad/s" for p, w in zip(self.phase_margins_deg, self.gain_crossovers_rad_s)
              if p is not None and w is not None]
        lines.append("phase margin " + ("; ".join(pm) if pm else "inf (no gain crossover)"))
        dm = "inf" if self.delay_margin_s is None else f"{self.delay_margin_s:.3g} s"
        dt = ("beyond the scan" if self.delay_steps_dt is None
              else f"{self.delay_steps_dt} Euler steps ({self.delay_steps_dt * self.dt:.3g} s)")
        lines.append(f"delay margin {dm}; the Euler loop is destabilised by a delay of {dt}")
        return lines


def gain_db(k: float) -> float:
    """A loop-gain factor in decibels, ``20 log10 k``.

    Examples
    --------
    >>> round(gain_db(0.5), 2)
    -6.02
    """
    return 20.0 * math.log10(k)


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _hurwitz(M: np.ndarray) -> bool:
    return bool(np.max(np.linalg.eigvals(M).real) < 0)


def exact_gain_interval(lin: Linearization, k_min: float = 1e-3, k_max: float = 1e3, dt: bool = False) -> tuple:
    """Largest interval ``(k_lo, k_hi)`` around 1 with ``A_ol + k B K`` Hurwitz (``None`` = beyond the scan).

    With ``dt=True`` the test is the Euler map ``I + dt (A_ol + k B K)`` (spectral radius < 1), which
    is what the simulator runs. Returns ``(nan, nan)`` if the nominal loop (``k = 1``) is unstable.
    """
    eye = np.eye(lin.A.shape[0])
    if dt:
        stab = lambda k: np.max(np.abs(np.linalg.eigvals(eye + lin.dt * (lin.A_ol + k * lin.B @ lin.K)))) < 1.0  # noqa: E731
    else:
        stab = lambda k: _hurwitz(lin.A_ol + k * lin.B @ lin.K)  # noqa: E731
    if not stab(1.0):
        return (float("nan"), float("nan"))
    out = []
    for lim in (k_min, k_max):
        ks = np.geomspace(1.0, lim, 200)
        bad = next((k for k in ks if not stab(k)), None)
        if bad is None:
            out.append(None)
            continue
        good = ks[list(ks).index(bad) - 1]
        lo, hi = (good, bad)
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if stab(mid) else (lo, mid)
        out.append(float(math.sqrt(lo * hi)))
    return tuple(out)


def exact_delay_steps(lin: Linearization, n_max: int = 400) -> int | None:
    """Smallest whole number of Euler steps of input delay that destabilises the discrete loop (``None``: > n_max).

    The map is ``x+ = (I + dt A_ol) x + dt B u_{k-n}``, ``u_k = K x_k``, augmented with the ``n``
    stored commands; unstable iff its spectral radius is >= 1.
    """
    n_x = lin.A.shape[0]
    Phi = np.eye(n_x) + lin.dt * lin.A_ol
    G = lin.dt * lin.B

    def rho(n):
        if n == 0:
            return np.max(np.abs(np.linalg.eigvals(Phi + G @ lin.K)))
        M = np.zeros((n_x + n, n_x + n))
        M[:n_x, :n_x] = Phi
        M[:n_x, n_x + n - 1:n_x + n] = G  # oldest command drives the plant
        M[n_x, :n_x] = lin.K  # newest command
        for i in range(1, n):
            M[n_x + i, n_x + i - 1] = 1.0
        return np.max(np.abs(np.linalg.eigvals(M)))

    if rho(0) >= 1.0:
        return 0
    lo, hi = 0, 1
    while rho(hi) < 1.0:
        lo, hi = hi, hi * 2
        if hi > n_max:
            return None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if rho(mid) < 1.0 else (lo, mid)
    return hi


def delay_margin(lin: Linearization) -> float | None:
    """The delay margin (s) alone: what :func:`margins` reports as ``delay_margin_s``, without the gain
    intervals and the second margin call (the robustness bisections and the Pareto scan need only this).

    ``min(radians(pm mod 360) / w)`` over the gain crossovers ``w > 0`` of ``control.stability_margins``;
    ``None`` without a crossover.
    """
    import control

    _gm, pm, _sm, _wpc, wgc, _wms = (np.atleast_1d(np.asarray(a, dtype=float)) for a in
                                     control.stability_margins(lin.loop(), returnall=True))
    return _delay_from(pm, wgc)


def _delay_from(pm: np.ndarray, wgc: np.ndarray) -> float | None:
    delays = [math.radians(p % 360.0) / w for p, w in zip(pm, wgc) if w > 0]
    return float(min(delays)) if delays else None


def margins(lin: Linearization) -> Margins:
    """Gain, phase and delay margins of ``lin``'s loop via ``control.stability_margins``.

    If the nominal loop is not Hurwitz (``nominal_stable`` False) the margins are reported as
    python-control computes them but mean nothing; the exact interval is ``(nan, nan)``.
    """
    import control

    L = lin.loop()
    gm, pm, sm, wpc, wgc, _wms = (np.atleast_1d(np.asarray(a, dtype=float)) for a in
                                  control.stability_margins(L, returnall=True))
    gm_head, pm_head, sm_head = (float(np.asarray(a).ravel()[0]) if np.size(a) else float("nan")
                                 for a in control.stability_margins(L)[:3])
    return Margins(gain_margin=_finite(gm_head), gain_margins=[_finite(g) for g in gm],
                   phase_crossovers_rad_s=wpc.tolist(), phase_margin_deg=_finite(pm_head),
                   phase_margins_deg=pm.tolist(), gain_crossovers_rad_s=wgc.tolist(),
                   delay_margin_s=_delay_from(pm, wgc),
                   stability_margin=_finite(float(np.min(sm)) if sm.size else sm_head),
                   gain_interval=exact_gain_interval(lin), gain_interval_dt=exact_gain_interval(lin, dt=True),
                   delay_steps_dt=exact_delay_steps(lin), dt=lin.dt, nominal_stable=lin.hurwitz)
