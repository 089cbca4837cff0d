//! `flebot simulate`: trials 1 and 2 of the paper in closed loop, with bounds measured on this
//! simulator (see the numbers beside each bound; the margins are modest on purpose, so that a
//! change of the plant or of the controller that moves the figures shows here), the ablations
//! that fail as they should, the outputs and the CLI.

use flebot::simulate::{self as sim, Options};
use flebot_runtime::controller::Ebar;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The experiment's desired path, as the simulator runs it.
fn setup() -> &'static sim::Setup {
    sim::flebot2()
}

/// p_d, v_d, a_d at t for a motion of duration T.
fn desired(t: f64, t_motion: f64) -> [nalgebra::Vector3<f64>; 3] {
    let d = setup().path.at(t, t_motion);
    [&d.p, &d.p_dot, &d.p_ddot].map(|v| nalgebra::Vector3::from_column_slice(v))
}

#[test]
fn desired_path_and_derivatives() {
    let t_motion = setup().experiment.t_motion;
    let [p0, v0, a0] = desired(0.0, t_motion);
    // p_d(0) is the path's first sample, p(s = 0); before t = 0 the path holds it.
    let first = nalgebra::Vector3::from_column_slice(&setup().path.samples()[0]);
    assert!((p0 - first).norm() < 1e-15, "{p0} {first}");
    assert_eq!(desired(-0.5, t_motion)[0], p0);
    assert_eq!(v0.norm(), 0.0);
    assert_eq!(a0.norm(), 0.0);
    let [p1, v1, _] = desired(t_motion, t_motion);
    assert!((p1 - p0).norm() < 1e-12, "a closed orbit");
    assert_eq!(v1.norm(), 0.0);
    for t in [0.3, 1.1, 2.0, 3.7] {
        let h = 1e-5;
        let [pp, vp, _] = desired(t + h, t_motion);
        let [pm, vm, _] = desired(t - h, t_motion);
        let [_, v, a] = desired(t, t_motion);
        assert!(((pp - pm) / (2.0 * h) - v).norm() < 1e-8);
        assert!(((vp - vm) / (2.0 * h) - a).norm() < 1e-7);
    }
}

#[test]
fn trials_one_and_two_with_the_composite_law() {
    let opts = Options {
        record: true,
        ..sim::flebot2_options()
    };
    let trials = sim::run(&opts).expect("runs");
    assert_eq!(trials.len(), 2);
    let (t1, t2) = (&trials[0], &trials[1]);
    assert!(t1.stable && t2.stable, "{:?} {:?}", t1.failure, t2.failure);
    // The start: the paper's point, elbow branch theta3 < 0 (measured theta =
    // [-0.1164, 1.3915, -1.1713] rad, ey2 = -18.15 mm of static sag).
    let tip = nalgebra::Vector3::from_column_slice(&setup().experiment.start.tip);
    assert!((t1.p0 - tip).norm() < 1e-12);
    assert!((t1.theta0 - nalgebra::Vector3::new(-0.1164, 1.3915, -1.1713)).amax() < 1e-4);
    // Trial 2 starts where trial 1 ends.
    let last = t1.series.last().unwrap();
    assert_eq!(t2.theta0, last.theta);
    assert_eq!(t2.e0, last.e);
    assert!((t2.p0 - last.p).norm() < 1e-15);
    assert_eq!(t1.series.len(), 705);

    let m1 = t1.metrics.as_ref().unwrap();
    let m2 = t2.metrics.as_ref().unwrap();
    // Trial 1 (measured: final [6.21, -11.68, 0.73] mm, norm 13.2; rms 25.7, max 42.9 mm over
    // [1 s, T]; peak |e - e_bar| 4.94 mm; residual 0.015 mm; max V_ref 2.83 V; never within
    // 5 mm at T).
    assert!(norm(&m1.final_error_mm) < 15.0, "{:?}", m1.final_error_mm);
    assert!(m1.rms_error_mm < 29.0, "{}", m1.rms_error_mm);
    assert!(m1.max_error_mm < 48.0, "{}", m1.max_error_mm);
    assert!(
        m1.peak_deflection_mm.iter().all(|d| *d < 6.0),
        "{:?}",
        m1.peak_deflection_mm
    );
    assert!(m1
        .residual_vibration_mm
        .expect("a hold of 1.5 s")
        .iter()
        .all(|d| *d < 0.05));
    assert!(
        m1.max_vref_v.iter().all(|v| *v < 3.5),
        "{:?}",
        m1.max_vref_v
    );
    // Trial 2 (measured: final [0.02, -1.22, -3.09] mm, norm 3.3; converged at 3.53 s; rms
    // 6.1, max 8.0 mm; peak 0.08 mm; residual 0.012 mm; max V_ref 3.07 V).
    assert!(norm(&m2.final_error_mm) < 4.5, "{:?}", m2.final_error_mm);
    assert!(m2.rms_error_mm < 7.5, "{}", m2.rms_error_mm);
    assert!(m2.max_error_mm < 10.0, "{}", m2.max_error_mm);
    assert!(
        m2.convergence_time_s.is_some_and(|t| t < 3.9),
        "{:?}",
        m2.convergence_time_s
    );
    assert!(m2.peak_deflection_mm.iter().all(|d| *d < 0.2));
    assert!(m2
        .residual_vibration_mm
        .expect("a hold of 1.5 s")
        .iter()
        .all(|d| *d < 0.05));
    // Trial 2 is better than trial 1, as in the paper.
    assert!(m2.rms_error_mm < m1.rms_error_mm / 2.0);
    assert!(norm(&m2.peak_deflection_mm) < norm(&m1.peak_deflection_mm) / 10.0);
}

