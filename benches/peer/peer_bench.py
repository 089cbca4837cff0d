#!/usr/bin/env python3
"""flebot's generated code against Pinocchio 4.1.0, timed on the same states, for every arm in
one run (issue 25's table). A measurement, minutes long: not run by `cargo test` or `.ci/run`.

    python3 benches/peer/peer_bench.py --flebot-root PATH [--flebot-bin BIN] [--arms arm6,ur5,panda,iiwa]

1. A venv (WORK/venv) with the `libpinocchio` 4.1.0 wheel, Eigen (`cmeel-eigen` 3.4.1) and the
   urdfdom headers; `pinocchio_bench.cpp` compiled against their headers and libraries at
   -O3 -march=native (every Pinocchio algorithm instantiated in that file, with those flags).
2. For each arm, 256 seeded random states (q within the URDF's joint limits, v within +-its
   velocity limits, tau within +-its effort limits; seed 25), written to one file both sides
   read.
3. The flebot side: for each arm a crate made exactly as README "Your own arm" shows (the spec,
   `build.rs` calling `flebot_codegen::compile_spec`, `flebot-runtime` and `flebot-codegen` by
   path from --flebot-root, README's `[profile.release.build-override]` line, `cargo build
   --release`), its `main.rs` `flebot_side/main.rs`. The
   crates share one target directory, warmed first by a crate of examples/own-arm's spec, so
   that an arm's build time is its build script, its codegen and its own compilation.
4. Both sides time their functions (minimum over 9 rounds of the mean over the 256 states; the
   two programs run --repeat times, alternating, and the least of each function is kept) and
   print the values at the first state, which must agree (1e-9, normwise relative) or the run
   fails: both sides computed the same arm on the same states.
5. `flebot codegen --stats --spec` of --flebot-root's flebot (built into WORK, or --flebot-bin)
   gives the op counts per function and the codegen time (the least of 3 runs).

The specs are this checkout's models/ (the importer's output, identical data for any flebot
that reads the spec format); --flebot-root is the flebot whose generator and runtime are
measured, so another branch can be measured with the same specs and states. Prints the ratio
table (ratio > 1: flebot faster) and the build figures; --json FILE writes everything.
"""

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
URDF = os.path.join(HERE, "urdf")

# name: (URDF, spec, Pinocchio's tip frame, joints to lock on Pinocchio's side)
ARMS = {
    "arm6": ("arm6.urdf", "models/arm6.toml", "tool", []),
    "ur5": ("ur5.urdf", "models/ur5.toml", "ee_link", []),
    "panda": ("panda.urdf", "models/panda.toml", "panda_hand_tcp", ["panda_finger_joint1=0", "panda_finger_joint2=0"]),
    "iiwa": ("iiwa.urdf", "models/iiwa.toml", "lbr_iiwa_link_7", []),
}

PAIRS = [  # (column, flebot function, Pinocchio function)
    ("M", "mass_matrix", "crba"),
    ("h", "coriolis", "nonLinearEffects"),
    ("g", "gravity", "computeGeneralizedGravity"),
    ("forward dynamics", "forward_dynamics", "aba"),
    ("tip J", "jacobians", "computeFrameJacobian"),
    ("tip p", "tip_position", "forwardKinematics"),
]

# pin: Pinocchio's Python module (the same build as libpinocchio) parses the URDF and locks
# joints; the C++ side is compiled from libpinocchio's headers with Eigen from cmeel-eigen.
PIN_PACKAGES = ["pin==4.1.0", "libpinocchio==4.1.0", "cmeel-eigen==3.4.1", "numpy"]

# What the wheel's CMake config gives its users, but PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
# (so that every algorithm is instantiated in pinocchio_bench.cpp, at -O3 -march=native).
CXX_DEFINES = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
               "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def run(cmd, **kw):
    res = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if res.returncode != 0:
        raise SystemExit(f"failed ({res.returncode}): {' '.join(cmd)}\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}")
    return res


