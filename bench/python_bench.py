#!/usr/bin/python3
"""What the Python package costs above the C++ library (docs/performance.md, "Python").

    cmake --build build/release && build/release/bench/python_reference_bench --benchmark_repetitions=5
    PYTHONPATH=build/release/python /usr/bin/python3 bench/python_bench.py [--repeat 5]

Measures, each the median of --repeat runs: one ABS-SMC step called from Python (the same 1024 inputs in a ring as
the C++ benchmark BM_AbsSmcStepShipped), softankle.ik over 1e5 poses (BM_IkPoses100k), softankle.simulate of the
sine with subject 1 with and without its log (BM_SimulateSineSubject1), and two runs on two threads against one.
"""
import argparse
import concurrent.futures
import math
import statistics
import time

import numpy as np

import softankle as sa


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def step_inputs(robot):
    ms, rs = [], []
    w, amp = 2 * math.pi * 0.1, math.radians(10.0)
    for i in range(1024):
        t = 1e-3 * (i + 1)
        q = np.array([amp * math.sin(w * t), amp * math.cos(w * t)])
        m = sa.Measurements()
        m.t_s, m.sequence = t, i + 1
        m.angles_rad = q + np.array([1e-3 * math.sin(7 * t), -1e-3 * math.cos(5 * t)])
        m.actuator_m = sa.ik(m.angles_rad, robot=robot).actuator_mm * 1e-3
        ms.append(m)
        rs.append(sa.Reference(q, [amp * w * math.cos(w * t), -amp * w * math.sin(w * t)], -w * w * q))
    return ms, rs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--steps", type=int, default=200000)
    args = ap.parse_args()

    sim = sa.SimRobot()
    ctrl = sa.make_controller("abs-smc", robot=sim.nominal)
    ms, rs = step_inputs(sim.nominal)
    ctrl.reset(ms[0])
    n = args.steps

    def steps():
        step = ctrl.step
        for i in range(n):
            step(ms[i & 1023], rs[i & 1023], 1e-3)

    def empty():
        for i in range(n):
            ms[i & 1023], rs[i & 1023]
    t_step = median_time(steps, args.repeat) / n
    t_loop = median_time(empty, args.repeat) / n
    print(f"step from Python: {t_step * 1e6:.3f} us per call ({t_loop * 1e6:.3f} us of it the Python loop itself)")

    q = np.stack([np.radians(10) * np.sin(np.linspace(0, 2 * np.pi, 100000, endpoint=False)),
                  np.radians(10) * np.cos(np.linspace(0, 2 * np.pi, 100000, endpoint=False))], axis=1)
    robot = sa.load_robot()
    sa.ik(q, robot=robot)
    t_ik = median_time(lambda: sa.ik(q, robot=robot), args.repeat)
    def fresh_outputs():  # what returning new arrays costs alone: one 12-MB block (ik's), filled once
        np.empty(15 * len(q)).fill(1)
    t_fresh = median_time(fresh_outputs, args.repeat)
    print(f"ik over 1e5 poses: {t_ik * 1e3:.2f} ms, of which {t_fresh * 1e3:.2f} ms is allocating and first touching "
          "the returned arrays")

    t_sim = median_time(lambda: sa.simulate("sine-subject-1", controller="abs-smc"), args.repeat)
    t_sim_nolog = median_time(lambda: sa.simulate("sine-subject-1", controller="abs-smc", keep_log=False),
                              args.repeat)
    print(f"simulate sine-subject-1 abs-smc: {t_sim * 1e3:.1f} ms with the log as numpy columns, "
          f"{t_sim_nolog * 1e3:.1f} ms without")

    def two_threads():
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            list(pool.map(lambda s: sa.simulate("sine-subject-1", controller="abs-smc", seed=s, keep_log=False),
                          [1, 2]))
    t_two = median_time(two_threads, args.repeat)
    print(f"two runs on two threads: {t_two * 1e3:.1f} ms ({t_two / t_sim_nolog:.2f} x one run)")


if __name__ == "__main__":
    main()
