//! The suite: ablations of the control law around the base options, and the experiment's
//! payload sweep, run in parallel.

use flebot_runtime::controller::{Ebar, GainLaw, SlowAcceleration};
use flebot_runtime::plant::Integrator;
use flebot_runtime::ControlModel;
use nalgebra::{Const, DimMin};

use crate::run::{run_arm, Trial};
use crate::{Options, Setup};

/// One ablation: a name and its options.
#[derive(Clone, Debug)]
pub struct Ablation<const NR: usize, const NF: usize> {
    pub name: String,
    pub options: Options,
    /// Set on the rows of the payload sweep.
    pub sweep: Option<SweepPoint>,
    pub trials: Vec<Trial<NR, NF>>,
}

/// Where a row of the payload sweep sits: the plant's payload, and whether the controller
/// keeps believing the experiment's `sweep_controller` payload or is told the plant's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepPoint {
    pub plant_payload: f64,
    pub controller_payload: f64,
    /// The controller's payload is the plant's.
    pub told: bool,
}

impl SweepPoint {
    /// The row's name: `plant payload 0.45 kg (controller 0.30 kg)` or `plant payload 0.45
    /// kg (controller told)`.
    pub fn name(&self) -> String {
        if self.told {
            format!(
                "plant payload {:.2} kg (controller told)",
                self.plant_payload
            )
        } else {
            format!(
                "plant payload {:.2} kg (controller {:.2} kg)",
                self.plant_payload, self.controller_payload
            )
        }
    }
}

/// The ablations around `base`, without running them: PI only; gravity-only ē; eq 18 with the
/// commanded slow acceleration; paper-literal gains; T = 4, 3, 2, 1.5, 1 s; a cold integrator
/// start, the experiment's sensor noise, and a numerical check with RK4 at half its default
/// step; then the experiment's payload sweep: each plant payload with the controller at the
/// sweep's controller payload, and with the controller told the plant's payload.
pub fn suite_plan<const NR: usize, const NF: usize>(
    setup: &Setup,
    base: &Options,
) -> Vec<Ablation<NR, NF>> {
    let mut list = Vec::new();
    let with = |f: &dyn Fn(&mut Options)| {
        let mut o = base.clone();
        o.record = false;
        f(&mut o);
        o
    };
    let mut push = |name: String, options: Options, sweep: Option<SweepPoint>| {
        list.push(Ablation {
            name,
            options,
            sweep,
            trials: Vec::new(),
        })
    };
    type Law<'a> = (&'a str, &'a dyn Fn(&mut Options));
    let laws: [Law<'_>; 4] = [
        ("PI only (no vibration law)", &|o| o.vibration = false),
        ("gravity-only e_bar", &|o| o.ebar = Ebar::Gravity),
        ("eq 18 e_bar, commanded slow acceleration", &|o| {
            o.ebar = Ebar::Eq18(SlowAcceleration::Commanded)
        }),
        ("paper-literal gains (K22~)", &|o| o.gains = GainLaw::Paper),
    ];
    for (name, f) in laws {
        push(name.into(), with(f), None);
    }
    for t in [4.0, 3.0, 2.0, 1.5, 1.0] {
        push(format!("T = {t} s"), with(&|o| o.t_motion = t), None);
    }
    push(
        "cold integrator start".into(),
        with(&|o| o.cold_start = true),
        None,
    );
    if let Some(n) = setup.noise() {
        push(
            "sensor noise (default levels)".into(),
            with(&|o| o.noise = Some(n)),
            None,
        );
    }
    // An independent check of the integrator: RK4 at half the default RK4 step (or at half
    // the step of an RK4 base).
    let check = match base.integrator {
        Integrator::Rk4 { substeps } => Integrator::Rk4 {
            substeps: 2 * substeps,
        },
        Integrator::RosenbrockW { .. } => Integrator::Rk4 {
            substeps: 2 * flebot_runtime::plant::DEFAULT_SUBSTEPS,
        },
    };
    push(
        format!("{check} (numerical check)"),
        with(&|o| o.integrator = check),
        None,
    );
    for (name, options) in full_law_plan(setup, &with) {
        push(name, options, None);
    }
    let Some(payload) = &setup.experiment.payload else {
        return list;
    };
    for told in [false, true] {
        for &m in &payload.sweep {
            let point = SweepPoint {
                plant_payload: m,
                controller_payload: if told { m } else { payload.sweep_controller },
                told,
            };
            let options = with(&|o| {
                o.plant_payload = point.plant_payload;
                o.controller_payload = point.controller_payload;
            });
            push(point.name(), options, Some(point));
        }
    }
    list
}

