"""What the therapist's console costs (docs/performance.md, "The console"): the loop's mean and largest cycle work
for the same real-time session run by `softankle session run` (no console), by the console with no browser (a script
sends the heartbeats), and by the console with two headless Chromium pages on the live view; the stream's latency
from the robot's sample to the screen; the live page's JavaScript heap over a long session.

    /usr/bin/python3 bench/console_measure.py --softankle build/ci/softankle [--seconds 60] [--memory-minutes 10]
                                              [--cpu N] [--rounds R [--readers pages|curl]]

--cpu N gives the loop's thread CPU N alone (`--cpu N` of `session run` and `console`) and keeps this script, the
browsers and the stream readers it starts off that CPU (their affinity, inherited from this process).

--rounds R compares only the two runs the target is about, `session run` against the console with two Chromium
pages, R times in pairs whose order alternates (so that a machine that slows down during the measurement moves both
sides alike), and adds each pair's ratio of median cycle work and the median of those ratios. With --readers curl the
console's side of each pair has two `curl` readers of the live stream instead of the pages (no drawing).

Debian's /usr/bin/python3 (python3-selenium); prints one JSON object. Each session: passive-rom for a simulated
patient, real time with SCHED_FIFO (as root). Run it on a quiet machine: the figures are the loop's own timing.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

from selenium import webdriver
from selenium.webdriver.chrome.service import Service


def api(url, path, body=None):
    req = urllib.request.Request(url.rstrip("/") + path, method="GET" if body is None else "POST",
                                 data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=5) as r:
        return json.loads(r.read())


def repetitions_for(seconds):
    # passive-rom (15 deg/s to 90 % of 16 and 30 deg, 1-s holds) for the default patient: 10 repetitions, warm-up
    # included, plan 121.4 s, about 11 s each (softankle session run).
    return max(1, round(seconds / 11.0))


def summary_of(data, session_id):
    import sqlite3
    con = sqlite3.connect(os.path.join(data, "softankle.db"))
    d = con.execute("SELECT directory FROM session WHERE id = ?", (session_id,)).fetchone()[0]
    con.close()
    with open(os.path.join(d, "summary.json")) as f:
        s = json.load(f)
    return {"mean_cycle_work_us": s["mean_cycle_work_us"], "median_cycle_work_us": s["median_cycle_work_us"],
            "p99_cycle_work_us": s["p99_cycle_work_us"], "max_cycle_work_us": s["max_cycle_work_us"],
            "cycles": s["cycles"], "overruns": s["overruns"], "max_latency_us": s["max_latency_us"]}


def browser():
    o = webdriver.ChromeOptions()
    o.binary_location = "/usr/bin/chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1280,1000",
              "--enable-precise-memory-info"):
        o.add_argument(a)
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)


CPU_ARGS = []  # ["--cpu", "N"] with --cpu
ALL_CPUS = os.sched_getaffinity(0)  # softankle is started with all of them: it keeps its own threads off N


def all_cpus():
    os.sched_setaffinity(0, ALL_CPUS)


def console_session(sk, data, seconds, pages, memory_every_s=0.0, streams=0):
    proc = subprocess.Popen([sk, "console", "--data", data, "--listen", "127.0.0.1:0"] + CPU_ARGS,
                            stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, text=True, preexec_fn=all_cpus)
    url = proc.stdout.readline().strip()
    drivers, out = [], {}
    stop = threading.Event()
    try:
        client = "measure"
        def heartbeats():
            while not stop.is_set():
                api(url, "/api/heartbeat", {"client": client})
                stop.wait(0.2)

        threading.Thread(target=heartbeats, daemon=True).start()
        curls = [subprocess.Popen(["curl", "-sN", url + "api/stream"], stdout=subprocess.DEVNULL)
                 for _ in range(streams)]
        for _ in range(pages):
            d = browser()
            d.get(url + "#/live")
            drivers.append(d)
        r = api(url, "/api/session/start", {"client": client, "patient": "M1", "protocol": "passive-rom",
                                           "repetitions": repetitions_for(seconds)})
        memory = []
        t0 = time.time()
        while True:
            st = api(url, "/api/status")
            if st["session"] is None and st["last"] is not None:
                break
            if memory_every_s and drivers and time.time() - t0 >= len(memory) * memory_every_s:
                memory.append(drivers[0].execute_script("return performance.memory.usedJSHeapSize") / 1e6)
            time.sleep(0.5)
        last = st["last"]
        out = summary_of(data, last["id"])
        out["status"] = last["status"]
        out["rule"] = last.get("rule", "")
        out["detail"] = last.get("detail", "")
        if drivers:
            out["latency_ms"] = drivers[0].execute_script("return window.__softankleLive.latency()")
        if memory:
            out["js_heap_MB"] = memory
    finally:
        stop.set()
        for p in locals().get("curls", []):
            p.terminate()
        for d in drivers:
            d.quit()
        proc.send_signal(2)
        proc.wait(timeout=30)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--softankle", default="build/ci/softankle")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--memory-minutes", type=float, default=0.0)
    ap.add_argument("--only-long", action="store_true", help="only the long session (with --memory-minutes)")
    ap.add_argument("--keep", help="keep the data folder here (new) instead of a temporary one")
    ap.add_argument("--cpu", type=int, help="the loop's CPU alone; this script and its browsers kept off it")
    ap.add_argument("--rounds", type=int, default=0,
                    help="only session run against the console with two pages, in this many pairs of alternating order")
    ap.add_argument("--readers", choices=("pages", "curl"), default="pages",
                    help="with --rounds: the console's side has two Chromium pages (default) or two curl readers")
    a = ap.parse_args()
    if a.rounds < 0:
        ap.error(f"--rounds {a.rounds}: expected 0 or more")
    if a.cpu is not None:
        others = os.sched_getaffinity(0) - {a.cpu}
        if a.cpu not in os.sched_getaffinity(0) or not others:
            ap.error(f"--cpu {a.cpu}: this process may use CPUs {sorted(os.sched_getaffinity(0))}; "
                     "give one of them that leaves another")
        os.sched_setaffinity(0, others)  # the browsers, chromedriver and curl inherit it
        CPU_ARGS.extend(["--cpu", str(a.cpu)])
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        data = a.keep or tmp
        subprocess.run([a.softankle, "patient", "add", "--data", data, "--code", "M1", "--side", "right",
                        "--mass-kg", "70", "--height-m", "1.7"], check=True, stdout=subprocess.DEVNULL)
        if a.only_long:
            res["console_long"] = console_session(a.softankle, data, a.memory_minutes * 60.0, 1, memory_every_s=30.0)
            print(json.dumps(res, indent=2))
            return
        def session_run():
            # Exit 1 is a session the supervisor stopped (on this virtual machine, a stall of the loop now and
            # then): its figures are kept with its status, as the console's are; any other failure is the script's.
            out = subprocess.run([a.softankle, "session", "run", "passive-rom", "--patient", "M1", "--data", data,
                                  "--repetitions", str(repetitions_for(a.seconds)), "--json"] + CPU_ARGS,
                                 capture_output=True, text=True, stdin=subprocess.DEVNULL, preexec_fn=all_cpus)
            if out.returncode not in (0, 1):
                sys.exit(f"session run exited with {out.returncode}: {out.stderr.strip()}")
            j = json.loads(out.stdout)
            res_run = summary_of(data, j["session_id"])
            res_run["status"] = j.get("status", "")
            res_run["rule"] = j.get("rule", "")
            return res_run

        if a.rounds:
            rounds = []
            side = "console_two_browsers" if a.readers == "pages" else "console_two_streams"
            def console_side():
                if a.readers == "pages":
                    return console_session(a.softankle, data, a.seconds, 2)
                return console_session(a.softankle, data, a.seconds, 0, streams=2)
            for k in range(a.rounds):
                r = {}
                for which in (("session_run", side) if k % 2 == 0 else (side, "session_run")):
                    r[which] = session_run() if which == "session_run" else console_side()
                r["median_ratio"] = r[side]["median_cycle_work_us"] / r["session_run"]["median_cycle_work_us"]
                r["mean_ratio"] = r[side]["mean_cycle_work_us"] / r["session_run"]["mean_cycle_work_us"]
                rounds.append(r)
                print(f"round {k + 1}/{a.rounds}: session run {r['session_run']['median_cycle_work_us']:.3f} us, "
                      f"console with two {a.readers} {r[side]['median_cycle_work_us']:.3f} us "
                      f"(median ratio {r['median_ratio']:.4f})", file=sys.stderr, flush=True)
            res["rounds"] = rounds
            res["median_of_median_ratios"] = statistics.median(r["median_ratio"] for r in rounds)
            res["median_of_mean_ratios"] = statistics.median(r["mean_ratio"] for r in rounds)
            print(json.dumps(res, indent=2))
            return
        res["session_run"] = session_run()
        res["console_no_browser"] = console_session(a.softankle, data, a.seconds, 0)
        res["console_two_streams"] = console_session(a.softankle, data, a.seconds, 0, streams=2)
        res["console_two_browsers"] = console_session(a.softankle, data, a.seconds, 2)
        if a.memory_minutes > 0:
            res["console_long"] = console_session(a.softankle, data, a.memory_minutes * 60.0, 1, memory_every_s=30.0)
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
