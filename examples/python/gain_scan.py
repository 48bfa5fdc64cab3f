"""A scan of one sliding-mode gain: the angle RMSD and maximum error of the paper's sine against the gain's value.

Every value is set on both axes with overrides={"controller.gains.<gain>": [v, v]}; the values are first checked by
loading the controller configuration (softankle.Error names the condition a rejected value breaks, e.g. the paper's
eq. 47), then run in a thread pool. A run the safety supervisor stopped is drawn as a cross.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/gain_scan.py [--gain h --values 30 60 120 240]
"""
import argparse
import os
from concurrent.futures import ThreadPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import softankle


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="sine-no-subject", help="shipped scenario name or YAML path")
    parser.add_argument("--controller", default="abs-smc", help="abs-smc or bs-smc")
    parser.add_argument("--gain", default="k1", help="a key of the controller's gains: c1, k1, h, beta")
    parser.add_argument("--values", type=float, nargs="+", default=[1, 2, 4, 6, 8, 12, 16, 24, 32, 40])
    parser.add_argument("--out", default=".", help="directory for the figure")
    parser.add_argument("--name", default="gain_scan.png", help="file name of the figure")
    parser.add_argument("--quick", action="store_true", help="3 values, 12-s runs")
    args = parser.parse_args()
    values = [2.0, 6.0, 16.0] if args.quick else sorted(args.values)
    key = f"gains.{args.gain}"

    valid = []
    for v in values:  # the loader's checks, before any run
        try:
            softankle.load_controller_config(args.controller, {key: [v, v]})
            valid.append(v)
        except softankle.Error as error:
            print(f"{args.gain} = {v:g} rejected: {error}")
    if not valid:
        raise SystemExit("no value of the scan was accepted")

    def run(v):
        overrides = {f"controller.{key}": [v, v]}
        if args.quick:
            overrides["scenario.duration_s"] = 12.0
        return softankle.simulate(args.scenario, args.controller, overrides=overrides, keep_log=False)

    with ThreadPoolExecutor(max_workers=os.cpu_count()) as pool:
        results = list(pool.map(run, valid))

    def metric(r, name):  # a run stopped before the evaluated window has samples 0 and all-zero metrics
        return np.array(r.metrics[name]) if r.metrics["samples"] else np.full(2, np.nan)

    print(f"{args.controller}, {args.scenario}: {args.gain} [rmsd theta, phi] [max error theta, phi] (deg)")
    for v, r in zip(valid, results):
        note = "" if r.completed else f"  stopped: {r.summary['supervisor']['text'] or r.summary['stop_reason']}"
        print(f"  {v:7g}  {np.round(metric(r, 'angle_rmsd_deg'), 3)}  {np.round(metric(r, 'angle_me_deg'), 3)}{note}")

    x = np.array(valid)
    done = np.array([r.completed for r in results], dtype=bool)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    for ax, name, label in zip(axes, ("angle_rmsd_deg", "angle_me_deg"), ("RMSD", "maximum |error|")):
        y = np.array([metric(r, name) for r in results])
        for axis, q in enumerate(("theta", "phi")):
            ax.plot(x, y[:, axis], "-", color=f"C{axis}", alpha=0.5)
            ax.plot(x[done], y[done, axis], "o", color=f"C{axis}", label=q)
            ax.plot(x[~done], y[~done, axis], "x", color=f"C{axis}", ms=10, mew=2,
                    label=f"{q}, stopped by the supervisor" if (~done).any() else None)
        ax.set(xscale="log", xlabel=f"{args.gain} (both axes)", ylabel=f"angle {label} [deg]",
               title=f"{label} over the evaluated window")
        ax.set_xticks(x, [f"{v:g}" for v in x])
        ax.minorticks_off()
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{args.controller} on {args.scenario}: scan of {key}")

    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, args.name)
    fig.savefig(path, dpi=120)
    print(path)


if __name__ == "__main__":
    main()
