"""The paper's published numbers (Tables 2 and 3, Section 4.2), the single source for every comparison.

Examples
--------
>>> TABLE2[("bsrvh", "circular")]["rmse_y_m"]
0.021
>>> TABLE3["figure-eight"]["psi_max_deg"]
[9.46, 7.42, 6.39]
"""

from __future__ import annotations

__all__ = ["FIG7", "TABLE2", "TABLE3", "paper_row"]


def _row(rmse, psi, jk, comp, status):
    return dict(rmse_y_m=rmse, psi_max_deg=psi, jackknife=jk, completion_pct=comp, status=status)


#: Table 2 (N = 2), keyed by (controller, path). The straight path was not tabulated.
TABLE2: dict[tuple[str, str], dict] = {
    ("dse", "s-curve"): _row(1.894, [30.08, 89.98], True, 85.37, "failed"),
    ("curv", "s-curve"): _row(0.226, [10.81, 10.06], False, 99.50, "completed"),
    ("bsrvh", "s-curve"): _row(0.015, [9.63, 8.82], False, 99.50, "completed"),
    ("dse", "circular"): _row(2.853, [27.85, 89.97], True, 99.20, "failed"),
    ("curv", "circular"): _row(0.298, [10.38, 9.73], False, 99.50, "completed"),
    ("bsrvh", "circular"): _row(0.021, [11.53, 9.16], False, 99.50, "completed"),
    ("dse", "figure-eight"): _row(1.454, [29.76, 89.95], True, 10.08, "failed"),
    ("curv", "figure-eight"): _row(0.191, [8.49, 7.19], False, 99.50, "completed"),
    ("bsrvh", "figure-eight"): _row(0.013, [7.24, 5.58], False, 99.50, "completed"),
}

#: Table 3 (BS-RVH, N = 3). "<0.001" entries are stored as the bound 0.001.
TABLE3: dict[str, dict] = {
    "straight": _row(0.001, [0.001, 0.001, 0.001], False, 99.50, "completed"),
    "s-curve": _row(0.085, [10.76, 9.64, 9.11], False, 99.50, "completed"),
    "circular": _row(0.112, [14.36, 11.67, 10.18], False, 99.50, "completed"),
    "figure-eight": _row(0.073, [9.46, 7.42, 6.39], False, 99.50, "completed"),
}

#: Section 4.2 / Fig. 7 (BS-RVH, N = 2, figure-eight): trailer velocity ranges (m/s) and peak |a| (m/s^2).
FIG7 = dict(v1_range_m_s=(-0.400, -0.3968), v2_range_m_s=(-0.400, -0.3953), accel_peak_m_s2=1.5e-3)


def paper_row(controller: str, path: str, trailers: int) -> dict | None:
    """The paper's values for a run, or ``None`` where the paper has none."""
    if trailers == 2:
        return TABLE2.get((controller, path))
    if trailers == 3 and controller == "bsrvh":
        return TABLE3.get(path)
    return None
