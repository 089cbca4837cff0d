//! THE table of generated functions: the one place that says which functions a generated
//! model has, what each reads and writes (names and shapes in `NR` joints and `NF`
//! deflections), the equation it implements, whether it can fail and which contract it
//! belongs to (the arm's dynamics, [`ArmModel`](crate::ArmModel), or the composite law's terms,
//! [`ControlModel`](crate::ControlModel)).
//!
//! Everything else follows it:
//! - the two traits' model methods, [`ControlTerms`](crate::ControlTerms) and the runtime's
//!   `Data` are expanded from it (the [`model_functions!`](crate::model_functions) macro);
//! - [`FUNCTIONS`] is the same table as data and [`FunctionId`] names its entries:
//!   `flebot-codegen` derives one quantity per entry (a `match` on the id, exhaustive: a new
//!   entry without a derivation does not compile), emits each function's signature, doc and
//!   outputs from it, and writes the trait impls from each entry's [`Form`] and [`Part`].
//!
//! **To add a quantity**, add an entry to `model_functions!` below and its derivation in
//! `flebot-codegen`'s `derive.rs` (the match on [`FunctionId`]); the trait method, the
//! [`FUNCTIONS`] entry, the generated method and its trait impl, and the `Data` field (if
//! any) follow. The test `codegen/tests/function_table.rs` fails when any of them disagree.
//!
//! An entry reads
//! `doc "…"; fn NAME = Id(INPUT: TYPE, …) FORM FALLIBILITY PART [OUTPUT = "IR name": ROWS x COLS "doc" (in DATA_FIELD)?, …];`
//! with TYPE `NR`, `NF` (a vector of that length), `Control` (the tick's
//! [`ControlInput`](crate::ControlInput), argument `x`) or `Pose` (the pose tick's
//! [`PoseInput`](crate::PoseInput), argument `y`); ROWS and COLS `NR`, `NF`, `M`, `1`,
//! or `3` and `6` (a pose task's fixed sizes); FORM one of [`Form`]'s variants in snake case;
//! FALLIBILITY `fallible` (factorises a matrix: returns `Result<(), Singular>`) or
//! `infallible`; PART `dynamics`, `tip`, `law` or `pose` ([`Part`]).
//!
//! A generated model has the entries of its task: every model those of part `dynamics`; a
//! model whose tip is a point with as many coordinates as joints those of `tip` and `law`;
//! a model whose tip is a frame (`[chain] task = "pose"`) those of `pose`.
//!
//! This file is long: the table is one macro, and the descriptors and callbacks that read it
//! belong beside it.

/// A dimension of an input or output: the number of joints, of deflections, or one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// The number of joints.
    NR,
    /// The number of deflections.
    NF,
    /// Twice the number of deflections (the fast subsystem's state).
    NF2,
    /// The tip dimension (`NR` in the trait, which requires a square J_θ).
    M,
    /// Three (a pose task's position and the rows of its rotation).
    Three,
    /// Six (a pose task: three rows of position, three of orientation).
    Six,
    /// The number of lumped bodies.
    Bodies,
    One,
}

/// The sizes of one model, for [`Dim::size`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sizes {
    pub n_r: usize,
    pub n_f: usize,
    pub m: usize,
    pub bodies: usize,
}

impl Dim {
    /// The number it stands for in a model of these sizes.
    pub const fn size(self, s: Sizes) -> usize {
        match self {
            Dim::NR => s.n_r,
            Dim::NF => s.n_f,
            Dim::NF2 => 2 * s.n_f,
            Dim::M => s.m,
            Dim::Three => 3,
            Dim::Six => 6,
            Dim::Bodies => s.bodies,
            Dim::One => 1,
        }
    }
}

/// The type of an input argument.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputType {
    /// `&SVector<f64, N>`.
    Vector(Dim),
    /// `&ControlInput<NR, NF>` (the tick's reference, integrator state and coefficients).
    Control,
    /// `&PoseInput<NR, NF>` (the pose tick's terms, reference, state and settings).
    Pose,
}

