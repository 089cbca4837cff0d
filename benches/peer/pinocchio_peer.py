#!/usr/bin/env python3
"""Peer check of flebot's rigid dynamics against Pinocchio (issue 16).

For a URDF, at N seeded random configurations q and velocities v, Pinocchio gives
  M  = pin.crba (symmetrised from its upper triangle, armature on the diagonal),
  h  = pin.nonLinearEffects - pin.computeGeneralizedGravity   (Coriolis/centrifugal, C(q,v) v),
  g  = pin.computeGeneralizedGravity                          (dV/dq, on the left-hand side),
  J  = rows 0..2 of pin.getFrameJacobian(tip, LOCAL_WORLD_ALIGNED)   (d p_tip / dq),
  p  = the tip frame's position in the world,
so that M qdd + h + g = tau. JSON goes to stdout (or --json FILE).

--compare-spec SPEC runs `flebot eval --spec SPEC --theta ... --theta-dot ... --json` at the same
points (theta = sign * q + offset, theta_dot = sign * v) and compares flebot's M11, h1, g1,
J_theta, p (e = 0) with the Pinocchio values mapped onto theta; exit status 1 when a worst
relative difference exceeds --tol.

--selftest checks the script's own pieces on the fixtures in benches/peer/urdf (or on the
URDFs given): the URDF inertias, M symmetric positive definite and equal to the kinetic energy,
h(v = 0) = 0, h quadratic in v and equal to the Christoffel form of finite differences of M,
g equal to finite differences of pin.computePotentialEnergy, J equal to finite differences of
the tip position.
"""

import argparse
import glob
import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
FIXTURES = [os.path.join(HERE, "urdf", f) for f in ("planar2.urdf", "arm3.urdf", "arm6.urdf")]
AXES = {"x": 0, "y": 1, "z": 2}


# ----------------------------------------------------------------------------- model


def parse_floats(text, n=None, what="value"):
    vals = [float(t) for t in text.split(",") if t.strip() != ""]
    if n is not None and len(vals) != n:
        raise SystemExit(f"{what}: expected {n} comma-separated numbers, got {len(vals)}")
    return vals


def parse_locks(items):
    """--lock JOINT[=VALUE] (repeatable): [(joint, value)], value 0 when left out."""
    out = []
    for item in items or []:
        name, _, value = item.partition("=")
        out.append((name.strip(), float(value) if value.strip() else 0.0))
    return out


def load(urdf, gravity=(0.0, 0.0, -9.81), armature=None, tip=None, point_masses=False, lock=()):
    """Pinocchio model and data, gravity and armature set, and the tip frame id. With
    point_masses, every joint's body keeps its mass and centre of mass and loses its rotational
    inertia (exact when one massive link rides on each joint, as in the fixtures). With lock,
    [(joint, value)], those joints are made rigid at their values (pin.buildReducedModel: their
    bodies' inertias are appended to the parent's, the frames kept)."""
    model = pin.buildModelFromUrdf(urdf)
    if lock:
        q_ref = pin.neutral(model)
        ids = []
        for name, value in lock:
            if not model.existJointName(name):
                raise SystemExit(f"--lock: no joint {name!r} in {urdf}")
            jid = model.getJointId(name)
            q_ref[model.joints[jid].idx_q] = value
            ids.append(jid)
        model = pin.buildReducedModel(model, ids, q_ref)
    if point_masses:
        for i in range(1, model.njoints):
            I = model.inertias[i]
            model.inertias[i] = pin.Inertia(I.mass, I.lever.copy(), np.zeros((3, 3)))
    model.gravity.linear = np.array(gravity, dtype=float)
    if armature is not None:
        if len(armature) != model.nv:
            raise SystemExit(f"--armature: {model.nv} values needed, got {len(armature)}")
        model.armature = np.array(armature, dtype=float)
    if tip is None:
        # the last link of the URDF's tree order: the last BODY frame
        bodies = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
        tip_id = bodies[-1]
    else:
        if not model.existFrame(tip):
            raise SystemExit(f"--tip: no frame {tip!r} in {urdf}")
        tip_id = model.getFrameId(tip)
    return model, model.createData(), tip_id


