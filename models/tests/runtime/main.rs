//! The runtime on the arms flebot ships: the plant simulator (its integrators, energy and
//! equilibria, the trials' closed loop), the payload estimator (open and closed loop; the pose law's too), the
//! Model/Data workspace, run-time parameters, a plant stiffness error, and what the build
//! script wrote. One test binary (the no-allocation tests and the libm check are binaries of
//! their own); see `tests/README.md` at the root for where a new test goes.

#[path = "../common/mod.rs"]
mod common;
#[path = "../common/trials.rs"]
mod trials;

mod build_output;
mod data;
mod estimator;
mod estimator_closed_loop;
mod integrator;
mod plant;
mod pose_payload;
mod runtime_params;
mod stiffness_error;