/// An input argument of a generated function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InputDesc {
    /// The argument's name (`theta`, `e`, `theta_dot`, `e_dot`, `f_theta`, `f_e`,
    /// `shift_theta`, `shift_e`, `x`, `y`).
    pub name: &'static str,
    pub ty: InputType,
}

/// An output of a generated function: an `&mut SMatrix<f64, ROWS, COLS>` argument of the
/// generated method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutputDesc {
    /// The argument's name in the generated method and the trait (the field of
    /// `ControlTerms` for [`Form::Terms`]).
    pub arg: &'static str,
    /// Its name in the IR, the interpreter and the error messages (`"M21"`, `"J_theta"`).
    pub ir: &'static str,
    pub rows: Dim,
    pub cols: Dim,
    pub doc: &'static str,
    /// The field of the runtime's `Data` it fills, if any.
    pub data: Option<&'static str>,
}

/// How a generated function appears in its trait ([`Part`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// A trait method with the generated method's signature: the inputs, then one
    /// `&mut` argument per output.
    Outputs,
    /// A trait method returning its two 1 × 1 outputs as a pair `(f64, f64)`.
    Pair,
    /// A trait method writing its outputs into the fields of one
    /// [`ControlTerms`](crate::ControlTerms) (`out`), which this entry defines.
    Terms,
    /// A trait method writing into a [`ControlOutput`](crate::ControlOutput) (`out`; a 1 × 1
    /// output is an `f64` field) and returning `Option<Result<(), Singular>>`: `None` (the
    /// trait's default) when the model has no such function.
    Tick,
    /// As [`Form::Tick`], into a [`PoseOutput`](crate::PoseOutput) (the pose law's tick).
    PoseTick,
    /// A method of the generated `Model` only (the audit and the tests read it).
    Inherent,
}

/// Which contract a generated function belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The arm's dynamics, whatever its tip: [`ArmModel`](crate::ArmModel) (what the plant,
    /// the estimator and any controller read).
    Dynamics,
    /// The tip as a point of as many coordinates as joints, and its Jacobians:
    /// [`TipModel`](crate::TipModel) (the Cartesian law of eq (13) and the plant's tip).
    Tip,
    /// The terms of the paper's composite law (eq 13, 18, 46-48) and its generated ticks:
    /// [`ControlModel`](crate::ControlModel).
    Law,
    /// The tip as a frame (a pose task, `[chain] task = "pose"`): its origin and rotation,
    /// the 6-row pose Jacobians and what the pose law reads: [`PoseModel`](crate::PoseModel).
    Pose,
}

/// One generated function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FunctionDesc {
    /// Which entry it is (what derivation matches on).
    pub id: FunctionId,
    pub name: &'static str,
    /// What it computes, with the equation of the paper: the doc of the generated method and
    /// of the trait method.
    pub doc: &'static str,
    pub inputs: &'static [InputDesc],
    pub outputs: &'static [OutputDesc],
    /// Factorises a matrix, so returns `Result<(), Singular>` (even when every pivot folded
    /// to a positive constant for a given spec).
    pub fallible: bool,
    pub form: Form,
    pub part: Part,
    /// The field of the runtime's `Data` that holds the whole result (a [`Form::Pair`]), if
    /// any.
    pub data: Option<&'static str>,
}

/// The entry of the function `name`.
pub fn function(name: &str) -> Option<&'static FunctionDesc> {
    FUNCTIONS.iter().find(|f| f.name == name)
}

impl FunctionId {
    /// Its entry of the table.
    pub fn desc(self) -> &'static FunctionDesc {
        &FUNCTIONS[self as usize]
    }
}