def quantities(model, data, tip_id, q, v):
    """M, h, g, J (position rows), p at (q, v)."""
    M = pin.crba(model, data, q).copy()
    M = np.triu(M) + np.triu(M, 1).T  # crba's guaranteed part is the upper triangle
    nle = pin.nonLinearEffects(model, data, q, v).copy()
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    h = nle - g
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, tip_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3, :].copy()
    p = data.oMf[tip_id].translation.copy()
    return {"M": M, "h": h, "g": g, "J": J, "p": p}


def tip_position(model, data, tip_id, q):
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[tip_id].translation.copy()


def samples(model, n, seed):
    """n seeded (q, v): q uniform within the joint limits (within [-pi, pi] where the URDF gives
    none), v uniform within +-velocity limit (+-1 rad/s where none)."""
    rng = np.random.default_rng(seed)
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    bad = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi <= lo)
    lo[bad], hi[bad] = -math.pi, math.pi
    vmax = np.array(model.velocityLimit, dtype=float)
    vmax[~np.isfinite(vmax) | (vmax <= 0)] = 1.0
    out = []
    for _ in range(n):
        q = rng.uniform(lo, hi)
        v = rng.uniform(-vmax, vmax)
        out.append((q, v))
    return out


def tolist(x):
    return np.asarray(x).tolist()


# ----------------------------------------------------------------------------- compare


def run_flebot(flebot, spec, theta, theta_dot):
    cmd = [flebot, "eval", "--spec", spec,
           "--theta", ",".join(repr(float(t)) for t in theta),
           "--theta-dot", ",".join(repr(float(t)) for t in theta_dot), "--json"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"flebot eval failed ({res.returncode}): {' '.join(cmd)}\n{res.stderr}")
    return json.loads(res.stdout)


def rel_diff(a, b, floor=1e-12):
    """max |a - b| / max(max |b|, floor): normwise (max-norm) relative difference."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise SystemExit(f"shape mismatch: flebot {a.shape} vs Pinocchio {b.shape}")
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), floor)), float(np.max(np.abs(a - b)))


def compare(args, model, data, tip_id, pts):
    spec = os.path.abspath(args.compare_spec)
    n = model.nv
    sign = np.array(parse_floats(args.theta_sign, n, "--theta-sign") if args.theta_sign else [1.0] * n)
    if not np.all(np.abs(sign) == 1.0):
        raise SystemExit("--theta-sign: each entry is 1 or -1")
    offset = np.array(parse_floats(args.theta_offset, n, "--theta-offset") if args.theta_offset else [0.0] * n)
    rows = None
    if args.tip_rows:
        rows = [AXES[t] if t in AXES else int(t) for t in args.tip_rows.split(",")]
    S = np.diag(sign)
    worst = {k: {"rel": 0.0, "abs": 0.0, "sample": None} for k in ("M", "h", "g", "J", "p")}
    for i, (q, v) in enumerate(pts):
        ours = quantities(model, data, tip_id, q, v)
        fl = run_flebot(args.flebot, spec, sign * q + offset, sign * v)
        if rows is None:
            dim = len(fl["p"])
            if dim != 3:
                raise SystemExit(f"the spec's tip has {dim} coordinates: say which world axes they are (--tip-rows, e.g. x,z)")
            rows = [0, 1, 2]
        mapped = {  # Pinocchio's values in flebot's coordinates theta = S q + offset
            "M": S @ ours["M"] @ S,
            "h": S @ ours["h"],
            "g": S @ ours["g"],
            "J": ours["J"][rows, :] @ S,
            "p": ours["p"][rows],
        }
        theirs = {"M": fl["M11"], "h": fl["h1"], "g": fl["g1"], "J": fl["J_theta"], "p": fl["p"]}
        for k in worst:
            r, a = rel_diff(theirs[k], mapped[k])
            if r >= worst[k]["rel"]:
                worst[k] = {"rel": r, "abs": a, "sample": i}
    ok = all(w["rel"] <= args.tol for w in worst.values())
    return {"spec": args.compare_spec, "flebot": args.flebot, "theta_sign": tolist(sign),
            "theta_offset": tolist(offset), "tip_rows": rows, "tol": args.tol,
            "worst": worst, "pass": ok}


# ----------------------------------------------------------------------------- selftest


def urdf_inertia_checks(urdf):
    """Every inertial: mass > 0, the tensor zero (a point mass) or positive definite with the
    triangle inequality on its principal moments. Returns (messages of failures, total mass)."""
    fails, total = [], 0.0
    for link in ET.parse(urdf).getroot().iter("link"):
        inert = link.find("inertial")
        if inert is None:
            continue
        m = float(inert.find("mass").get("value"))
        total += m
        t = inert.find("inertia")
        I = np.array([[float(t.get("ixx")), float(t.get("ixy")), float(t.get("ixz"))],
                      [float(t.get("ixy")), float(t.get("iyy")), float(t.get("iyz"))],
                      [float(t.get("ixz")), float(t.get("iyz")), float(t.get("izz"))]])
        name = link.get("name")
        if m <= 0:
            fails.append(f"{name}: mass {m} <= 0")
        if np.all(I == 0):
            continue
        ev = np.linalg.eigvalsh(I)
        if ev[0] <= 0:
            fails.append(f"{name}: inertia not positive definite (eigenvalues {ev})")
        if ev[0] + ev[1] < ev[2] * (1 - 1e-9):
            fails.append(f"{name}: triangle inequality violated (eigenvalues {ev})")
    return fails, total


def rpy_matrix(r, p, y):
    """URDF rpy: fixed axes x, y, z in that order, R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def axis_angle(a, t):
    """Rotation by t about the unit axis a (Rodrigues)."""
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(t) * K + (1 - math.cos(t)) * K @ K


