#!/usr/bin/env python3
"""flebot import-urdf / export-urdf against Pinocchio, in one command (issue 16; run by CI).

1. Each fixture of benches/peer/urdf is imported with `flebot import-urdf` (planar2 with
   `--armature 0.2,0.05`, its rotor inertias; arm3 also with `--flexible a2=...`, which must not
   change anything at e = 0) and compared with Pinocchio on the URDF itself by
   `pinocchio_peer.py --compare-spec` (M, h, g, tip J and p at random q, v; e = 0).
2. `flebot export-urdf models/flebot2_chain.toml` (deflections locked) is loaded into Pinocchio
   with the rotors as armature and the gravity the export's comments give, and compared with
   `flebot eval --spec models/flebot2_chain.toml` at e = 0 the same way.

3. Two comparisons that must FAIL, so that a comparison that cannot fail is noticed: planar2
   imported without its rotor inertias against Pinocchio with them, and arm3 imported with
   gravity 9.8 against Pinocchio's 9.81.

Exit status 1 when any comparison fails its tolerance (or a must-fail one passes) (1e-10, normwise relative), with the
worst figures per quantity on stderr; --json FILE writes them all.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
PEER = os.path.join(HERE, "pinocchio_peer.py")
URDF = os.path.join(HERE, "urdf")


def run(cmd):
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    if res.returncode != 0:
        raise SystemExit(f"failed ({res.returncode}): {' '.join(cmd)}\n{res.stdout}\n{res.stderr}")
    return res


def compare(flebot, urdf, spec, n, tol, extra, out):
    cmd = [sys.executable, PEER, urdf, "--compare-spec", spec, "--flebot", flebot, "--n", str(n),
           "--tol", repr(tol), "--json", out] + extra
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    if res.returncode not in (0, 1) or not os.path.exists(out):
        raise SystemExit(f"peer failed ({res.returncode}): {' '.join(cmd)}\n{res.stderr}")
    with open(out) as f:
        c = json.load(f)["compare"]
    return {k: w["rel"] for k, w in c["worst"].items()}, c["pass"]


def exported_extras(urdf):
    """--armature, --gravity and --tip from export-urdf's comments."""
    with open(urdf) as f:
        text = f.read()
    extra = []
    m = re.search(r'flebot rotors .*armature="([^"]*)"', text)
    if m:
        extra += ["--armature", ",".join(m.group(1).split())]
    m = re.search(r'flebot gravity .*gravity="([^"]*)"', text)
    if m:
        extra += ["--gravity", ",".join(m.group(1).split())]
    m = re.search(r'flebot tip .*link="([^"]*)"', text)
    if m:
        extra += ["--tip", m.group(1)]
    return extra


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flebot", default=os.environ.get("FLEBOT", os.path.join(REPO, "target", "release", "flebot")),
                    help="flebot binary ($FLEBOT, else target/release/flebot of this checkout)")
    ap.add_argument("--n", type=int, default=20, help="random samples per comparison (20)")
    ap.add_argument("--n-real", type=int, default=5, help="random samples for the real robots (5)")
    ap.add_argument("--tol", type=float, default=1e-10, help="worst relative difference allowed (1e-10)")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    flebot = os.path.abspath(args.flebot)
    cases = [  # (name, URDF, import flags, peer flags, must pass)
        ("arm6", "arm6.urdf", [], [], True),
        ("arm3", "arm3.urdf", [], [], True),
        ("arm3 --flexible a2 (e = 0)", "arm3.urdf", ["--flexible", "a2=20,30,15"], [], True),
        ("planar2 --armature", "planar2.urdf", ["--armature", "0.2,0.05"], ["--armature", "0.2,0.05"], True),
        ("planar2 without its armature (must fail)", "planar2.urdf", [], ["--armature", "0.2,0.05"], False),
        ("arm3 with gravity 9.8 (must fail)", "arm3.urdf", ["--gravity", "0,0,-9.8"], [], False),
        # The real robots (benches/peer/urdf/LICENSES.md), imported as a user would: the default
        # tip, the Panda's fingers locked (its mimic finger with them); fewer samples (each
        # `flebot eval --spec` derives the 6- or 7-joint model anew).
        ("ur5", "ur5.urdf", [], ["--tip", "ee_link"], True, args.n_real),
        ("panda --lock panda_finger_joint1", "panda.urdf", ["--lock", "panda_finger_joint1"],
         ["--tip", "panda_hand_tcp", "--lock", "panda_finger_joint1", "--lock", "panda_finger_joint2"], True, args.n_real),
        ("iiwa", "iiwa.urdf", [], [], True, args.n_real),
    ]
    results, ok = [], True
    with tempfile.TemporaryDirectory(prefix="flebot-urdf-") as tmp:
        for i, (name, urdf, flags, peer, must, *n) in enumerate(cases):
            urdf = os.path.join(URDF, urdf)
            spec = os.path.join(tmp, f"case{i}.toml")
            run([flebot, "import-urdf", urdf, "-o", spec] + flags)
            run([flebot, "check", spec])
            worst, passed = compare(flebot, urdf, spec, n[0] if n else args.n, args.tol, peer, spec + ".cmp.json")
            results.append({"case": f"import-urdf {name}", "worst": worst, "pass": passed, "expected": must})
            ok &= passed == must
        chain = os.path.join(REPO, "models", "flebot2_chain.toml")
        exported = os.path.join(tmp, "flebot2_chain.urdf")
        run([flebot, "export-urdf", chain, "-o", exported])
        worst, passed = compare(flebot, exported, chain, args.n, args.tol, exported_extras(exported),
                                exported + ".cmp.json")
        results.append({"case": "export-urdf flebot2_chain (e = 0) vs flebot eval", "worst": worst, "pass": passed,
                        "expected": True})
        ok &= passed
    for r in results:
        figs = ", ".join(f"{k} {v:.1e}" for k, v in r["worst"].items())
        verdict = ("PASS" if r["pass"] else "FAIL") if r["expected"] else ("fails as it must" if not r["pass"] else "PASSES BUT MUST FAIL")
        print(f"{verdict} {r['case']}: {figs}", file=sys.stderr)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"tol": args.tol, "n": args.n, "results": results}, f, indent=1)
            f.write("\n")
    print(f"{'all as expected' if ok else 'MISMATCH'} at tol {args.tol:g} over {args.n} samples each", file=sys.stderr)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
