"""One closed-loop tracking run of the ankle robot, plotted against time.

Shows the desired and measured platform angles (theta = inversion/eversion, phi = dorsi/plantarflexion) in degrees,
the tracking error q - q_d, and the three muscle pressures in bar; prints the run's metrics. The grey bands are the
parts of the log outside the evaluated window (the minimum-jerk approach, and the stop ramp and vent after the end).

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/tracking.py [--controller bs-smc] [--quick]
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import softankle

AXES = ("theta (inversion +)", "phi (plantarflexion +)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="sine-no-subject", help="shipped scenario name or YAML path")
    parser.add_argument("--controller", default="abs-smc", help="e.g. bs-smc, abs-smc")
    parser.add_argument("--seed", type=int, default=None, help="default: the scenario's own")
    parser.add_argument("--out", default=".", help="directory for the figure")
    parser.add_argument("--name", default="tracking.png", help="file name of the figure")
    parser.add_argument("--quick", action="store_true", help="a 12-s run instead of the scenario's duration")
    args = parser.parse_args()

    overrides = {"scenario.duration_s": 12.0} if args.quick else None
    result = softankle.simulate(args.scenario, args.controller, seed=args.seed, overrides=overrides)
    s, log = result.summary, result.log
    print(f"{s['scenario']} / {s['controller']} / seed {s['seed']}: {s['stop_reason']}"
          f" ({'completed' if result.completed else 'stopped by the supervisor: ' + s['supervisor']['text']})")
    for key, value in result.metrics.items():
        print(f"  {key:18s} {np.round(value, 4)}")

    t = log["t_s"]
    q_deg, q_d_deg = np.degrees(log["q_rad"]), np.degrees(log["q_d_rad"])
    p_bar = log["p_pa"] / 1e5

    fig, (ax_q, ax_e, ax_p) = plt.subplots(3, 1, sharex=True, figsize=(10, 8), constrained_layout=True)
    for i, (label, color) in enumerate(zip(AXES, ("tab:blue", "tab:orange"))):
        ax_q.plot(t, q_d_deg[:, i], "--", color="k" if i == 0 else "0.45", lw=1, zorder=3,
                  label=f"{label.split()[0]} desired")
        ax_q.plot(t, q_deg[:, i], color=color, lw=1.2, alpha=0.8, label=f"{label.split()[0]} measured")
        ax_e.plot(t, q_deg[:, i] - q_d_deg[:, i], color=color, lw=0.8, label=label)
    for i in range(3):
        ax_p.plot(t, p_bar[:, i], lw=1, label=f"muscle {i + 1}")

    rmsd = result.metrics["angle_rmsd_deg"]
    ax_q.set(ylabel="angle [deg]", title=f"{s['scenario']}, {s['controller']}, seed {s['seed']}: "
             f"RMSD theta {rmsd[0]:.3f} deg, phi {rmsd[1]:.3f} deg")
    ax_e.set(ylabel="error q - q_d [deg]")
    ax_p.set(ylabel="pressure [bar]", xlabel="time [s]")
    lo, hi = s["evaluated_window_s"]
    for ax in (ax_q, ax_e, ax_p):
        ax.axvspan(t[0], lo, color="0.9", zorder=0)
        ax.axvspan(min(hi, t[-1]), t[-1], color="0.9", zorder=0)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8)
    # the error during the stop ramp dwarfs the tracking error: scale the axis to the run before it
    e_max = np.abs(q_deg[t < hi] - q_d_deg[t < hi]).max()
    ax_e.set_ylim(-1.15 * e_max, 1.15 * e_max)
    ax_p.set_xlim(t[0], t[-1])

    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, args.name)
    fig.savefig(path, dpi=120)
    print(path)


if __name__ == "__main__":
    main()
