"""Simulator benchmarks (not tests): cost per step, batched throughput, CLI wall times, peak memory.

Run ``.venv/bin/python benchmarks/bench.py [--json] [--quick] [--sim]``. Targets on the 2-core machine
(issue #5): single run <= 1 us/step; batch >= 1e7 initial-state-steps/s; ``bsrvh reproduce``
<= 5 s wall including start-up.

``--symbolic [--max-n 8] [--repeat 3]``: the cold symbolic N-scaling table (issue #20): for each N a fresh
process with empty sympy caches derives the chain, the law and the saturated closed loop
(:func:`derivations.closed_loop.closed_loop`), and reports wall and CPU time per stage. Runs are interleaved
(N = 1..max, then again) and the medians reported; N >= 7 runs once (minutes each).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from analysis.config.params import load_config  # noqa: E402
from analysis.config.paths import builtin_path  # noqa: E402
from analysis.sim.simulate import default_initial_state, make_setup, simulate, simulate_batch  # noqa: E402


def _best_of(fn, repeat: int) -> tuple[float, float]:
    """Best and median wall time (s) of ``repeat`` calls: the best is the figure, the median shows noise."""
    walls = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t)
    return min(walls), float(np.median(walls))


def single_run_ns_per_step(repeat: int = 10, controller: str = "bsrvh", interpolate: bool = False) -> dict:
    cfg = load_config().with_overrides({"run": {"interpolate_reference": interpolate}})
    path = builtin_path("figure-eight", cfg.run.path_ds_m)
    res = simulate(cfg, path, controller)  # warm-up (JIT or cache load)
    steps = res.metrics.steps
    wall, median = _best_of(lambda: simulate(cfg, path, controller), repeat)
    label = f"single run ({controller.upper()}, N=2, figure-eight{', interpolated ref.' if interpolate else ''})"
    return dict(name=label, steps=steps, wall_s=wall, ns_per_step=wall / steps * 1e9,
                ns_per_step_median=median / steps * 1e9)


def batch_throughput(n_states: int = 10_000, t_sim: float = 100.0, repeat: int = 4) -> dict:
    cfg = load_config().with_overrides({"run": {"t_max_s": t_sim}})
    path = builtin_path("straight", cfg.run.path_ds_m)
    setup = make_setup(cfg, path)
    rng = np.random.default_rng(0)
    states = np.repeat(default_initial_state(setup)[None, :], n_states, axis=0)
    # +-1 mm lateral shifts: inside the (millimetre-sized) basin, so every run lasts the full 100 s
    states[:, 1] += rng.uniform(-0.001, 0.001, n_states)
    simulate_batch(cfg, path, states[:4])  # warm-up
    out = {}

    def run():
        out["b"] = simulate_batch(cfg, path, states)

    wall, median = _best_of(run, repeat)
    total = int(out["b"].steps.sum())
    return dict(name=f"batch ({n_states} states, straight, {t_sim:g} s)", state_steps=total, wall_s=wall,
                state_steps_per_s=total / wall, state_steps_per_s_median=total / median,
                threads=numba.get_num_threads())


def _run_child(argv: list[str], env: dict) -> tuple[float, int, float, str]:
    """Run one child process: (wall s, exit code, its own peak RSS MiB, last stderr line)."""
    t = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)  # this child's rusage alone (RUSAGE_CHILDREN would be cumulative)
    wall = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)
    return wall, proc.returncode, usage.ru_maxrss / 1024.0, (err.strip().splitlines() or [""])[-1]


def cli_wall(args: list[str], repeat: int = 3, cold: bool = False) -> dict:
    """Best wall time of ``bsrvh ARGS``; ``cold``: every run with empty numba and sympy caches (a fresh machine)."""
    exe = shutil.which("bsrvh") or os.path.join(os.path.dirname(sys.executable), "bsrvh")
    name = "bsrvh " + " ".join(args) + (" (empty caches)" if cold else "")
    if not os.path.exists(exe):
        return dict(name=name, wall_s=None, note="bsrvh not installed")
    walls, rss = [], 0.0
    for _ in range(repeat):
        env = dict(os.environ)
        with tempfile.TemporaryDirectory(prefix="bsrvh_bench_cache_") as tmp:
            if cold:
                env.pop("NUMBA_CACHE_DIR", None)
                env["XDG_CACHE_HOME"] = tmp
            wall, code, peak, last = _run_child([exe, *args], env)
        walls.append(wall)
        rss = max(rss, peak)
        if code != 0:
            return dict(name=name, wall_s=None, note=f"exit {code}: {last}")
    return dict(name=name, wall_s=min(walls), peak_rss_mib=rss)


_SYMBOLIC_CHILD = """
import json, os, sys, time
os.environ["BSRVH_SYMPY_CACHE"] = "0"
N = int(sys.argv[1])
out = {}
w, c = time.perf_counter(), time.process_time()
import sympy  # noqa: F401  (start-up counted apart)
out["import"] = (time.perf_counter() - w, time.process_time() - c)
from derivations.kinematics import derive_chain
from derivations.bsrvh import bsrvh_law
from derivations.closed_loop import closed_loop
for name, fn in (("chain", derive_chain), ("law", bsrvh_law), ("closed_loop", closed_loop)):
    w, c = time.perf_counter(), time.process_time()
    fn(N)
    out[name] = (time.perf_counter() - w, time.process_time() - c)