#[test]
fn pi_alone_destabilises_the_deflections() {
    // Tip feedback through stiff velocity servos is non-collocated: with zeta = 0.01 the PI
    // law alone lets the deflections grow (measured: e[0] beyond 0.1 m at 0.555 s).
    let opts = Options {
        vibration: false,
        ..sim::flebot2_options()
    };
    let trials = sim::run(&opts).unwrap();
    let t1 = &trials[0];
    assert!(!t1.stable);
    let (time, why) = t1.failure.as_ref().unwrap();
    assert!(*time < 1.0 && why.contains("deflection"), "{time} {why}");
    assert!(!trials[1].stable);
}

#[test]
fn crude_e_bar_and_paper_gains_track_worse() {
    let base = &sim::run(&sim::flebot2_options()).unwrap()[1];
    let base = base.metrics.as_ref().unwrap().rms_error_mm;
    // Gravity-only e_bar (measured: trial 2 rms 103.7 mm).
    let g = sim::run(&Options {
        ebar: Ebar::Gravity,
        ..sim::flebot2_options()
    })
    .unwrap();
    assert!(g[1].stable);
    assert!(g[1].metrics.as_ref().unwrap().rms_error_mm > 10.0 * base);
    // Paper-literal gains (measured: trial 2 rms 11.9 mm).
    let p = sim::run(&Options {
        gains: flebot_runtime::controller::GainLaw::Paper,
        ..sim::flebot2_options()
    })
    .unwrap();
    assert!(p[1].stable);
    let rms = p[1].metrics.as_ref().unwrap().rms_error_mm;
    assert!(rms > base && rms < 15.0, "{rms}");
}

#[test]
fn faster_motions_and_heavier_payloads_fail_cleanly() {
    // T = 1.5 s is intolerable: with the spec's 10 V driver limit trial 1 stays bounded but
    // misses the path (measured: rms 124.4 mm over [1 s, T], V_ref at the limit), and so does
    // trial 2 (measured: rms 110.2 mm, at the limit; before the integrators were bounded it
    // stopped near a singularity of J_theta).
    let fast = sim::run(&Options {
        t_motion: 1.5,
        ..sim::flebot2_options()
    })
    .unwrap();
    for t in &fast {
        let m = t
            .metrics
            .as_ref()
            .unwrap_or_else(|| panic!("{}: {:?}", t.name, t.failure));
        assert!(m.rms_error_mm > 100.0, "{}: {}", t.name, m.rms_error_mm);
        assert!(
            m.max_vref_v.iter().any(|v| *v >= 10.0 - 1e-9),
            "{}: {:?}",
            t.name,
            m.max_vref_v
        );
        assert!(m.max_vref_v.iter().all(|v| *v <= 10.0 + 1e-9));
    }
    // A 0.45 kg payload that the controller does not know: the lasting e - e_bar gap is
    // integrated by chi1 and drives the arm into a limit cycle at the 10 V limit (measured:
    // rms 186.9 mm over [1 s, T], residual vibration 10.1 mm); told the truth, the controller
    // tracks about as well as at 0.3 kg (measured: rms 28.3 mm, max V_ref 2.71 V).
    let heavy = sim::run(&Options {
        plant_payload: 0.45,
        ..sim::flebot2_options()
    })
    .unwrap();
    let heavy_rms = heavy[0]
        .metrics
        .as_ref()
        .map_or(f64::INFINITY, |m| m.rms_error_mm);
    assert!(heavy_rms > 100.0, "{heavy_rms}");
    let told = sim::run(&Options {
        plant_payload: 0.45,
        controller_payload: 0.45,
        ..sim::flebot2_options()
    })
    .unwrap();
    assert!(told[0].stable && told[1].stable, "{:?}", told[0].failure);
    let m = told[0].metrics.as_ref().unwrap();
    assert!(m.rms_error_mm < 32.0, "{}", m.rms_error_mm);
    assert!(m.max_vref_v.iter().all(|v| *v < 5.0), "{:?}", m.max_vref_v);
    // Any positive payload runs; zero, a negative or a non-finite one is an error naming the
    // flag, not a run.
    for (plant, controller, flag) in [
        (0.0, 0.3, "--plant-payload"),
        (-1.0, 0.3, "--plant-payload"),
        (f64::NAN, 0.3, "--plant-payload"),
        (f64::INFINITY, 0.3, "--plant-payload"),
        (0.3, 0.0, "--controller-payload"),
        (0.3, -0.2, "--controller-payload"),
        (0.3, f64::NAN, "--controller-payload"),
    ] {
        let err = sim::run(&Options {
            plant_payload: plant,
            controller_payload: controller,
            ..sim::flebot2_options()
        })
        .unwrap_err();
        assert!(err.contains(flag) && err.contains("mp"), "{err}");
    }
}