def venv(work):
    """The venv with the Pinocchio wheel: its python and its cmeel prefix."""
    py = os.path.join(work, "venv", "bin", "python")
    if not os.path.exists(py):
        run([sys.executable, "-m", "venv", os.path.join(work, "venv")])
    run([py, "-m", "pip", "install", "-q"] + PIN_PACKAGES)
    site = run([py, "-c", "import site; print(site.getsitepackages()[0])"]).stdout.strip()
    return py, os.path.join(site, "cmeel.prefix")


def start_cpp(work, prefix):
    """Compile pinocchio_bench.cpp in the background (minutes: every algorithm is instantiated
    there) unless it is up to date: (the process or None, the executable)."""
    exe = os.path.join(work, "pinocchio_bench")
    src = os.path.join(HERE, "pinocchio_bench.cpp")
    if os.path.exists(exe) and os.path.getmtime(exe) > os.path.getmtime(src):
        return None, exe
    inc = os.path.join(prefix, "include")
    cmd = ["g++", "-O3", "-march=native", "-DNDEBUG", "-std=c++17"] + CXX_DEFINES + \
        [f"-I{inc}", f"-I{inc}/eigen3", src, "-o", exe]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True), exe


def wait_cpp(proc):
    if proc is None:
        return
    t = time.time()
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"pinocchio_bench.cpp does not compile:\n{err[-4000:]}")
    log(f"pinocchio_bench.cpp compiled (waited {time.time() - t:.0f} s)")


def model_text(path, urdf, tip, lock):
    """Pinocchio's model of the URDF (the joints of `lock`, "NAME=VALUE", removed by
    buildReducedModel) as numbers for pinocchio_bench.cpp (its MODEL format)."""
    import numpy as np
    import pinocchio as pin
    model = pin.buildModelFromUrdf(urdf)
    if lock:
        q_ref = pin.neutral(model)
        ids = []
        for item in lock:
            name, _, value = item.partition("=")
            jid = model.getJointId(name)
            q_ref[model.joints[jid].idx_q] = float(value or 0.0)
            ids.append(jid)
        model = pin.buildReducedModel(model, ids, q_ref)
    nums = lambda a: " ".join(repr(float(x)) for x in np.asarray(a).flatten())
    lines = [str(model.njoints - 1)]
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        short = {"JointModelRX": "RX", "JointModelRY": "RY", "JointModelRZ": "RZ",
                 "JointModelRevoluteUnaligned": "RU"}.get(kind)
        if short is None:
            raise SystemExit(f"{urdf}: joint {model.names[i]} is {kind}: not handled by pinocchio_bench.cpp")
        M, Y = model.jointPlacements[i], model.inertias[i]
        row = f"{short} {model.parents[i]} {nums(M.rotation)} {nums(M.translation)} {Y.mass!r} {nums(Y.lever)} {nums(Y.inertia)}"
        if short == "RU":
            row += " " + nums(model.joints[i].extract().axis)
        lines.append(row)
    f = model.frames[model.getFrameId(tip)]
    lines.append(f"TIP {f.parentJoint} {nums(f.placement.rotation)} {nums(f.placement.translation)}")
    with open(path, "w") as out:
        out.write("\n".join(lines) + "\n")


def limits(urdf, joints):
    """Per spec joint (the URDF joint of that identifier): (lower, upper, velocity, effort)."""
    out = {}
    for j in ET.parse(urdf).getroot().iter("joint"):
        ident = "".join(c if c.isalnum() else "_" for c in j.get("name"))
        lim = j.find("limit")
        get = (lambda k, d: float(lim.get(k)) if lim is not None and lim.get(k) is not None else d)
        lo, hi = get("lower", -math.pi), get("upper", math.pi)
        if not lo < hi:
            lo, hi = -math.pi, math.pi
        vel, eff = get("velocity", 1.0), get("effort", 1.0)
        out[ident] = (lo, hi, vel if vel > 0 else 1.0, eff if eff > 0 else 1.0)
    return [out[j] for j in joints]