print(json.dumps(out))
"""


def symbolic_scaling(max_n: int = 8, repeat: int = 3, timeout_s: float = 900.0) -> list[dict]:
    """Cold derivation time per N (module docstring): rows with per-stage and total wall/CPU medians, s."""
    runs: dict = {n: [] for n in range(1, max_n + 1)}
    for r in range(repeat):
        for n in runs:
            if n >= 7 and r > 0:
                continue
            with tempfile.TemporaryDirectory(prefix="bsrvh_bench_sym_") as tmp:
                env = dict(os.environ, XDG_CACHE_HOME=tmp, BSRVH_SYMPY_CACHE="0")
                try:
                    p = subprocess.run([sys.executable, "-c", _SYMBOLIC_CHILD, str(n)], capture_output=True, text=True,
                                       env=env, timeout=timeout_s, cwd=os.path.dirname(os.path.dirname(
                                           os.path.abspath(__file__))))
                except subprocess.TimeoutExpired:
                    runs[n].append(None)
                    continue
            runs[n].append(json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0 else None)
    rows = []
    for n, rs in runs.items():
        ok = [r for r in rs if r is not None]
        if not ok:
            rows.append(dict(name=f"cold symbolic closed loop, N = {n}", wall_s=None, note=f"timeout {timeout_s:g} s"))
            continue
        med = {k: [float(np.median([r[k][i] for r in ok])) for i in (0, 1)] for k in ok[0]}
        total = [sum(med[k][i] for k in ("chain", "law", "closed_loop")) for i in (0, 1)]
        rows.append(dict(name=f"cold symbolic closed loop, N = {n}", wall_s=total[0], cpu_s=total[1], runs=len(ok),
                         stages={k: dict(wall_s=v[0], cpu_s=v[1]) for k, v in med.items()}))
    return rows


def _figure(row: dict) -> str:
    if "stages" in row:
        st = row["stages"]
        return (f"{row['wall_s']:.1f} s ({row['cpu_s']:.1f} CPU; chain {st['chain']['cpu_s']:.1f}, law "
                f"{st['law']['cpu_s']:.1f}, loop {st['closed_loop']['cpu_s']:.1f}; n={row['runs']})")
    if "ns_per_step" in row:
        return f"{row['ns_per_step']:.0f} ns/step (median {row['ns_per_step_median']:.0f})"
    if "state_steps_per_s" in row:
        return (f"{row['state_steps_per_s']:.3g} steps/s (median {row['state_steps_per_s_median']:.3g}, "
                f"{row['threads']} threads)")
    if "wall_s" in row:
        if not row["wall_s"]:
            return row.get("note", "n/a")
        return f"{row['wall_s']:.2f} s, {row.get('peak_rss_mib', 0):.0f} MiB"
    if "peak_rss_mib" in row:
        return f"{row['peak_rss_mib']:.0f} MiB"
    return ""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="1,000 batch states instead of 10,000; no cold-cache run")
    ap.add_argument("--sim", action="store_true",
                    help="simulator rows only (no CLI children): for interleaved before/after comparisons")
    ap.add_argument("--symbolic", action="store_true", help="the cold symbolic N-scaling table only (issue #20)")
    ap.add_argument("--max-n", type=int, default=8, help="largest N of --symbolic (default 8)")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repeats of --symbolic for N <= 6 (default 3)")
    a = ap.parse_args()
    load = os.getloadavg()[0]
    if a.symbolic:
        targets = {4: "<= 10 s", 6: "<= 30 s", 8: "<= 120 s"}
        rows = [dict(r, target=targets.get(int(r["name"].rsplit(" ", 1)[1]), "-"))
                for r in symbolic_scaling(a.max_n, a.repeat)]
        return _print(rows, a.json, load)
    rows = [dict(single_run_ns_per_step(), target="<= 1000 ns"),
            dict(batch_throughput(1_000 if a.quick else 10_000), target=">= 1e7 steps/s")]
    if not a.sim:
        rows += [dict(cli_wall(["reproduce"]), target="<= 5 s"),
                 dict(cli_wall(["report", "--out", "/tmp/bsrvh_bench_report"], repeat=1), target="(< 120 s)")]
    rows += [dict(single_run_ns_per_step(interpolate=True), target="-"),
             dict(single_run_ns_per_step(controller="curv"), target="-")]
    if not (a.quick or a.sim):
        rows.append(dict(cli_wall(["reproduce"], repeat=1, cold=True), target="(first run ever)"))
    rows.append(dict(name="peak memory of this process", target="-",
                     peak_rss_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0))
    return _print(rows, a.json, load)


def _print(rows: list[dict], as_json: bool, load: float) -> int:
    machine = dict(name="machine", cpus=os.cpu_count(), load_avg_1min_at_start=load,
                   load_avg_1min_at_end=os.getloadavg()[0])
    if as_json:
        print(json.dumps([*rows, machine], indent=2))
        return 0
    print(f"{'benchmark':<62}{'figure':>46}{'target':>18}")
    for row in rows:
        print(f"{row['name']:<62}{_figure(row):>46}{row['target']:>18}")
    print(f"{machine['cpus']} CPUs, 1-min load average {load:.2f} at start, {machine['load_avg_1min_at_end']:.2f} at "
          "end (simulator figures are the best of repeats, the medians show the noise; symbolic rows are medians)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
