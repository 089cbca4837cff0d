#!/usr/bin/env python3
"""Write a flebot spec (today's format: hand-written tip and point-mass bodies) for a URDF's
revolute chain, every link's inertial taken as a POINT MASS at its centre of mass (the 3x3
tensors are dropped: today's spec has no rotational inertia). A throwaway stand-in for the
issue 16 importer, so that pinocchio_peer.py --compare-spec SPEC --point-masses can check
flebot's spatial M, h, g, J today (the tip must have as many coordinates as joints: arm3).

The frames follow urdf/NOTES.md: child = parent * Trans(xyz) * Rot(rpy) * Rot(axis, q), with
rpy = Rz(y) Ry(p) Rx(r) and the axis normalised; Rot(rpy) Rot(a, q) is expanded as
C a a^T + cos(q) C (I - a a^T) + sin(q) C [a]x with numeric coefficients.

    python3 benches/peer/urdf_point_spec.py benches/peer/urdf/arm3.urdf > /tmp/arm3_points.toml
"""

import argparse
import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pinocchio_peer import rpy_matrix, vec  # noqa: E402


def num(x):
    return repr(float(x))


def lin(coeffs, terms):
    """'c0*t0 + c1*t1 + ...' without zero terms ('0' if all are zero)."""
    parts = []
    for c, t in zip(coeffs, terms):
        if c == 0.0:
            continue
        if t == "1":
            parts.append(num(c))
        elif c == 1.0:
            parts.append(t)
        elif c == -1.0:
            parts.append(f"-{t}")
        else:
            parts.append(f"{num(c)} * {t}")
    if not parts:
        return "0"
    return " + ".join(parts).replace("+ -", "- ")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("urdf")
    ap.add_argument("--tip", help="tip link (the last link)")
    ap.add_argument("--gravity", default="0,0,-9.81")
    args = ap.parse_args()
    root = ET.parse(args.urdf).getroot()
    name = root.get("name")
    joints = list(root.iter("joint"))
    by_child = {j.find("child").get("link"): j for j in joints}
    links = {l.get("name"): l for l in root.iter("link")}
    movers = [j for j in joints if j.get("type") != "fixed"]
    for j in movers:
        if j.get("type") != "revolute":
            raise SystemExit(f"joint {j.get('name')}: type {j.get('type')} not handled")
    qname = {j.get("name"): f"q{k + 1}" for k, j in enumerate(movers)}
    tip = args.tip or list(links)[-1]

    params, defs, done = [], [], {}

    def frame(link):
        """Names of the definitions holding the link frame's R (9, row-major) and o (3), or
        None for the root (identity, origin)."""
        if link in done:
            return done[link]
        if link not in by_child:
            done[link] = None
            return None
        j = by_child[link]
        parent = frame(j.find("parent").get("link"))
        org = j.find("origin")
        xyz, rpy = vec(org, "xyz", "0 0 0"), vec(org, "rpy", "0 0 0")
        jn = j.get("name")
        for ax, val in zip("xyz", xyz):
            params.append(f'{jn}_{ax} = {{ value = {num(val)}, unit = "m", source = "{os.path.basename(args.urdf)}: joint {jn} origin {ax}" }}')
        Rn, on = f"R_{link}", f"o_{link}"
        # o = o_parent + R_parent xyz
        o = []
        for i in range(3):
            if parent is None:
                o.append(f"{jn}_{'xyz'[i]}")
            else:
                o.append(f"{parent[1]}[{i}] + " + " + ".join(f"{parent[0]}[{3 * i + k}] * {jn}_{'xyz'[k]}" for k in range(3)))
        C = rpy_matrix(*rpy)
        if j.get("type") == "fixed":
            A, B, E, terms = C, np.zeros((3, 3)), np.zeros((3, 3)), None
        else:
            a = vec(j.find("axis"), "xyz", "1 0 0")
            a = a / np.linalg.norm(a)
            K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
            A, B, E = C @ np.outer(a, a), C @ (np.eye(3) - np.outer(a, a)), C @ K
            q = qname[jn]
            terms = ["1", f"cos({q})", f"sin({q})"]
        D = [[(lin([A[r, c]], ["1"]) if terms is None else lin([A[r, c], B[r, c], E[r, c]], terms)) for c in range(3)] for r in range(3)]
        R = []
        for i in range(3):
            for c in range(3):
                if parent is None:
                    R.append(D[i][c])
                else:
                    R.append(" + ".join(f"{parent[0]}[{3 * i + k}] * ({D[k][c]})" for k in range(3) if D[k][c] != "0") or "0")
        defs.append(f"{Rn} = [" + ", ".join(f"'{e}'" for e in R) + "]")
        defs.append(f"{on} = [" + ", ".join(f"'{e}'" for e in o) + "]")
        done[link] = (Rn, on)
        return done[link]

    bodies = []
    for ln, l in links.items():
        inert = l.find("inertial")
        if inert is None or ln not in by_child:
            continue
        f = frame(ln)
        m = float(inert.find("mass").get("value"))
        c = vec(inert.find("origin"), "xyz", "0 0 0")
        params.append(f'm_{ln} = {{ value = {num(m)}, unit = "kg", source = "{os.path.basename(args.urdf)}: link {ln} mass" }}')
        for ax, val in zip("xyz", c):
            params.append(f'c_{ln}_{ax} = {{ value = {num(val)}, unit = "m", source = "{os.path.basename(args.urdf)}: link {ln} centre of mass {ax}" }}')
        pos = [f"{f[1]}[{i}] + " + " + ".join(f"{f[0]}[{3 * i + k}] * c_{ln}_{'xyz'[k]}" for k in range(3)) for i in range(3)]
        bodies.append((ln, pos))
    ft = frame(tip)
    g = [float(x) for x in args.gravity.split(",")]
    params.append(f'grav_x = {{ value = {num(g[0])}, unit = "m/s^2", source = "gravity" }}')
    params.append(f'grav_y = {{ value = {num(g[1])}, unit = "m/s^2", source = "gravity" }}')
    params.append(f'grav_z = {{ value = {num(g[2])}, unit = "m/s^2", source = "gravity" }}')
    params.append('kw = { value = 1000.0, unit = "N/m", source = "placeholder: the dummy deflection w" }')
    params.append('psi = { value = 100.0, unit = "N*m/V", source = "placeholder (the peer compares the model only)" }')
    params.append('omega = { value = 2.0, unit = "V*s/rad", source = "placeholder" }')
    n = len(movers)
    out = [
        f"# Generated by benches/peer/urdf_point_spec.py from {os.path.basename(args.urdf)}: every link a point mass",
        "# at its centre of mass (inertia tensors dropped), rigid. For pinocchio_peer.py --point-masses.",
        "", "[model]", f'name = "{name}_points"', f'title = "{name} as point masses (generated)"', "",
        "[coordinates]", "joints = [" + ", ".join(f'"{qname[j.get("name")]}"' for j in movers) + "]",
        'deflections = ["w"]', "", "[parameters]", *params, "", "[definitions]", *defs, "",
        "[kinematics]", "tip = [" + ", ".join(f"'{ft[1]}[{i}]" + (" + w'" if i == 0 else "'") for i in range(3)) + "]", "",
    ]
    bodies[-1][1][0] += " + w"  # the dummy deflection moves the last body along world x
    for ln, pos in bodies:
        out += ["[[bodies]]", f'name = "{ln}"', f"mass = 'm_{ln}'", "position = [" + ", ".join(f"'{p}'" for p in pos) + "]", ""]
    out += ["[energy]", "elastic = '0.5 * kw * pow(w, 2)'", "gravity = ['grav_x', 'grav_y', 'grav_z']", "",
            "[actuators]", "psi = [" + ", ".join(["'psi'"] * n) + "]", "omega = [" + ", ".join(["'omega'"] * n) + "]", "",
            "[controller]", 'Ts = { value = 0.005, unit = "s", source = "placeholder" }', "scale = 'kw'", "poles = [[0.9, 0.1]]", "KP = [" + ", ".join(["5.0"] * n) + "]",
            "KI = [" + ", ".join(["10.0"] * n) + "]", ""]
    print("\n".join(out))


if __name__ == "__main__":
    main()