def vec(el, attr, default):
    return np.array([float(x) for x in el.get(attr, default).split()]) if el is not None else np.array([float(x) for x in default.split()])


def own_model(urdf, q, gravity, armature, tip):
    """The importer's recipe, written independently of Pinocchio, for revolute/fixed trees:
    frame of a child link = frame of the parent * Trans(origin xyz) * Rot(origin rpy) * Rot(axis, q);
    body b: mass m, com c = R_link c_local + o_link, tensor R_link R_rpy I R_rpy^T R_link^T;
    M = sum_b m Jv^T Jv + Jw^T I_world Jw + diag(armature), g = -sum_b m Jv^T gravity,
    J = d p_tip / dq with column a_i x (p - o_i) for every revolute ancestor i."""
    root = ET.parse(urdf).getroot()
    joints = {j.find("child").get("link"): j for j in root.iter("joint")}
    links = {l.get("name"): l for l in root.iter("link")}
    order = [j.get("name") for j in root.iter("joint") if j.get("type") != "fixed"]
    qi = {name: k for k, name in enumerate(order)}
    frames = {}  # link -> (R, o, list of (joint index, world axis, world point))

    def frame(link):
        if link in frames:
            return frames[link]
        if link not in joints:
            frames[link] = (np.eye(3), np.zeros(3), [])
            return frames[link]
        j = joints[link]
        Rp, op, anc = frame(j.find("parent").get("link"))
        org = j.find("origin")
        xyz, rpy = vec(org, "xyz", "0 0 0"), vec(org, "rpy", "0 0 0")
        R = Rp @ rpy_matrix(*rpy)
        o = op + Rp @ xyz
        anc = list(anc)
        if j.get("type") in ("revolute", "continuous"):
            a = vec(j.find("axis"), "xyz", "1 0 0")
            a = a / np.linalg.norm(a)
            anc.append((qi[j.get("name")], R @ a, o.copy()))
            R = R @ axis_angle(a, q[qi[j.get("name")]])
        elif j.get("type") != "fixed":
            raise SystemExit(f"own_model: joint type {j.get('type')} not handled")
        frames[link] = (R, o, anc)
        return frames[link]

    n = len(order)
    M = np.diag(np.array(armature if armature is not None else np.zeros(n), dtype=float))
    g = np.zeros(n)
    for name, l in links.items():
        inert = l.find("inertial")
        if inert is None or name not in joints:  # no mass, or the root (fixed to the world)
            continue
        R, o, anc = frame(name)
        m = float(inert.find("mass").get("value"))
        org = inert.find("origin")
        c = o + R @ vec(org, "xyz", "0 0 0")
        Ri = R @ rpy_matrix(*vec(org, "rpy", "0 0 0"))
        t = inert.find("inertia")
        I = np.array([[float(t.get("ixx")), float(t.get("ixy")), float(t.get("ixz"))],
                      [float(t.get("ixy")), float(t.get("iyy")), float(t.get("iyz"))],
                      [float(t.get("ixz")), float(t.get("iyz")), float(t.get("izz"))]])
        Jv, Jw = np.zeros((3, n)), np.zeros((3, n))
        for k, a, p in anc:
            Jv[:, k] = np.cross(a, c - p)
            Jw[:, k] = a
        M += m * Jv.T @ Jv + Jw.T @ (Ri @ I @ Ri.T) @ Jw
        g -= m * Jv.T @ np.asarray(gravity, dtype=float)
    R, o, anc = frame(tip)
    J = np.zeros((3, n))
    for k, a, p in anc:
        J[:, k] = np.cross(a, o - p)
    return {"M": M, "g": g, "J": J, "p": o}