/// The table. Each callback macro receives it whole (after the tokens `$(args)*`, if any):
/// `model_functions!(callback)` or `model_functions!(callback, tokens…)`, which expands to
/// `callback! { tokens…; entries }`.
#[macro_export]
macro_rules! model_functions {
    ($callback:ident) => {
        $crate::model_functions!(@entries $callback; []);
    };
    ($callback:ident, $($args:tt)*) => {
        $crate::model_functions!(@entries $callback; [$($args)* ;]);
    };
    (@entries $callback:ident; [$($args:tt)*]) => {
        $callback! { $($args)*
            doc "Tip position p = f(theta, e), eq (1).";
            fn tip_position = TipPosition(theta: NR, e: NF) outputs infallible tip [
                p = "p": M x 1 "Tip position p(θ, e), m (NR)." in p,
            ];
            doc "Rigid and flexible Jacobians J_theta = dp/dtheta and J_e = dp/de, eq (3)-(4).";
            fn jacobians = Jacobians(theta: NR, e: NF) outputs infallible tip [
                j_theta = "J_theta": M x NR "J_θ = ∂p/∂θ (NR × NR)." in j_theta,
                j_e = "J_e": M x NF "J_e = ∂p/∂e (NR × NF)." in j_e,
            ];
            doc "Blocks of the mass matrix M(q) = sum m J_b^T J_b + diag(I_m, 0), eq (7)-(8).";
            fn mass_matrix = MassMatrix(theta: NR, e: NF) outputs infallible dynamics [
                m11 = "M11": NR x NR "Mass-matrix block M11 (NR × NR)." in m11,
                m12 = "M12": NR x NF "Mass-matrix block M12 (NR × NF)." in m12,
                m21 = "M21": NF x NR "Mass-matrix block M21 (NF × NR)." in m21,
                m22 = "M22": NF x NF "Mass-matrix block M22 (NF × NF)." in m22,
            ];
            doc "Stiffness K22 = d2U/de2 and the scaled K22~ = K22 / k, eq (8), (14)-(16).";
            fn stiffness = Stiffness(theta: NR, e: NF) outputs infallible dynamics [
                k22 = "K22": NF x NF "K22 = ∂²U/∂e² (NF × NF)." in k22,
                k22_tilde = "K22_tilde": NF x NF "K̃22 = K22/k (NF × NF)." in k22_tilde,
            ];
            doc "Gravity terms g1, g2 = dV_g/dq, eq (7)-(8).";
            fn gravity = Gravity(theta: NR, e: NF) outputs infallible dynamics [
                g1 = "g1": NR x 1 "Gravity term ∂V_g/∂θ (NR)." in g1,
                g2 = "g2": NF x 1 "Gravity term ∂V_g/∂e (NF)." in g2,
            ];
            doc "Coriolis and centrifugal terms h = Mdot qdot - d(1/2 qdot^T M qdot)/dq, eq (7)-(8).";
            fn coriolis = Coriolis(theta: NR, e: NF, theta_dot: NR, e_dot: NF) outputs infallible dynamics [
                h1 = "h1": NR x 1 "Coriolis and centrifugal term h1 (NR)." in h1,
                h2 = "h2": NF x 1 "Coriolis and centrifugal term h2 (NF)." in h2,
            ];
            doc "Elastic generalised forces dU/dtheta and dU/de (K22 e for a quadratic energy).";
            fn elastic_force = ElasticForce(theta: NR, e: NF) outputs infallible dynamics [
                u1 = "u1": NR x 1 "Elastic force ∂U/∂θ (NR)." in u1,
                u2 = "u2": NF x 1 "Elastic force ∂U/∂e (NF)." in u2,
            ];
            doc "Elastic energy U and gravitational potential V_g (for energy checks).";
            fn potential = Potential(theta: NR, e: NF) pair infallible dynamics [
                u = "U": 1 x 1 "Elastic energy U, J.",
                v_g = "V_g": 1 x 1 "Gravitational potential V_g, J.",
            ] in energy "Elastic energy U and gravitational potential V_g, J.";
            doc "Positions of the lumped bodies, one column per body, in spec order.";
            fn body_positions = BodyPositions(theta: NR, e: NF) inherent infallible tip [
                r = "r": M x Bodies "Body positions, one column per body.",
            ];
            doc "Pseudo-inverse M21+ of M21(theta, 0), eq (48), by an LDLᵀ solve of the normal equations.";
            fn m21_pinv = M21Pinv(theta: NR) outputs fallible law [
                m21_pinv = "M21_pinv": NR x NF "M21⁺(θ, 0) (NR × NF)." in m21_pinv,
            ];
            doc "R = M21+ M22 at (theta, 0), eq (56).";
            fn r_matrix = RMatrix(theta: NR) outputs fallible law [
                r = "R": NR x NF "R = M21⁺M22 at (θ, 0) (NR × NF)." in r,
            ];
            doc "Pole-assignment gains K1, K2 of eq (46) at (theta, 0) in physical time (K22, not K22~), with the spec's Ts and poles folded in.";
            fn gains = Gains(theta: NR) outputs infallible law [
                k1 = "K1": NF x NF "Gain K1 of eq (46) at (θ, 0), physical time (NF × NF)." in k1,
                k2 = "K2": NF x NF "Gain K2 of eq (46) at (θ, 0) (NF × NF)." in k2,
            ];
            doc "Pole-assignment gains K1, K2 of eq (46) as printed (with K22~ = K22/k), at (theta, 0).";
            fn gains_paper = GainsPaper(theta: NR) outputs infallible law [
                k1 = "K1": NF x NF "Gain K1 of eq (46) as printed (K̃22) (NF × NF).",
                k2 = "K2": NF x NF "Gain K2 of eq (46) (NF × NF).",
            ];
            doc "Discrete fast subsystem G, H of eq (34)-(35) at (theta, 0), physical time (K22).";
            fn fast_subsystem = FastSubsystem(theta: NR) inherent fallible law [
                g = "G": NF2 x NF2 "G of eq (34) (2NF × 2NF).",
                h = "H": NF2 x NF "H of eq (35) (2NF × NF).",
            ];
            doc "Discrete fast subsystem G, H of eq (34)-(35) as printed (K22~), at (theta, 0).";
            fn fast_subsystem_paper = FastSubsystemPaper(theta: NR) inherent fallible law [
                g = "G": NF2 x NF2 "G of eq (34) as printed (2NF × 2NF).",
                h = "H": NF2 x NF "H of eq (35) as printed (2NF × NF).",
            ];
            doc "Quasi-static deflection under gravity alone: e_bar = -K22^-1 g2 at (theta, 0), eq (18) without motion terms.";
            fn e_bar_gravity = EBarGravity(theta: NR) outputs fallible law [
                e_bar = "e_bar": NF x 1 "−K22⁻¹g2 at (θ, 0) (NF)." in e_bar_gravity,
            ];
            doc "Everything one controller tick reads, in one straight-line function so that shared work is done once: p, J_theta at (theta, e) (eq 13); M21+, the gains K1, K2 (physical) and K1 with K22~ (paper) at (theta, 0) (eq 46-48); M21, K22, g2 and h2(theta, theta_dot, 0, 0) at e = 0 and Jdot_theta theta_dot, the terms of eq (18).";
            fn control_terms = ControlTerms(theta: NR, e: NF, theta_dot: NR) terms fallible law [
                p = "p": M x 1 "Tip position p(theta, e).",
                j_theta = "J_theta": M x NR "J_theta(theta, e).",
                m21_pinv = "M21_pinv": NR x NF "M21+(theta, 0), eq (48).",
                k1 = "K1": NF x NF "K1 of eq (46), physical time (K22).",
                k1_paper = "K1_paper": NF x NF "K1 of eq (46) as printed (K22~).",
                k2 = "K2": NF x NF "K2 of eq (46).",
                m21_0 = "M21_0": NF x NR "M21(theta, 0).",
                m22_0 = "M22_0": NF x NF "M22(theta, 0).",
                k22_0 = "K22_0": NF x NF "K22(theta, 0).",
                g2_0 = "g2_0": NF x 1 "g2(theta, 0).",
                h2_0 = "h2_0": NF x 1 "h2(theta, theta_dot, 0, 0).",
                jdot_theta_dot = "Jdot_theta_dot": M x 1 "Jdot_theta(theta, 0) theta_dot.",
            ];
            doc "Tip frame of a pose task: its origin p and rotation R in the base frame (the chain's tip frame, `[chain] task = \"pose\"`).";
            fn tip_frame = TipFrame(theta: NR, e: NF) outputs infallible pose [
                p = "p": 3 x 1 "Origin p(θ, e) of the tip frame, m.",
                r = "R": 3 x 3 "Rotation R(θ, e) of the tip frame (its axes in the base frame).",
            ];
            doc "Pose Jacobians of the tip frame: the twist [v; omega] = J_theta theta_dot + J_e e_dot in the base frame (rows: the origin's velocity, then the angular velocity).";
            fn pose_jacobians = PoseJacobians(theta: NR, e: NF) outputs infallible pose [
                j_theta = "J_theta": 6 x NR "[J_v; J_ω] of the joints (6 × NR).",
                j_e = "J_e": 6 x NF "[J_v; J_ω] of the deflections (6 × NF).",
            ];
            doc "Everything one pose-law tick reads, in one straight-line function: the tip frame and its pose Jacobians at (theta, e); M21, M22, K22, g2 at (theta, 0), h2(theta, theta_dot, 0, 0) and the tip's twist acceleration at zero joint acceleration (Jdot qdot at e = 0, e_dot = 0), the terms of eq (18).";
            fn pose_terms = PoseTerms(theta: NR, e: NF, theta_dot: NR) outputs infallible pose [
                p = "p": 3 x 1 "Origin of the tip frame at (θ, e).",
                r = "R": 3 x 3 "Rotation of the tip frame at (θ, e).",
                j_theta = "J_theta": 6 x NR "Pose Jacobian of the joints at (θ, e).",
                j_e = "J_e": 6 x NF "Pose Jacobian of the deflections at (θ, e).",
                m21_0 = "M21_0": NF x NR "M21(θ, 0).",
                m22_0 = "M22_0": NF x NF "M22(θ, 0).",
                k22_0 = "K22_0": NF x NF "K22(θ, 0).",
                g2_0 = "g2_0": NF x 1 "g2(θ, 0).",
                h2_0 = "h2_0": NF x 1 "h2(θ, θ̇, 0, 0).",
                pose_bias = "pose_bias": 6 x 1 "[a; α] of the tip frame at q̈ = 0, e = 0, ė = 0 (J̇θ̇ of the pose Jacobian).",
            ];
            doc "Forward dynamics q_ddot = (M(q) + diag(shift))^-1 (f - h(q, q_dot) - g(q) - dU/dq), f = [f_theta; f_e], by one LDLᵀ of the shifted mass matrix (the plant; shift = 0 for plain forward dynamics).";
            fn forward_dynamics = ForwardDynamics(theta: NR, e: NF, theta_dot: NR, e_dot: NF, f_theta: NR, f_e: NF, shift_theta: NR, shift_e: NF) outputs fallible dynamics [
                theta_ddot = "theta_ddot": NR x 1 "Joint accelerations θ̈ (NR).",
                e_ddot = "e_ddot": NF x 1 "Deflection accelerations ë (NF).",
            ];
            doc "One controller tick, straight-line from the model terms to the commands: the gross-motion law of eq (13) with J_theta^-1 = adj/det and the singularity measure, e_bar of eq (18), the vibration law of eq (46)-(48) through M21+, and the voltages the integrator bound needs; every setting read from `x`.";
            fn control_tick = ControlTick(theta: NR, e: NF, theta_dot: NR, x: Control) tick fallible law [
                v_refg = "v_refg": NR x 1 "Gross-motion command.",
                v_reff = "v_reff": NR x 1 "Vibration command.",
                err = "err": NR x 1 "p_d − p.",
                chi2 = "chi2": NF x 1 "χ2 = e − ē.",
                e_bar = "e_bar": NF x 1 "ē of eq (18).",
                sigma = "sigma": 1 x 1 "σ̂ = 1/‖J_θ⁻¹‖_F.",
                vz_held = "vz_held": NR x 1 "Ω ∘ J_θ⁻¹ K_I z.",
                vz_step = "vz_step": NR x 1 "Ω ∘ J_θ⁻¹ K_I (p_d − p) Ts.",
                vchi_held = "vchi_held": NR x 1 "Ω ∘ M21⁺ K1 χ1.",
                vchi_step = "vchi_step": NR x 1 "Ω ∘ M21⁺ K1 χ2 Ts.",
            ];
            doc "`control_tick` with the spec's settings folded in (diagonal K_P, K_I, the drivers' Omega, Ts and the poles; physical time; e_bar of eq (18) with the desired slow acceleration): only the reference and the integrator state are read from `x`.";
            fn control_tick_spec = ControlTickSpec(theta: NR, e: NF, theta_dot: NR, x: Control) tick fallible law [
                v_refg = "v_refg": NR x 1 "Gross-motion command.",
                v_reff = "v_reff": NR x 1 "Vibration command.",
                err = "err": NR x 1 "p_d − p.",
                chi2 = "chi2": NF x 1 "χ2 = e − ē.",
                e_bar = "e_bar": NF x 1 "ē of eq (18).",
                sigma = "sigma": 1 x 1 "σ̂ = 1/‖J_θ⁻¹‖_F.",
                vz_held = "vz_held": NR x 1 "Ω ∘ J_θ⁻¹ K_I z.",
                vz_step = "vz_step": NR x 1 "Ω ∘ J_θ⁻¹ K_I (p_d − p) Ts.",
                vchi_held = "vchi_held": NR x 1 "Ω ∘ M21⁺ K1 χ1.",
                vchi_step = "vchi_step": NR x 1 "Ω ∘ M21⁺ K1 χ2 Ts.",
            ];
            doc "One pose-law tick from the model terms to the commands, straight-line (the settings read from `y`): J W^-1 J^T by LDL^T with its pivots guarded, sigma = ||(J W^-1 J^T)^-1||_F^(-1/2), J+ = W^-1 J^T (J W^-1 J^T)^-1, the gross-motion twist on SO(3), e_bar of eq (18) (K22 by LDL^T), the posture term (more than six joints), the full law's vibration command and chi1 from the gains the runtime designed, and the voltages the integrator bound needs.";
            fn pose_tick = PoseTick(theta: NR, e: NF, theta_dot: NR, y: Pose) pose_tick fallible pose [
                v_refg = "v_refg": NR x 1 "Gross-motion command.",
                v_reff = "v_reff": NR x 1 "Vibration command.",
                err = "err": 6 x 1 "[p_r − p; φ].",
                chi1_next = "chi1_next": NF x 1 "The next χ1.",
                e_bar = "e_bar": NF x 1 "ē of eq (18).",
                e_bar_rate = "e_bar_rate": NF x 1 "ē̇, filtered.",
                sigma = "sigma": 1 x 1 "σ̂ = ‖(J W⁻¹ Jᵀ)⁻¹‖_F^(−½).",
                vz_held = "vz_held": NR x 1 "Ω ∘ J⁺ [K_I,p z_p; J_r K_I,o z_o].",
                vz_step = "vz_step": NR x 1 "The same of [e_p; φ] Ts.",
                vchi_held = "vchi_held": NR x 1 "Ω ∘ K1 χ1.",
                vchi_step = "vchi_step": NR x 1 "Ω ∘ K1 (χ1_next − χ1).",
            ];
        }
    };
}