/// The base options with a change applied.
type With<'a> = &'a dyn Fn(&dyn Fn(&mut Options)) -> Options;

/// The full law's rows of the suite (issue 13) and what each of its parts does: as is, with
/// noise, without the catch-up blend, and a plant at the sweep's heaviest payload with and
/// without the payload estimate.
fn full_law_plan(setup: &Setup, with: With<'_>) -> Vec<(String, Options)> {
    let mut list = Vec::new();
    let mut push =
        |name: String, options: Options, _: Option<SweepPoint>| list.push((name, options));
    let full = |o: &mut Options| o.law = crate::Law::Full;
    push("full law".into(), with(&full), None);
    if let Some(n) = setup.noise() {
        push(
            "full law, sensor noise (default levels)".into(),
            with(&|o| {
                full(o);
                o.noise = Some(n);
            }),
            None,
        );
    }
    push(
        "full law without the catch-up blend".into(),
        with(&|o| {
            full(o);
            o.catch_up = 0.0;
        }),
        None,
    );
    if let Some(p) = &setup.experiment.payload {
        let wrong = p.sweep.iter().copied().fold(p.controller, f64::max);
        push(
            format!("full law, {wrong} kg plant, not learnt"),
            with(&|o| {
                full(o);
                o.plant_payload = wrong;
                o.estimate_payload = false;
            }),
            None,
        );
        push(
            format!("full law, {wrong} kg plant, learnt"),
            with(&|o| {
                full(o);
                o.plant_payload = wrong;
            }),
            None,
        );
    }
    list
}

/// Run the ablations of [`suite_plan`] around `base` on the arm `A`, on as many threads as
/// the machine has cores (each run is independent and deterministic: the order of the result
/// is the plan's).
pub fn suite_arm<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    base: &Options,
) -> Result<Vec<Ablation<NR, NF>>, String>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    run_ablations::<A, NR, NF>(setup, suite_plan(setup, base))
}

/// Run each ablation's trials (a bounded pool of scoped threads pulling from a shared
/// index); the first error, in the plan's order, is returned.
pub fn run_ablations<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    mut plan: Vec<Ablation<NR, NF>>,
) -> Result<Vec<Ablation<NR, NF>>, String>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    use std::sync::atomic::{AtomicUsize, Ordering};
    type Outcome<const NR: usize, const NF: usize> = Result<Vec<Trial<NR, NF>>, String>;
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, plan.len().max(1));
    let next = AtomicUsize::new(0);
    let results: Vec<(usize, Outcome<NR, NF>)> = std::thread::scope(|sc| {
        let plan = &plan;
        let next = &next;
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                sc.spawn(move || {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(a) = plan.get(i) else { break };
                        done.push((i, run_arm::<A, NR, NF>(setup, &a.options)));
                    }
                    done
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| {
                h.join()
                    .unwrap_or_else(|_| vec![(usize::MAX, Err("ablation panicked".into()))])
            })
            .collect()
    });
    let mut slots: Vec<Option<Outcome<NR, NF>>> = vec![None; plan.len()];
    for (i, r) in results {
        match slots.get_mut(i) {
            Some(s) => *s = Some(r),
            None => return Err(r.err().unwrap_or_else(|| "ablation panicked".into())),
        }
    }
    for (a, r) in plan.iter_mut().zip(slots) {
        let r = r.ok_or_else(|| format!("{}: not run", a.name))?;
        a.trials = r.map_err(|e| format!("{}: {e}", a.name))?;
    }
    Ok(plan)
}
