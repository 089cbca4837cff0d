#!/usr/bin/env python3
"""The vibration modes of a flexible arm with its joints clamped: f = sqrt(eig(M22^-1 K22)) / 2 pi
at seeded random joint angles, from `flebot eval --spec SPEC --json` (M22, K22 at e = 0). The
band (lowest and highest mode over the samples) is how an imported arm's EI is chosen
(README "URDF in and out"); with --urdf the angles are drawn within its joint limits (the
spec's joints carry the URDF joints' names), else within +-pi.

    python3 benches/peer/modes.py models/ur5_flex.toml --urdf benches/peer/urdf/ur5.urdf
"""

import argparse
import json
import math
import os
import subprocess
import xml.etree.ElementTree as ET

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


def limits(urdf):
    out = {}
    for j in ET.parse(urdf).getroot().iter("joint"):
        lim = j.find("limit")
        if lim is not None and lim.get("lower") is not None and lim.get("upper") is not None:
            lo, hi = float(lim.get("lower")), float(lim.get("upper"))
            if lo < hi:
                out["".join(c if c.isalnum() else "_" for c in j.get("name"))] = (lo, hi)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("spec")
    ap.add_argument("--urdf", help="draw the joint angles within this URDF's limits")
    ap.add_argument("--n", type=int, default=20, help="samples (20)")
    ap.add_argument("--seed", type=int, default=25)
    ap.add_argument("--flebot", default=os.environ.get("FLEBOT", os.path.join(REPO, "target", "release", "flebot")))
    args = ap.parse_args()
    import tomllib
    with open(args.spec, "rb") as f:
        joints = tomllib.load(f)["coordinates"]["joints"]
    lim = limits(args.urdf) if args.urdf else {}
    rng = np.random.default_rng(args.seed)
    lows, highs = [], []
    for _ in range(args.n):
        theta = [rng.uniform(*lim.get(j, (-math.pi, math.pi))) for j in joints]
        res = subprocess.run([args.flebot, "eval", "--spec", args.spec, "--theta",
                              ",".join(repr(t) for t in theta), "--json"], capture_output=True, text=True, check=True)
        d = json.loads(res.stdout)
        w2 = np.linalg.eigvals(np.linalg.solve(np.array(d["M22"]), np.array(d["K22"]))).real
        f = np.sqrt(np.sort(w2)) / (2 * math.pi)
        lows.append(f[0])
        highs.append(f[-1])
    print(f"{os.path.basename(args.spec)}: modes {min(lows):.2f} to {max(highs):.2f} Hz over {args.n} "
          f"configurations (lowest mode {min(lows):.2f}-{max(lows):.2f} Hz, highest {min(highs):.2f}-{max(highs):.2f} Hz)")


if __name__ == "__main__":
    main()
