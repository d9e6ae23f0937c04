#!/usr/bin/env python3
"""Cost of each of the parallel wall's sequences along the two lines through the paper's points.

For 3-3 (LF LR RM first), 4-2 (corners first), 2-4 (middles first) and 4-4 (LF and RR step in
both rounds, as the free search found) this solves the sequence imposed
(planner.sequence_costs: contacts fixed, smooth NLP, retried from perturbed guesses) at every point
of the line S_tau = 1.8 (S_mu varies) and of the line S_mu = 1.1 (S_tau varies), and prints the
weighted cost terms (body step, rotation step, foot step, L1 force), the torque and friction use,
and the summed wall normal force (the squeeze). A cost-only winner is named only when it beats the
second by more than --tie; below that the sequences tie and the initial guess decides (the
paper's "feasible local minima"). With -o DIR it writes sequence-costs.csv and sequence-costs.png.
Nothing here is tuned: the weights are the scenario's.

Usage: python scripts/sequence_costs.py [SCENARIO] [--torque-model full|bound] [--max-jt M]
       [--tie 1e-4] [--line both|s_mu|s_tau] [-o DIR]
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from planner.problem import ProblemStructure, build_problem
from planner.sequence_costs import SequenceCost, sequence_cost
from silvia.scenario import load_scenario

SEQUENCES = {
    "3-3": [["LF", "LR", "RM"], ["LM", "RF", "RR"]],
    "4-2": [["LF", "LR", "RF", "RR"], ["LM", "RM"]],
    "2-4": [["LM", "RM"], ["LF", "LR", "RF", "RR"]],
    "4-4": [["LF", "LM", "RM", "RR"], ["LF", "LR", "RF", "RR"]],
}
S_MU_LINE = (1.1, 1.2, 1.3, 1.46, 1.6, 1.7, 1.8, 1.9, 2.1, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 7.0)
S_TAU_LINE = (0.6, 0.85, 1.0, 1.2, 1.4, 1.6, 1.8, 2.1, 2.4, 3.0, 3.6, 4.2, 4.8, 5.4, 6.0, 6.6, 7.2, 7.8, 8.4, 9.0)
PAPER = {"s_mu": 1.46, "s_tau": 0.85}  # the paper's 3-3 -> 4-2 (S_mu up) and 2-4 (S_tau down)
TERMS = ("body_step", "rotation_step", "foot_step", "force_l1")


def winner(row: dict[str, SequenceCost], tie: float) -> str:
    """The cheapest sequence, or 'tie A=B...' when the runner-up is within ``tie``."""
    ok = sorted((c.cost, name) for name, c in row.items() if c.feasible)
    if not ok:
        return "none feasible"
    close = [name for cost, name in ok if cost - ok[0][0] <= tie]
    return close[0] if len(close) == 1 else "tie " + "=".join(close)


def run_line(problem, scenario, key: str, values, fixed: dict, tie: float, out: list) -> None:
    other = "s_tau" if key == "s_mu" else "s_mu"
    print(f"\nline {other} = {fixed[other]:g}, {key} varies  (costs weighted; F: the L1 force term; |f| per round: "
          f"sum of F_n + |F_t| / m g; torque use: max |tau| / (tau_max/S_tau); wall F_n: the largest summed "
          f"wall normal force of a round / m g)")
    print(f"  {key:>6} " + " ".join(f"{n:>9}" for n in SEQUENCES) + "   cheapest")
    for v in values:
        settings = scenario.with_settings(**{key: v}, **fixed).planner
        row = {name: sequence_cost(problem, settings, seq) for name, seq in SEQUENCES.items()}
        cells = " ".join(f"{c.cost:9.5f}" if c.feasible else f"{'-':>9}" for c in row.values())
        print(f"  {v:6.2f} {cells}   {winner(row, tie)}")
        for name, c in row.items():
            if c.feasible:
                t = c.terms or {}
                print(f"         {name} body {t['body_step']:.5f} rot {t['rotation_step']:.5f} foot {t['foot_step']:.5f}"
                      f" F {t['force_l1']:.5f} | |f| per round " + "/".join(f"{v:.3f}" for v in c.force_rounds)
                      + " | torque use per round " + "/".join(f"{v:.2f}" for v in c.torque_rounds)
                      + f" | wall F_n {c.wall_normal:.3f} | last com " + ",".join(f"{v:.3f}" for v in c.com_last)
                      + f" | found {c.found}")
            out.append({"line": f"{other}={fixed[other]:g}", "s_mu": settings.s_mu, "s_tau": settings.s_tau,
                        "sequence": name, "feasible": c.feasible, "cost": c.cost if c.feasible else "",
                        **{k: (c.terms or {}).get(k, "") for k in TERMS},
                        "torque_use": c.torque_use if c.feasible else "",
                        "friction_use": c.friction_use if c.feasible else "",
                        "wall_normal_mg": c.wall_normal if c.feasible else "", "found": c.found,
                        "force_rounds_mg": "/".join(f"{v:.4f}" for v in c.force_rounds),
                        "torque_use_rounds": "/".join(f"{v:.3f}" for v in c.torque_rounds),
                        "com_last": "/".join(f"{v:.4f}" for v in c.com_last),
                        "iterations": c.iterations})


def plot(rows: list[dict], path: Path, s_mu0: float, s_tau0: float, tie: float) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"3-3": "#1f77b4", "4-2": "#ff7f0e", "2-4": "#2ca02c", "4-4": "#d62728"}  # the sweep map's
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex="col")
    for col, (key, line) in enumerate((("s_mu", f"s_tau={s_tau0:g}"), ("s_tau", f"s_mu={s_mu0:g}"))):
        pts = [r for r in rows if r["line"] == line]
        ref = {r[key]: r["cost"] for r in pts if r["sequence"] == "3-3" and r["feasible"]}
        for name, colour in colours.items():
            s = [r for r in pts if r["sequence"] == name and r["feasible"]]
            xs = [r[key] for r in s]
            axes[0, col].plot(xs, [r["cost"] for r in s], "o", ms=3, color=colour, label=name,
                              ls="--" if name == "4-4" else "-")
            d = [(r[key], r["cost"] - ref[r[key]]) for r in s if r[key] in ref]
            axes[1, col].plot([a for a, _ in d], [b for _, b in d], "o", ms=3, color=colour, label=name,
                              ls="--" if name == "4-4" else "-")
        for ax in axes[:, col]:
            ax.axvline(PAPER[key], color="k", ls=":", lw=1)
            ax.grid(alpha=0.3)
        axes[0, col].text(PAPER[key], axes[0, col].get_ylim()[1], f" paper {PAPER[key]}", va="top", fontsize=8)
        name = {"s_mu": "S_mu", "s_tau": "S_tau"}
        axes[0, col].set_title(f"imposed sequences along {name[key]} ({line.replace('s_mu', 'S_mu').replace('s_tau', 'S_tau')})")
        axes[0, col].set_ylabel("best cost (fixed-sequence solve)")
        axes[1, col].set_ylabel(f"cost minus the 3-3's (symlog; grey: tie, within {tie:g})")
        axes[1, col].set_yscale("symlog", linthresh=tie)
        axes[1, col].axhspan(-tie, tie, color="k", alpha=0.08, lw=0)
        axes[1, col].set_xlabel(name[key])
        axes[1, col].axhline(0.0, color="k", lw=0.8)
        axes[0, col].legend(fontsize=8)
    fig.suptitle("parallel wall: cost of each imposed sequence (a missing point: no attempt converged)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario", nargs="?", default="parallel-wall")
    ap.add_argument("--torque-model", choices=("full", "bound"), default=None)
    ap.add_argument("--max-jt", type=float, default=None, help="m, the bound model's max||J^T||_inf")
    ap.add_argument("--tie", type=float, default=1e-4, help="costs closer than this tie (default 1e-4)")
    ap.add_argument("-o", "--out", type=Path, default=None, help="folder for sequence-costs.csv/.png")
    ap.add_argument("--line", choices=("both", "s_mu", "s_tau"), default="both", help="which line to run (default both)")
    a = ap.parse_args(argv)
    scenario = load_scenario(a.scenario)
    extra = {}
    if a.torque_model:
        extra["torque_model"] = a.torque_model
    if a.max_jt is not None:
        extra["max_jt_inf"] = a.max_jt
    if extra:
        scenario = scenario.with_settings(**extra)
    s_mu0, s_tau0 = scenario.planner.s_mu, scenario.planner.s_tau
    t0, c0 = time.perf_counter(), time.process_time()
    problem = build_problem(scenario, ProblemStructure.from_settings(scenario.planner))
    problem.solver(kind="smooth")
    rows: list[dict] = []
    print(f"{a.scenario}: torque model {scenario.planner.torque_model}, weights {scenario.planner.weights}")
    if a.line in ("both", "s_mu"):
        run_line(problem, scenario, "s_mu", S_MU_LINE, {"s_tau": s_tau0}, a.tie, rows)
    if a.line in ("both", "s_tau"):
        run_line(problem, scenario, "s_tau", S_TAU_LINE, {"s_mu": s_mu0}, a.tie, rows)
    print(f"\n{len(rows)} solves in {time.perf_counter() - t0:.1f} s wall, {time.process_time() - c0:.1f} s CPU")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        with open(a.out / "sequence-costs.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        plot(rows, a.out / "sequence-costs.png", s_mu0, s_tau0, a.tie)
        print(f"wrote {a.out / 'sequence-costs.csv'} and {a.out / 'sequence-costs.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