#[test]
fn json_and_files() {
    let opts = Options {
        record: true,
        ..sim::flebot2_options()
    };
    let trials = sim::run(&opts).unwrap();
    let j = sim::report_json(setup(), &opts, &trials, &[]);
    let ts = j["trials"].as_array().unwrap();
    assert_eq!(ts.len(), 2);
    for (t, name) in ts.iter().zip(["trial 1", "trial 2"]) {
        assert_eq!(t["name"], name);
        assert_eq!(t["T"], 4.0);
        assert_eq!(t["stable"], true);
        for key in [
            "final_error_mm",
            "convergence_time_s",
            "rms_error_mm",
            "max_error_mm",
            "peak_deflection_mm",
            "residual_vibration_mm",
            "max_vref_V",
        ] {
            assert!(t.get(key).is_some(), "{key}");
        }
        assert_eq!(t["final_error_mm"].as_array().unwrap().len(), 3);
        assert_eq!(t["peak_deflection_mm"].as_array().unwrap().len(), 4);
    }
    assert_eq!(j["ablations"].as_array().unwrap().len(), 0);

    let dir = std::env::temp_dir().join(format!("flebot-simulate-test-{}", std::process::id()));
    let files = sim::write_outputs(setup(), &dir, &opts, &trials, &[]).unwrap();
    let csv = std::fs::read_to_string(dir.join("trial1.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("t,p_x,p_y,p_z,p_d_x"));
    assert!(
        header.contains("e_bar_ey2")
            && header.contains("theta_ddot_3")
            && header.ends_with("v_ref_3")
    );
    assert_eq!(lines.count(), 705);
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    for f in [
        "trial1_deflection_ey2.svg",
        "trial2_trace_yz.svg",
        "trial2_accel_joint1.svg",
    ] {
        assert!(html.contains(f), "{f}");
        let svg = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
    }
    // Captioned with the paper's figure numbers, from the experiment: trial 1's first
    // deflection figure, trial 2's third tip trace (y-z).
    let paper = &setup().experiment.paper;
    for n in [
        paper[0].figure("deflection", 0),
        paper[1].figure("trace", 2),
    ] {
        let n = n.expect("the experiment numbers this figure");
        assert!(html.contains(&format!("Fig. {n}")), "Fig. {n}");
    }
    // No temporary file left behind.
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp"), "{name}");
    }
    assert_eq!(files.len(), 2 + 2 * 16 + 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn cli_simulate() {
    let exe = env!("CARGO_BIN_EXE_flebot");
    let out = std::process::Command::new(exe)
        .args(["simulate", "--json", "--T", "4"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["trials"][0]["name"], "trial 1");
    assert!(j["ablations"].is_array());

    let out = std::process::Command::new(exe)
        .args(["simulate"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    // The paper's final errors, from the experiment, beside the results.
    for paper in &setup().experiment.paper {
        let mm = paper.final_error_mm.as_ref().unwrap();
        let shown: Vec<String> = mm.iter().map(|x| format!("{x:+.1}")).collect();
        let shown = format!("[{}]", shown.join(" "));
        assert!(text.contains(&shown), "{shown}: {text}");
    }

    // Any positive payload, for the plant and the controller.
    let out = std::process::Command::new(exe)
        .args([
            "simulate",
            "--T",
            "1",
            "--hold",
            "0",
            "--plant-payload",
            "0.37",
            "--controller-payload",
            "0.37",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("plant payload 0.37 kg (controller 0.37 kg)"),
        "{text}"
    );
    // Zero, negative and non-finite payloads: usage errors naming the flag.
    for flag in ["--plant-payload", "--controller-payload"] {
        for v in ["0", "-1", "nan", "inf"] {
            let out = std::process::Command::new(exe)
                .args(["simulate", "--T", "1", "--hold", "0", flag, v])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{flag} {v}: {err}");
            assert!(out.stdout.is_empty(), "{flag} {v}");
            assert!(
                err.contains(&format!("{flag} ")) && err.contains("mp"),
                "{flag} {v}: {err}"
            );
        }
    }
}

/// The sweep's figure (both series) and its files (written with index.html by --out).
fn sweep_figure_and_files(base: &Options, abl: &[sim::Ablation<3, 4>], n_others: usize) {
    let payload = setup().experiment.payload.as_ref().unwrap();
    let (payloads, believed) = (&payload.sweep, payload.sweep_controller);
    // The figure: both series; written with index.html by --out.
    let svg = sim::sweep_figure(setup(), abl).unwrap().unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
    assert!(
        svg.contains("controller told the truth") && svg.contains(&format!("{believed:.2} kg"))
    );
    assert!(sim::sweep_figure(setup(), &abl[..n_others])
        .unwrap()
        .is_none());
    let dir = std::env::temp_dir().join(format!("flebot-sweep-test-{}", std::process::id()));
    let files = sim::write_outputs(setup(), &dir, base, &[], abl).unwrap();
    assert!(files.contains(&dir.join(sim::SWEEP_FIGURE)), "{files:?}");
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(
        html.contains(&format!("<img src=\"{}\"", sim::SWEEP_FIGURE)),
        "{html}"
    );
    let last = payloads.last().unwrap();
    assert!(html.contains(&format!("plant payload {last:.2} kg (controller told)")));
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp"), "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The suite: the ablations, then the payload sweep (15 plant payloads, each with the
/// controller at the experiment's sweep controller payload and told the truth), in the text,
/// the JSON and the figure. Short
/// motions (T = 1 s, no hold) keep it fast; the T ablations still run their own T.
#[test]
fn suite_has_the_payload_sweep() {
    let base = Options {
        t_motion: 1.0,
        hold: 0.0,
        ..sim::flebot2_options()
    };
    let abl = sim::suite(&base).unwrap();
    let others = [
        "PI only (no vibration law)",
        "gravity-only e_bar",
        "eq 18 e_bar, commanded slow acceleration",
        "paper-literal gains (K22~)",
        "T = 4 s",
        "T = 3 s",
        "T = 2 s",
        "T = 1.5 s",
        "T = 1 s",
        "cold integrator start",
        "sensor noise (default levels)",
        "RK4 h = Ts/128 (numerical check)",
        "full law",
        "full law, sensor noise (default levels)",
        "full law without the catch-up blend",
        "full law, 0.8 kg plant, not learnt",
        "full law, 0.8 kg plant, learnt",
    ];
    let names: Vec<&str> = abl.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(&names[..others.len()], &others[..]);
    assert_eq!(abl.len(), others.len() + 30, "{names:?}");
    let sweep: Vec<&sim::Ablation<3, 4>> = abl.iter().filter(|a| a.sweep.is_some()).collect();
    assert_eq!(sweep.len(), 30);
    assert!(abl[..others.len()].iter().all(|a| a.sweep.is_none()));
    // The experiment's sweep, in its order, against its controller payload.
    let payload = setup().experiment.payload.as_ref().unwrap();
    let (payloads, believed) = (&payload.sweep, payload.sweep_controller);
    assert_eq!(payloads.len(), 15);
    for (k, told) in [false, true].into_iter().enumerate() {
        for (i, m) in payloads.iter().enumerate() {
            let a = sweep[15 * k + i];
            let p = a.sweep.unwrap();
            let ctl = if told { *m } else { believed };
            assert_eq!(
                (p.plant_payload, p.controller_payload, p.told),
                (*m, ctl, told)
            );
            assert_eq!(a.options.plant_payload, *m);
            assert_eq!(a.options.controller_payload, ctl);
            assert_eq!((a.options.t_motion, a.options.hold), (1.0, 0.0));
            let name = if told {
                format!("plant payload {m:.2} kg (controller told)")
            } else {
                format!("plant payload {m:.2} kg (controller {believed:.2} kg)")
            };
            assert_eq!(a.name, name);
            assert_eq!(a.trials.len(), 2, "{name}");
            // What ran is what the row says (plant payload in the description).
            assert!(a
                .options
                .describe(setup())
                .contains(&format!("plant payload {m} kg (controller {ctl} kg)")));
        }
    }
    // At 0.3 kg both series are the base run; elsewhere telling the controller changes it.
    let row = |m: f64, told: bool| {
        sweep
            .iter()
            .find(|a| a.sweep.unwrap().plant_payload == m && a.sweep.unwrap().told == told)
            .unwrap()
    };
    assert_eq!(row(believed, false).trials, row(believed, true).trials);
    for m in [payloads[0], payloads[7], *payloads.last().unwrap()] {
        assert_ne!(row(m, false).trials[0], row(m, true).trials[0], "{m}");
    }

    // Text: the ablations table has every row; the sweep table one line per payload.
    let table = sim::ablations_table(&abl);
    for a in &abl {
        assert!(table.contains(&a.name), "{}", a.name);
    }
    let st = sim::sweep_table(setup(), &abl);
    let lines: Vec<&str> = st.lines().collect();
    assert_eq!(lines.len(), 2 + 15, "{st}");
    for (line, m) in lines[2..].iter().zip(payloads) {
        assert!(line.trim_start().starts_with(&format!("{m:.2} ")), "{line}");
    }
    assert!(sim::sweep_table(setup(), &abl[..others.len()]).is_empty());

    // JSON: each sweep row says where it sits.
    let j = sim::report_json(setup(), &base, &[], &abl);
    let ja = j["ablations"].as_array().unwrap();
    assert_eq!(ja.len(), abl.len());
    let js: Vec<&serde_json::Value> = ja.iter().filter(|a| !a["sweep"].is_null()).collect();
    assert_eq!(js.len(), 30);
    let m = payloads[7];
    assert_eq!(
        js[7]["name"],
        format!("plant payload {m:.2} kg (controller {believed:.2} kg)")
    );
    assert_eq!(js[7]["sweep"]["plant_payload_kg"], m);
    assert_eq!(js[7]["sweep"]["controller_payload_kg"], believed);
    assert_eq!(js[7]["sweep"]["controller_told"], false);
    assert_eq!(
        js[22]["name"],
        format!("plant payload {m:.2} kg (controller told)")
    );
    assert_eq!(js[22]["sweep"]["controller_payload_kg"], m);
    assert_eq!(js[22]["trials"].as_array().unwrap().len(), 2);

    sweep_figure_and_files(&base, &abl, others.len());
}

/// `--experiment FILE`: the embedded FLEBOT II trials given as a file run the same trials as
/// the default; a file the loader refuses is an input error located in the file, and one for
/// an arm that is not embedded says so.
#[test]
fn cli_experiment_file() {
    let exe = env!("CARGO_BIN_EXE_flebot");
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/experiments/flebot2-trials.toml"
    );
    let run = |extra: &[&str]| {
        let mut args = vec!["simulate", "--json", "--T", "1", "--hold", "0"];
        args.extend_from_slice(extra);
        std::process::Command::new(exe)
            .args(&args)
            .output()
            .unwrap()
    };
    let default = run(&[]);
    let from_file = run(&["--experiment", file]);
    assert!(
        from_file.status.success(),
        "{}",
        String::from_utf8_lossy(&from_file.stderr)
    );
    assert_eq!(from_file.stdout, default.stdout);

    let dir = std::env::temp_dir().join(format!("flebot-experiment-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(file).unwrap();
    for (what, from, to, says) in [
        ("a bad key", "hold = 1.5", "hold = 1.5\nholdd = 2", "holdd"),
        (
            "another arm",
            "arm = \"flebot2\"",
            "arm = \"flebot9\"",
            "flebot9",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let path = dir.join("bad.toml");
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
        let out = run(&["--experiment", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && out.stdout.is_empty(), "{what}");
        assert!(
            err.contains("bad.toml:") && err.contains(says),
            "{what}: {err}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
