//! The robustness map of a pose-task arm (`flebot simulate --sweep` on a pose experiment, issue
//! 26): the experiment's `[sweep]` grid run by [`crate::run_pose_arm`] at every point, the
//! points' position figures as a point task's and their orientation errors beside them.

use flebot_runtime::PoseModel;

use crate::pose::run_pose_arm;
use crate::{Law, Options, Setup};

/// The robustness map (`--sweep`, the experiment's `[sweep]`) of the pose-task arm `A` around
/// `base`: every grid point a [`run_pose_arm`] of its own options ([`crate::point_options`]),
/// the full law only (the pose law), on `jobs` threads, `done` called after each point. The
/// points' position figures are the map's; their orientation errors at T beside them.
pub fn sweep_pose_arm<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    base: &Options,
    jobs: Option<usize>,
    done: &(dyn Fn() + Sync),
) -> Result<crate::RobustnessMap, String> {
    use crate::robustness::{aggregate, axes, grid, not_started, run_points, TrialOutcome};
    let axes = axes(setup)?;
    let controller_payload = setup
        .experiment
        .payload
        .as_ref()
        .map(|_| base.controller_payload)
        .ok_or("--sweep: the experiment has no [payload] section")?;
    let laws = [Law::Full];
    let points = grid(axes, &laws);
    let opts: Vec<Options> = points
        .iter()
        .map(|p| crate::point_options(setup, base, p))
        .collect();
    for (p, o) in points.iter().zip(&opts) {
        o.validate::<A, NR, NF>(setup).map_err(|e| {
            format!(
                "--sweep: the point (payload {} kg, stiffness error {}, noise x{}, Ts x{}): {e}",
                p.plant_payload, p.stiffness_error, p.noise, p.ts_factor
            )
        })?;
        setup.check_path_at_ticks(o.t_motion, o.ts)?;
    }
    if let Some(n) = jobs.filter(|n| !(1..=crate::work::MAX_JOBS).contains(n)) {
        return Err(format!(
            "--jobs {n}: between 1 and {} threads (more than the machine's cores gain nothing)",
            crate::work::MAX_JOBS
        ));
    }
    let run = |p: &crate::GridPoint, o: &Options| {
        let r = match run_pose_arm::<A, NR, NF>(setup, o) {
            Err(e) => not_started(*p, o.ts, &e),
            Ok(trials) => {
                let outcomes = trials
                    .iter()
                    .map(|t| TrialOutcome {
                        final_error_mm: t.metrics.as_ref().map(|m| m.final_error_mm.to_vec()),
                        rms_error_mm: t.metrics.as_ref().map(|m| m.rms_error_mm),
                        stiffness_estimate: None,
                        final_error_mrad: t.metrics.as_ref().map(|m| m.final_error_mrad.to_vec()),
                    })
                    .collect();
                let stable = trials.iter().all(|t| t.stable && t.metrics.is_some());
                let failure = trials.iter().find(|t| !t.stable).map(|t| match &t.failure {
                    Some((time, why)) => format!("{} at {time:.3} s: {why}", t.name),
                    None => format!("{}: failed", t.name),
                });
                aggregate(*p, o.ts, outcomes, stable, failure, 3)
            }
        };
        done();
        r
    };
    let results = run_points(&points, &opts, jobs, &run)?;
    Ok(crate::RobustnessMap {
        axes: axes.clone(),
        laws: laws.to_vec(),
        ts_arm: setup.ts,
        controller_payload,
        trials: setup.experiment.trials,
        points: results,
    })
}