def states(path, urdf, joints, n, seed):
    import numpy as np
    rng = np.random.default_rng(seed)
    lim = limits(urdf, joints)
    lo, hi = np.array([l[0] for l in lim]), np.array([l[1] for l in lim])
    vel, eff = np.array([l[2] for l in lim]), np.array([l[3] for l in lim])
    with open(path, "w") as f:
        f.write(f"{n} {len(joints)}\n")
        for _ in range(n):
            row = list(rng.uniform(lo, hi)) + list(rng.uniform(-vel, vel)) + list(rng.uniform(-eff, eff))
            f.write(" ".join(repr(float(x)) for x in row) + "\n")


def flebot_binary(args, work):
    if args.flebot_bin:
        return os.path.abspath(args.flebot_bin)
    target = os.path.join(work, "flebot-target")
    log(f"building flebot of {args.flebot_root} (release) into {target}")
    run(["cargo", "build", "--release", "--bin", "flebot", "--manifest-path",
         os.path.join(args.flebot_root, "Cargo.toml"), "--target-dir", target])
    return os.path.join(target, "release", "flebot")


def codegen_stats(flebot, spec):
    """Op counts per function and the least codegen time of 3 runs (ms)."""
    best, ops = float("inf"), {}
    for _ in range(3):
        res = run([flebot, "codegen", "--stats", "--spec", spec])
        for line in res.stderr.splitlines():
            m = re.match(r"^(\w+)\s+(\d+) ops", line)
            if m:
                ops[m.group(1)] = int(m.group(2))
            m = re.search(r"derived and emitted in ([\d.]+) ms", line)
            if m:
                best = min(best, float(m.group(1)))
    return ops, best


CARGO_TOML = """[package]
name = "{crate}"
version = "0.1.0"
edition = "2021"
publish = false

[dependencies]
flebot-runtime = {{ path = "{root}/runtime" }}

[build-dependencies]
flebot-codegen = {{ path = "{root}/codegen" }}

# Not a member of any workspace: a crate of its own, as a user's would be.
[workspace]
{profile}"""

BUILD_RS = """fn main() -> Result<(), flebot_codegen::Error> {
    flebot_codegen::compile_spec("arm.toml")
}
"""


def model_name(spec):
    import tomllib
    with open(spec, "rb") as f:
        return tomllib.load(f)["model"]["name"]


# README "Your own arm": the build script (flebot-codegen and its dependencies) optimised in a
# release build; `--build-override none` leaves it out (cargo's default, opt-level 0).
PROFILE = """
[profile.release.build-override]
opt-level = {level}
"""


def make_crate(work, crate, spec, root, build_override):
    d = os.path.join(work, "crates", crate)
    os.makedirs(os.path.join(d, "src"), exist_ok=True)
    profile = "" if build_override == "none" else PROFILE.format(level=build_override)
    with open(os.path.join(d, "Cargo.toml"), "w") as f:
        f.write(CARGO_TOML.format(crate=crate, root=os.path.abspath(root), profile=profile))
    with open(os.path.join(d, "build.rs"), "w") as f:
        f.write(BUILD_RS)
    shutil.copyfile(spec, os.path.join(d, "arm.toml"))
    with open(os.path.join(HERE, "flebot_side", "main.rs")) as f:
        main = f.read().replace("__MODEL__", model_name(spec))
    with open(os.path.join(d, "src", "main.rs"), "w") as f:
        f.write(main)
    return d


def cargo_build(d, target):
    env = dict(os.environ, CARGO_TARGET_DIR=target)
    t = time.time()
    run(["cargo", "build", "--release", "--manifest-path", os.path.join(d, "Cargo.toml")], env=env)
    return time.time() - t


def generated_size(target, crate, name):
    build = os.path.join(target, "release", "build")
    sizes = [os.path.getsize(os.path.join(build, b, "out", f"{name}.rs")) for b in os.listdir(build)
             if b.startswith(crate + "-") and os.path.exists(os.path.join(build, b, "out", f"{name}.rs"))]
    return max(sizes) if sizes else float("nan")


