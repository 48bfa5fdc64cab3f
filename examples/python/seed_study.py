"""The same scenario over many seeds with BS-SMC and ABS-SMC: how much the tracking error depends on the noise.

Each seed redraws the sensor noise and the plant's random streams; every run goes to a thread pool (softankle's C++
calls release the GIL, so the runs use every core) with keep_log=False (metrics only). Prints the pool's wall time
against a serial estimate, the RMSD per controller, and plots the RMSD of each run per controller and axis.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/seed_study.py [--seeds 32] [--quick]
"""
import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import softankle

CONTROLLERS = ("bs-smc", "abs-smc")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="sine-no-subject", help="shipped scenario name or YAML path")
    parser.add_argument("--seeds", type=int, default=16, help="seeds 1..N per controller")
    parser.add_argument("--jobs", type=int, default=os.cpu_count(), help="threads in the pool")
    parser.add_argument("--out", default=".", help="directory for the figure")
    parser.add_argument("--name", default="seed_study.png", help="file name of the figure")
    parser.add_argument("--quick", action="store_true", help="4 seeds of a 12-s run")
    args = parser.parse_args()
    seeds = range(1, (4 if args.quick else args.seeds) + 1)
    overrides = {"scenario.duration_s": 12.0} if args.quick else None

    def run(controller, seed):
        return softankle.simulate(args.scenario, controller, seed=seed, overrides=overrides, keep_log=False)

    start = time.perf_counter()  # one run per controller in this thread: the serial estimate
    for controller in CONTROLLERS:
        run(controller, 1)
    serial_per_run = (time.perf_counter() - start) / len(CONTROLLERS)

    jobs = [(c, s) for c in CONTROLLERS for s in seeds]
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(lambda job: run(*job), jobs))
    wall = time.perf_counter() - start
    print(f"{len(jobs)} runs on {args.jobs} threads: {wall:.2f} s wall; serially ~{serial_per_run * len(jobs):.2f} s"
          f" ({serial_per_run:.3f} s per run), speed-up {serial_per_run * len(jobs) / wall:.1f}x")

    rmsd = {c: [] for c in CONTROLLERS}  # per controller: one [theta, phi] per completed run [deg]
    for (controller, seed), result in zip(jobs, results):
        if result.completed:
            rmsd[controller].append(result.metrics["angle_rmsd_deg"])
        else:
            print(f"  {controller} seed {seed}: stopped ({result.summary['stop_reason']}), left out")
    rmsd = {c: np.array(v).reshape(-1, 2) for c, v in rmsd.items()}
    for controller, values in rmsd.items():
        mean, std = values.mean(axis=0), values.std(axis=0, ddof=1)
        print(f"  {controller:8s} RMSD over {len(values)} seeds [deg]: theta {mean[0]:.3f} +- {std[0]:.3f},"
              f" phi {mean[1]:.3f} +- {std[1]:.3f}")

    rng = np.random.default_rng(0)  # jitter of the strip plot
    fig, axes = plt.subplots(1, 2, sharey=True, figsize=(9, 4.5), constrained_layout=True)
    for axis, (ax, label) in enumerate(zip(axes, ("theta (inversion/eversion)", "phi (dorsi/plantarflexion)"))):
        for x, (controller, values) in enumerate(rmsd.items()):
            ax.plot(x + rng.uniform(-0.15, 0.15, len(values)), values[:, axis], "o", alpha=0.6, color=f"C{x}")
            ax.hlines(values[:, axis].mean(), x - 0.3, x + 0.3, color="k", lw=1.5)
        ax.set(xticks=range(len(CONTROLLERS)), xticklabels=CONTROLLERS, xlim=(-0.6, len(CONTROLLERS) - 0.4),
               yscale="log", title=label)
        ax.grid(alpha=0.3, which="both", axis="y")
    ticks = [0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5]
    axes[0].set_yticks(ticks, [f"{v:g}" for v in ticks])
    axes[0].set_ylim(0.8 * min(v.min() for v in rmsd.values()), 1.25 * max(v.max() for v in rmsd.values()))
    axes[0].set_ylabel("angle RMSD [deg] (log scale; bar = mean)")
    fig.suptitle(f"{args.scenario}: one point per seed ({len(seeds)} seeds)")

    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, args.name)
    fig.savefig(path, dpi=120)
    print(path)


if __name__ == "__main__":
    main()