/// The type of an input argument in the trait (`NR`, `NF`: a vector; `Control`: the tick's
/// `ControlInput`).
macro_rules! input_ty {
    (Control) => { &$crate::ControlInput<NR, NF> };
    (Pose) => { &$crate::PoseInput<NR, NF> };
    (NR) => { &$crate::nalgebra::SVector<f64, NR> };
    (NF) => { &$crate::nalgebra::SVector<f64, NF> };
}

/// The type of an output (`M`, the tip dimension, is `NR` in the trait).
macro_rules! output_ty {
    (M, $c:tt) => { $crate::nalgebra::SMatrix<f64, NR, $c> };
    ($r:tt, M) => { $crate::nalgebra::SMatrix<f64, $r, NR> };
    ($r:tt, $c:tt) => { $crate::nalgebra::SMatrix<f64, $r, $c> };
}

/// One trait method per entry, by its form.
macro_rules! trait_method {
    (outputs infallible; $doc:literal; $name:ident($($arg:ident: $ty:ident),*) [$($out:ident: $r:tt x $c:tt),*]) => {
        #[doc = $doc]
        #[allow(clippy::too_many_arguments)]
        fn $name(&self, $($arg: input_ty!($ty),)* $($out: &mut output_ty!($r, $c)),*);
    };
    (outputs fallible; $doc:literal; $name:ident($($arg:ident: $ty:ident),*) [$($out:ident: $r:tt x $c:tt),*]) => {
        #[doc = $doc]
        #[allow(clippy::too_many_arguments)]
        fn $name(&self, $($arg: input_ty!($ty),)* $($out: &mut output_ty!($r, $c)),*) -> Result<(), $crate::Singular>;
    };
    (pair infallible; $doc:literal; $name:ident($($arg:ident: $ty:ident),*) [$($out:ident: $r:tt x $c:tt),*]) => {
        #[doc = $doc]
        #[doc = ""]
        #[doc = "Returns the pair of its two outputs."]
        fn $name(&self, $($arg: input_ty!($ty)),*) -> (f64, f64);
    };
    (terms fallible; $doc:literal; $name:ident($($arg:ident: $ty:ident),*) [$($out:ident: $r:tt x $c:tt),*]) => {
        #[doc = $doc]
        #[doc = ""]
        #[doc = "Writes the fields of [`ControlTerms`](crate::ControlTerms)."]
        fn $name(&self, $($arg: input_ty!($ty),)* out: &mut $crate::ControlTerms<NR, NF>) -> Result<(), $crate::Singular>;
    };
    (tick fallible; $doc:literal; $name:ident($($arg:ident: $ty:ident),*) [$($out:ident: $r:tt x $c:tt),*]) => {
        #[doc = $doc]
        #[doc = ""]
        #[doc = "Writes a [`ControlOutput`](crate::ControlOutput); `None` when the model has no such function (more joints than the generator's closed-form J_θ⁻¹ handles, or, for the spec-folded tick, drivers that are not constants): the runtime's controller then runs its reference implementation."]
        #[allow(unused_variables)]
        fn $name(&self, $($arg: input_ty!($ty),)* out: &mut $crate::ControlOutput<NR, NF>) -> Option<Result<(), $crate::Singular>> {
            None
        }
    };
    (pose_tick fallible; $doc:literal; $name:ident($($arg:ident: $ty:ident),*) [$($out:ident: $r:tt x $c:tt),*]) => {
        #[doc = $doc]
        #[doc = ""]
        #[doc = "Writes a [`PoseOutput`](crate::PoseOutput); `None` when the model has no such function (beyond the generator's size limit of the pose tick): the runtime's controller then runs its reference implementation."]
        #[allow(unused_variables)]
        fn $name(&self, $($arg: input_ty!($ty),)* out: &mut $crate::PoseOutput<NR, NF>) -> Option<Result<(), $crate::Singular>> {
            None
        }
    };
    (inherent $fall:ident; $($rest:tt)*) => {};
}

