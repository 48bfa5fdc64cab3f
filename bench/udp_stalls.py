#!/usr/bin/env python3
"""Where the udp run's stalls come from (docs/runtime.md, "The udp link under load").

For a run recorded by `PERF=1 bash bench/udp_load.sh DIR`: every wake-up of the box's thread (serve-sim) and of the
loop's thread (run's, the one woken at SCHED_FIFO 80) that came more than 2.5 ms after the thread went to sleep
(both sleep for less than one 1-ms period), and whether the CPU it slept on was silent meanwhile (no scheduler event
at all for most of the delay: the virtual CPU did not run, the timer could not fire), and the largest delays between
a wake-up and the thread running (another task or the kernel held the CPU).

    python3 bench/udp_stalls.py DIR/run1 [DIR/run2 ...]
"""
import bisect
import collections
import re
import subprocess
import sys

EVENT = re.compile(r"\[(\d+)\]\s+([\d.]+):\s+sched:(\w+):\s+(.*)")


def analyze(d):
    box = int(open(d + "/box.pid").read())
    text = subprocess.run(["perf", "script", "-i", d + "/perf.data", "-F", "cpu,time,event,trace"],
                          capture_output=True, text=True).stdout
    ev, on_cpu = [], collections.defaultdict(list)
    for line in text.splitlines():
        m = EVENT.search(line)
        if m:
            c, t = int(m.group(1)), float(m.group(2))
            ev.append((t, c, m.group(3), m.group(4)))
            on_cpu[c].append(t)
    rt80 = collections.Counter()
    for t, c, e, f in ev:
        m = re.search(r"pid=(\d+) prio=(\d+)", f) if e == "sched_wakeup" else None
        if m and m.group(2) == "19":  # kernel priority 19 = SCHED_FIFO 80: the loop
            rt80[int(m.group(1))] += 1
    loop = rt80.most_common(1)[0][0]
    woke_loop = [t for t, c, e, f in ev if e == "sched_wakeup" and re.search(r"pid=%d " % loop, f)]
    t0, t1 = woke_loop[0], woke_loop[-1]
    ev = [x for x in ev if t0 <= x[0] <= t1]
    print(f"{d}: {t1 - t0:.1f} s of loop")
    for name, tid in (("box", box), ("loop", loop)):
        slept_at = slept_on = woke = None
        late, delays = [], []
        for t, c, e, f in ev:
            if e == "sched_switch":
                prev = re.search(r"prev_pid=(\d+) prev_prio=\d+ prev_state=(\S+)", f)
                nxt = re.search(r"next_pid=(\d+)", f)
                if prev and int(prev.group(1)) == tid and prev.group(2).startswith("S"):
                    slept_at, slept_on = t, c
                if nxt and int(nxt.group(1)) == tid and woke is not None:
                    delays.append(t - woke)
                    woke = None
            elif e == "sched_wakeup":
                m = re.search(r"pid=(\d+) ", f)
                if m and int(m.group(1)) == tid and slept_at is not None:
                    wait = t - slept_at
                    woke = t
                    if wait > 2.5e-3:
                        ts = on_cpu[slept_on]
                        seg = ts[bisect.bisect_left(ts, slept_at):bisect.bisect_right(ts, t) + 1]
                        gap = max((b - a for a, b in zip(seg, seg[1:])), default=0.0)
                        late.append((wait, gap > 0.8 * (wait - 1e-3), slept_at, slept_on))
                    slept_at = None
        silent = [x for x in late if x[1]]
        big = ", ".join(f"{w * 1e3:.1f} ms at {s:.3f} on CPU {c}" for w, _, s, c in sorted(silent)[-3:])
        print(f"  {name:4} (tid {tid}): {len(late)} wake-ups > 2.5 ms late, {len(silent)} of them with the CPU silent"
              f"{' (largest: ' + big + ')' if big else ''}; wake-up to run: max {max(delays, default=0) * 1e3:.2f} ms, "
              f"{sum(1 for x in delays if x > 1e-3)} over 1 ms")


for arg in sys.argv[1:]:
    analyze(arg)
