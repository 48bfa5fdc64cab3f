#!/usr/bin/env python3
"""The platform's identification over several simulated robots (docs/identification.md, "On the simulated robot").

For each seed: `softankle simulate` of the roll and the friction protocols with that seed (a robot of its own: its
muscle strengths, regulator offsets and noise), then `softankle identify --model muscle,hysteresis,friction --json`
on the two logs with the platform's weighed mass and centre of mass from the log's summary.json. Prints, for every
identifiable parameter, the mean and range of its error against the truth and how many 95 % intervals hold the truth,
and the lowest validation fit. Uses only the command line; run it with Debian's Python:

  /usr/bin/python3 bench/identify_platform_seeds.py --softankle build/ci/softankle --seeds 10 --out /tmp/ident-seeds
"""
import argparse
import json
import os
import subprocess
import sys


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}")
    return r.stdout


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--softankle", default=os.path.join(root, "build/ci/softankle"))
    ap.add_argument("--seeds", type=int, default=10, help="seeds 1..N (default 10)")
    ap.add_argument("--out", required=True, help="a folder for the logs and fits")
    a = ap.parse_args()
    if a.seeds < 1:
        sys.exit("--seeds: at least 1")
    errors, inside, fits = {}, {}, []
    for seed in range(1, a.seeds + 1):
        d = os.path.join(a.out, f"seed-{seed}")
        logs = []
        for proto in ("ident-roll-triangle", "ident-friction"):
            out = os.path.join(d, proto)
            run([a.softankle, "simulate", os.path.join(root, "scenarios", proto + ".yaml"), "--seed", str(seed),
                 "--out", out, "--overwrite"])
            logs.append(os.path.join(out, "log.csv"))
        body = json.load(open(os.path.join(d, "ident-roll-triangle", "summary.json")))["truth"]["body"]
        com = ",".join(f"{c:g}" for c in body["com_mm"])
        j = json.loads(run([a.softankle, "identify", *logs, "--model", "muscle,hysteresis,friction", "--mass-kg",
                            f"{body['mass_kg']:.6g}", "--com-mm", com, "--out", os.path.join(d, "fit"),
                            "--overwrite", "--json"]))
        fits.append(j["validation"]["min_fit_pct"])
        for name, p in j["parameters"].items():
            if not p.get("identifiable") or p.get("truth") is None:
                continue
            lo, hi = p["ci95"]
            errors.setdefault(name, []).append(100.0 * (p["value"] - p["truth"]) / abs(p["truth"]))
            inside.setdefault(name, []).append(lo <= p["truth"] <= hi)
        print(f"seed {seed}: validation fit {fits[-1]:.2f} %", file=sys.stderr)
    print("| parameter | mean error | range over seeds | truth inside the 95 % interval |")
    print("|---|---|---|---|")
    held = total = 0
    for name in sorted(errors):
        e = errors[name]
        held += sum(inside[name])
        total += len(inside[name])
        print(f"| `{name}` | {sum(e) / len(e):+.2f} % | {min(e):+.2f} to {max(e):+.2f} % | "
              f"{sum(inside[name])} of {len(inside[name])} |")
    print(f"\n{held} of {total} intervals hold the truth; validation fit {min(fits):.2f}-{max(fits):.2f} %")


if __name__ == "__main__":
    main()