/// The trait method of an entry when its part is the one asked for.
macro_rules! trait_method_of {
    (dynamics dynamics; $($rest:tt)*) => { trait_method!($($rest)*); };
    (tip tip; $($rest:tt)*) => { trait_method!($($rest)*); };
    (law law; $($rest:tt)*) => { trait_method!($($rest)*); };
    (pose pose; $($rest:tt)*) => { trait_method!($($rest)*); };
    ($want:ident $part:ident; $($rest:tt)*) => {};
}

/// Callback of `model_functions!` (`model_functions!(trait_methods, PART)`): the model
/// methods of the trait of `PART` (`dynamics`: [`ArmModel`](crate::ArmModel); `tip`:
/// [`TipModel`](crate::TipModel); `law`: [`ControlModel`](crate::ControlModel); `pose`:
/// [`PoseModel`](crate::PoseModel)).
macro_rules! trait_methods {
    ($want:ident; $(
        doc $doc:literal;
        fn $name:ident = $id:ident($($arg:ident: $ty:ident),*) $form:ident $fall:ident $part:ident [
            $($out:ident = $ir:literal: $r:tt x $c:tt $odoc:literal $(in $field:ident)?),* $(,)?
        ] $(in $dfield:ident $ddoc:literal)?;
    )*) => {
        $( trait_method_of!($want $part; $form $fall; $doc; $name($($arg: $ty),*) [$($out: $r x $c),*]); )*
    };
}