def christoffel_h(model, data, q, v, eps=1e-6):
    """h_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) v_j v_k with central differences of crba."""
    n = model.nv
    dM = np.zeros((n, n, n))  # dM[:, :, k] = dM/dq_k
    for k in range(n):
        dq = np.zeros(n)
        dq[k] = eps
        Mp = pin.crba(model, data, pin.integrate(model, q, dq)).copy()
        Mm = pin.crba(model, data, pin.integrate(model, q, -dq)).copy()
        Mp, Mm = np.triu(Mp) + np.triu(Mp, 1).T, np.triu(Mm) + np.triu(Mm, 1).T
        dM[:, :, k] = (Mp - Mm) / (2 * eps)
    return np.einsum("ijk,j,k->i", dM, v, v) - 0.5 * np.einsum("jki,j,k->i", dM, v, v)


def selftest(urdfs, n, seed):
    fails = []
    report = []

    def check(name, value, tol):
        ok = value <= tol
        report.append((name, value, tol, ok))
        if not ok:
            fails.append(name)

    for urdf in urdfs:
        base = os.path.basename(urdf)
        bad, total = urdf_inertia_checks(urdf)
        for b in bad:
            fails.append(f"{base}: {b}")
            report.append((f"{base}: {b}", float("nan"), 0.0, False))
        probe = pin.buildModelFromUrdf(urdf)
        check(f"{base}: total mass (URDF vs Pinocchio)", abs(total - sum(i.mass for i in probe.inertias)), 1e-12)
        rng = np.random.default_rng(seed + 1000)
        for grav in ([0.0, 0.0, -9.81], list(rng.normal(size=3) * 5.0)):
            arm = list(rng.uniform(0.0, 0.3, probe.nv))
            model, data, tip_id = load(urdf, grav, arm)
            tag = f"{base} g=({grav[0]:.2f},{grav[1]:.2f},{grav[2]:.2f})"
            model0 = model.copy()  # the same arm without armature: for the kinetic energy
            model0.armature = np.zeros(model.nv)
            data0 = model0.createData()
            w = {k: 0.0 for k in ("Msym", "Mpd", "KE", "h0", "hquad", "hchr", "g", "J", "arm", "own")}
            for q, v in samples(model, n, seed):
                Q = quantities(model, data, tip_id, q, v)
                Mraw = pin.crba(model, data, q).copy()
                w["Msym"] = max(w["Msym"], float(np.max(np.abs(Mraw - Mraw.T))) / float(np.max(np.abs(Mraw))))
                ev = np.linalg.eigvalsh(Q["M"])
                w["Mpd"] = max(w["Mpd"], 1.0 if ev[0] <= 0 else 0.0)
                ke = pin.computeKineticEnergy(model0, data0, q, v) + 0.5 * float(np.dot(arm, v * v))
                w["KE"] = max(w["KE"], abs(0.5 * v @ Q["M"] @ v - ke) / max(ke, 1e-300))
                # armature enters M as diag(armature) exactly
                M0 = pin.crba(model0, data0, q).copy()
                M0 = np.triu(M0) + np.triu(M0, 1).T
                w["arm"] = max(w["arm"], float(np.max(np.abs(Q["M"] - M0 - np.diag(arm)))) / float(np.max(np.abs(Q["M"]))))
                # the importer's recipe (URDF conventions written out, no Pinocchio) = Pinocchio
                mine = own_model(urdf, q, grav, arm, model.frames[tip_id].name)
                w["own"] = max(w["own"], max(rel_diff(mine[k], Q[k])[0] for k in ("M", "g", "J", "p")))
                h0 = quantities(model, data, tip_id, q, np.zeros(model.nv))["h"]
                w["h0"] = max(w["h0"], float(np.max(np.abs(h0))))
                h2 = quantities(model, data, tip_id, q, 2.0 * v)["h"]
                scale = max(float(np.max(np.abs(Q["h"]))), 1e-300)
                w["hquad"] = max(w["hquad"], float(np.max(np.abs(h2 - 4.0 * Q["h"]))) / (4.0 * scale))
                hc = christoffel_h(model, data, q, v)
                w["hchr"] = max(w["hchr"], float(np.max(np.abs(hc - Q["h"]))) / scale)
                # g = dV/dq, V = pin.computePotentialEnergy (gravity potential), central differences
                eps = 1e-6
                gfd = np.zeros(model.nv)
                Jfd = np.zeros((3, model.nv))
                for k in range(model.nv):
                    dq = np.zeros(model.nv)
                    dq[k] = eps
                    qp, qm = pin.integrate(model, q, dq), pin.integrate(model, q, -dq)
                    gfd[k] = (pin.computePotentialEnergy(model, data, qp) - pin.computePotentialEnergy(model, data, qm)) / (2 * eps)
                    Jfd[:, k] = (tip_position(model, data, tip_id, qp) - tip_position(model, data, tip_id, qm)) / (2 * eps)
                w["g"] = max(w["g"], float(np.max(np.abs(gfd - Q["g"]))) / max(float(np.max(np.abs(Q["g"]))), 1e-300))
                w["J"] = max(w["J"], float(np.max(np.abs(Jfd - Q["J"]))) / float(np.max(np.abs(Q["J"]))))
            check(f"{tag}: M symmetric (crba, rel)", w["Msym"], 1e-14)
            check(f"{tag}: M positive definite (1 = failed)", w["Mpd"], 0.0)
            check(f"{tag}: 1/2 v'Mv = kinetic energy (+ armature, rel)", w["KE"], 1e-12)
            check(f"{tag}: M = M(armature 0) + diag(armature) (rel)", w["arm"], 1e-13)
            check(f"{tag}: own URDF recipe = Pinocchio: M, g, J, p (rel)", w["own"], 1e-12)
            check(f"{tag}: h(v=0) = 0 (abs)", w["h0"], 1e-12)
            check(f"{tag}: h(2v) = 4 h(v) (rel)", w["hquad"], 1e-12)
            check(f"{tag}: h = Christoffel(FD of M) (rel)", w["hchr"], 1e-7)
            check(f"{tag}: g = dV/dq by FD (rel)", w["g"], 1e-7)
            check(f"{tag}: J = dp/dq by FD (rel)", w["J"], 1e-7)

    # the stored reference numbers (urdf/NAME.pinocchio.json) are what this script computes now
    # (every reference file of urdf/, whichever URDF, tip and locks it was made with)
    for ref_path in sorted(glob.glob(os.path.join(HERE, "urdf", "*.pinocchio.json"))):
        with open(ref_path) as f:
            ref = json.load(f)
        urdf = os.path.join(REPO, ref["urdf"])
        model, data, tip_id = load(urdf, ref["gravity"], ref["armature"], ref["tip"], ref.get("point_masses", False),
                                   [tuple(x) for x in ref.get("lock", [])])
        worst = 0.0
        pts = samples(model, len(ref["samples"]), ref["seed"])
        for (q, v), s in zip(pts, ref["samples"]):
            worst = max(worst, rel_diff(q, s["q"])[0], rel_diff(v, s["v"])[0])
            Q = quantities(model, data, tip_id, q, v)
            worst = max([worst] + [rel_diff(Q[k], s[k])[0] for k in ("M", "h", "g", "J", "p")])
        check(f"{os.path.basename(ref_path)}: regenerated = stored (rel)", worst, 1e-13)
    width = max(len(r[0]) for r in report)
    for name, value, tol, ok in report:
        print(f"{'ok  ' if ok else 'FAIL'} {name:<{width}}  {value:.3e}  (tol {tol:.0e})")
    print(f"selftest: {len(report) - len(fails)} of {len(report)} checks passed")
    return not fails