def flat(x):
    return [v for item in x for v in flat(item)] if isinstance(x, list) else [float(x)]


def rel(a, b):
    """max |a - b| / max |b| (normwise relative)."""
    a, b = flat(a), flat(b)
    if len(a) != len(b):
        return float("inf")
    return max(abs(x - y) for x, y in zip(a, b)) / max(max(abs(y) for y in b), 1e-12)


def fmt_ns(ns):
    return f"{ns / 1000:.2f} µs" if ns >= 1000 else f"{ns:.0f} ns"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flebot-root", required=True, help="the flebot checkout whose codegen and runtime are measured")
    ap.add_argument("--flebot-bin", help="its release `flebot` binary (else built into WORK/flebot-target)")
    ap.add_argument("--pinocchio-bench", help="a pinocchio_bench.cpp already compiled (else compiled into WORK)")
    ap.add_argument("--arms", default="arm6,ur5,panda,iiwa", help="comma-separated, of " + ", ".join(ARMS))
    ap.add_argument("--work", default=os.path.join(REPO, "target", "peer-bench"), help="scratch directory")
    ap.add_argument("--states", type=int, default=256)
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--repeat", type=int, default=3, help="runs of both timing programs per arm, alternating (the least is kept)")
    ap.add_argument("--seed", type=int, default=25)
    ap.add_argument("--json", help="write every figure here")
    ap.add_argument("--forward", choices=["articulated", "ldlt"],
                    help="the specs' chain.forward_dynamics (else the generator's default)")
    ap.add_argument("--build-override", default="3",
                    help="the crates' [profile.release.build-override] opt-level (README \"Your own arm\": 3), or none")
    args = ap.parse_args()
    work = os.path.abspath(args.work)
    os.makedirs(work, exist_ok=True)
    root = os.path.abspath(args.flebot_root)
    commit = subprocess.run(["git", "-C", root, "log", "-1", "--format=%h"], capture_output=True, text=True).stdout.strip()
    py, prefix = venv(work)
    if args.pinocchio_bench:
        cpp_proc, cpp = None, os.path.abspath(args.pinocchio_bench)
    else:
        cpp_proc, cpp = start_cpp(work, prefix)
    flebot = flebot_binary(args, work)
    target = os.path.join(work, "crate-target")
    warm = make_crate(work, "peer-warm", os.path.join(root, "examples", "own-arm", "arm.toml"), root,
                      args.build_override)
    log("warming the crates' dependencies (a crate of examples/own-arm's spec)")
    cargo_build(warm, target)
    # The C++ compile (about a minute of one core, with -O3 on Pinocchio's templates) ends
    # before the timed crate builds start: beside them it made each take 20 s instead of 2.
    wait_cpp(cpp_proc)
    cpp_proc = None
    results = []
    for arm in args.arms.split(","):
        urdf, spec, tip, lock = ARMS[arm]
        urdf, spec = os.path.join(URDF, urdf), os.path.join(REPO, spec)
        import tomllib
        with open(spec, "rb") as f:
            joints = tomllib.load(f)["coordinates"]["joints"]
        st, mt = os.path.join(work, f"{arm}.states"), os.path.join(work, f"{arm}.model")
        run([py, "-c", f"import sys; sys.path.insert(0, {HERE!r}); import peer_bench as p; "
             f"p.states({st!r}, {urdf!r}, {joints!r}, {args.states}, {args.seed}); "
             f"p.model_text({mt!r}, {urdf!r}, {tip!r}, {lock!r})"])
        if args.forward:
            # The same spec with the forward dynamics asked for (written beside the states).
            with open(spec) as f:
                text = f.read().replace("\n[chain]\n", f'\n[chain]\nforward_dynamics = "{args.forward}"\n', 1)
            spec = os.path.join(work, f"{arm}-{args.forward}.toml")
            with open(spec, "w") as f:
                f.write(text)
        ops, codegen_ms = codegen_stats(flebot, spec)
        crate = f"peer-{arm}"
        d = make_crate(work, crate, spec, root, args.build_override)
        run(["cargo", "clean", "--release", "-p", crate, "--manifest-path", os.path.join(d, "Cargo.toml")],
            env=dict(os.environ, CARGO_TARGET_DIR=target))
        log(f"{arm}: building its crate")
        build_s = cargo_build(d, target)
        size = generated_size(target, crate, model_name(spec))
        log(f"{arm}: built in {build_s:.1f} s, {size / 1e6:.2f} MB")
        results.append({"arm": arm, "joints": len(joints), "ops": ops, "codegen_ms": codegen_ms,
                        "source_bytes": size, "crate_build_s": build_s,
                        "_run": ([os.path.join(target, "release", crate), st, str(args.rounds)], [cpp, mt, st, str(args.rounds)])})
    wait_cpp(cpp_proc)
    if not os.path.exists(cpp):
        log(f"waiting for {cpp}")
        while not os.path.exists(cpp):
            time.sleep(10)
    # The timings, both sides one arm after the other, once everything is built.
    for r in results:
        ours_cmd, theirs_cmd = r.pop("_run")
        # --repeat times both sides, alternating, keeping each function's least time.
        for rep in range(args.repeat):
            o, t = json.loads(run(ours_cmd).stdout), json.loads(run(theirs_cmd).stdout)
            if rep == 0:
                ours, theirs = o, t
            for side, new in ((ours, o), (theirs, t)):
                side["ns"] = {k: min(v, new["ns"][k]) for k, v in side["ns"].items()}
        worst = max(rel(ours["first"][k], theirs["first"][k]) for k in ("M", "h", "g", "qdd", "J", "p"))
        if worst > 1e-9:
            raise SystemExit(f"{r['arm']}: flebot and Pinocchio differ at the first state by {worst:.1e}: not the same arm")
        log(f"{r['arm']}: agreement at the first state {worst:.1e}")
        r.update({"flebot_ns": ours["ns"], "pinocchio_ns": theirs["ns"], "agreement": worst})
    forward = f"; forward dynamics: {args.forward}" if args.forward else ""
    print(f"flebot {commit} ({root}{forward}) vs Pinocchio 4.1.0 (libpinocchio wheel, g++ -O3 -march=native); "
          f"{args.states} states, seed {args.seed}, minimum of {args.rounds} rounds x {args.repeat} runs; ratio = Pinocchio / flebot "
          f"(> 1: flebot faster); crates' build-override opt-level: {args.build_override}\n")
    print("| arm (joints) | " + " | ".join(f"{c} vs `{p}`" for c, _, p in PAIRS) + " |")
    print("|---|" + "---:|" * len(PAIRS))
    for r in results:
        cells = []
        for _, f, p in PAIRS:
            a, b = r["flebot_ns"][f], r["pinocchio_ns"][p]
            cells.append(f"{b / a:.2f}× ({fmt_ns(a)} vs {fmt_ns(b)})")
        print(f"| {r['arm']} ({r['joints']}) | " + " | ".join(cells) + " |")
    print("\n| arm | generated source | codegen (release `flebot codegen`) | crate build (release) | " +
          " | ".join(f"ops {f}" for _, f, _ in PAIRS) + " |")
    print("|---|---:|---:|---:|" + "---:|" * len(PAIRS))
    for r in results:
        print(f"| {r['arm']} | {r['source_bytes'] / 1e6:.2f} MB | {r['codegen_ms'] / 1000:.2f} s | "
              f"{r['crate_build_s']:.1f} s | " + " | ".join(str(r["ops"].get(f, "-")) for _, f, _ in PAIRS) + " |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"flebot_root": root, "commit": commit, "states": args.states, "rounds": args.rounds,
                       "seed": args.seed, "repeat": args.repeat, "build_override": args.build_override, "results": results}, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