/// `ControlTerms`, from the entry of form `terms`.
macro_rules! terms_struct {
    (terms; $($out:ident: $r:tt x $c:tt $odoc:literal),*) => {
        /// Everything one controller tick reads, filled by one generated straight-line
        /// function ([`ControlModel::control_terms`](crate::ControlModel::control_terms)) so
        /// that shared subexpressions are computed once. Its fields are the outputs of
        /// `control_terms` in [`functions`](crate::functions).
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct ControlTerms<const NR: usize, const NF: usize> {
            $( #[doc = $odoc] pub $out: output_ty!($r, $c), )*
        }

        impl<const NR: usize, const NF: usize> Default for ControlTerms<NR, NF> {
            #[inline]
            fn default() -> Self {
                ControlTerms { $( $out: $crate::nalgebra::SMatrix::zeros(), )* }
            }
        }
    };
    ($form:ident; $($rest:tt)*) => {};
}

/// Callback of `model_functions!`: `ControlTerms`.
macro_rules! control_terms {
    ($(
        doc $doc:literal;
        fn $name:ident = $id:ident($($arg:ident: $ty:ident),*) $form:ident $fall:ident $part:ident [
            $($out:ident = $ir:literal: $r:tt x $c:tt $odoc:literal $(in $field:ident)?),* $(,)?
        ] $(in $dfield:ident $ddoc:literal)?;
    )*) => {
        $( terms_struct!($form; $($out: $r x $c $odoc),*); )*
    };
}

macro_rules! dim {
    (NR) => {
        Dim::NR
    };
    (NF) => {
        Dim::NF
    };
    (NF2) => {
        Dim::NF2
    };
    (M) => {
        Dim::M
    };
    (3) => {
        Dim::Three
    };
    (6) => {
        Dim::Six
    };
    (Bodies) => {
        Dim::Bodies
    };
    (1) => {
        Dim::One
    };
}

macro_rules! input_desc {
    (Control) => {
        InputType::Control
    };
    (Pose) => {
        InputType::Pose
    };
    ($d:tt) => {
        InputType::Vector(dim!($d))
    };
}

macro_rules! form {
    (outputs) => {
        Form::Outputs
    };
    (pair) => {
        Form::Pair
    };
    (terms) => {
        Form::Terms
    };
    (tick) => {
        Form::Tick
    };
    (pose_tick) => {
        Form::PoseTick
    };
    (inherent) => {
        Form::Inherent
    };
}

macro_rules! fallible {
    (fallible) => {
        true
    };
    (infallible) => {
        false
    };
}

macro_rules! name_of {
    () => {
        None
    };
    ($f:ident) => {
        Some(stringify!($f))
    };
}

macro_rules! part {
    (dynamics) => {
        Part::Dynamics
    };
    (tip) => {
        Part::Tip
    };
    (law) => {
        Part::Law
    };
    (pose) => {
        Part::Pose
    };
}

/// Callback of `model_functions!`: [`FunctionId`] and [`FUNCTIONS`].
macro_rules! function_table {
    ($(
        doc $doc:literal;
        fn $name:ident = $id:ident($($arg:ident: $ty:ident),*) $form:ident $fall:ident $part:ident [
            $($out:ident = $ir:literal: $r:tt x $c:tt $odoc:literal $(in $field:ident)?),* $(,)?
        ] $(in $dfield:ident $ddoc:literal)?;
    )*) => {
        /// The entries of the table, in its order (`FUNCTIONS[id as usize]` is `id`'s).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum FunctionId {
            $( #[doc = $doc] $id, )*
        }

        /// The generated functions, in the order they are derived and emitted.
        pub const FUNCTIONS: &[FunctionDesc] = &[$(
            FunctionDesc {
                id: FunctionId::$id,
                name: stringify!($name),
                doc: $doc,
                inputs: &[$( InputDesc { name: stringify!($arg), ty: input_desc!($ty) } ),*],
                outputs: &[$(
                    OutputDesc {
                        arg: stringify!($out),
                        ir: $ir,
                        rows: dim!($r),
                        cols: dim!($c),
                        doc: $odoc,
                        data: name_of!($($field)?),
                    }
                ),*],
                fallible: fallible!($fall),
                form: form!($form),
                part: part!($part),
                data: name_of!($($dfield)?),
            }
        ),*];
    };
}

model_functions!(function_table);