# ----------------------------------------------------------------------------- main


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("urdf", nargs="*", help="URDF file (one; several or none with --selftest)")
    ap.add_argument("--n", type=int, default=20, help="number of random (q, v) samples (20)")
    ap.add_argument("--seed", type=int, default=16, help="random seed (16)")
    ap.add_argument("--gravity", default="0,0,-9.81", help="gravity vector x,y,z in m/s^2 (0,0,-9.81)")
    ap.add_argument("--armature", help="rotor inertias a1,...,an added to M's diagonal (model.armature)")
    ap.add_argument("--tip", help="tip frame name (default: the URDF's last link)")
    ap.add_argument("--point-masses", action="store_true",
                    help="drop the links' rotational inertia (keep mass, centre of mass): for specs of urdf_point_spec.py")
    ap.add_argument("--lock", action="append", metavar="JOINT[=VALUE]",
                    help="make a joint rigid at VALUE (0 when left out), as flebot import-urdf --lock; repeatable")
    ap.add_argument("--json", help="write the JSON here instead of stdout")
    ap.add_argument("--compare-spec", help="compare with `flebot eval --spec SPEC` at the same points")
    ap.add_argument("--flebot", default=os.environ.get("FLEBOT", os.path.join(REPO, "target", "release", "flebot")),
                    help="flebot binary ($FLEBOT, else target/release/flebot of this checkout)")
    ap.add_argument("--theta-sign", help="theta = sign*q + offset: signs (+-1) per joint (all 1)")
    ap.add_argument("--theta-offset", help="theta = sign*q + offset: offsets per joint in rad (all 0)")
    ap.add_argument("--tip-rows", help="which world axes the spec's tip coordinates are, e.g. x,z (x,y,z)")
    ap.add_argument("--tol", type=float, default=1e-10, help="worst relative difference allowed (1e-10)")
    ap.add_argument("--selftest", action="store_true", help="check this script's pieces")
    args = ap.parse_args()

    if args.selftest:
        ok = selftest(args.urdf or FIXTURES, min(args.n, 5), args.seed)
        sys.exit(0 if ok else 1)
    if len(args.urdf) != 1:
        ap.error("give one URDF")
    urdf = args.urdf[0]
    gravity = parse_floats(args.gravity, 3, "--gravity")
    armature = parse_floats(args.armature, None, "--armature") if args.armature else None
    lock = parse_locks(args.lock)
    model, data, tip_id = load(urdf, gravity, armature, args.tip, args.point_masses, lock)
    pts = samples(model, args.n, args.seed)
    out = {
        "urdf": os.path.relpath(os.path.abspath(urdf), REPO),
        "pinocchio": pin.__version__,
        "joints": [model.names[i] for i in range(1, model.njoints)],
        "tip": model.frames[tip_id].name,
        "gravity": gravity,
        "armature": tolist(model.armature),
        "point_masses": args.point_masses,
        **({"lock": lock} if lock else {}),
        "seed": args.seed,
        "samples": [],
    }
    for q, v in pts:
        Q = quantities(model, data, tip_id, q, v)
        out["samples"].append({"q": tolist(q), "v": tolist(v), **{k: tolist(x) for k, x in Q.items()}})
    status = 0
    if args.compare_spec:
        out["compare"] = compare(args, model, data, tip_id, pts)
        c = out["compare"]
        for k, w in c["worst"].items():
            print(f"{k}: worst relative difference {w['rel']:.3e} (abs {w['abs']:.3e}, sample {w['sample']})", file=sys.stderr)
        print(f"{'PASS' if c['pass'] else 'FAIL'} at tol {args.tol:g} over {args.n} samples", file=sys.stderr)
        status = 0 if c["pass"] else 1
    text = json.dumps(out, indent=1)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    else:
        print(text)
    sys.exit(status)


if __name__ == "__main__":
    main()
