//! Walks the TOML document (with spans on every value), parses the expressions, then resolves
//! names, detects cycles and checks shapes and settings. Collects every error it can find.
//!
//! One function per section ([`sections`], [`controller`]) reads the document; [`resolve`]
//! then works on what they found; the dimensional and constant checks run on the built
//! [`Spec`], whose parameters and `controller.Ts` keep where their unit strings are.

mod chain;
mod controller;
pub(crate) mod cx;
mod resolve;
mod sections;

use toml::de::DeTable;

use crate::diag::{ErrorKind, Severity, Source, Span, SpecError};
use crate::expr::Expr;
use crate::{Actuators, Body, Controller, Parameter, Spec};
use cx::Cx;
use cx::{Coordinates, RawDef};
use sections::{Energy, Model, RawPrinted};

/// What the sections hold, read but not yet resolved.
struct Sections {
    model: Model,
    coords: Coordinates,
    parameters: Vec<Parameter>,
    defs: Vec<RawDef>,
    tip: Vec<Expr>,
    chain: Option<chain::ChainOut>,
    bodies: Vec<Body>,
    rotors: Vec<Expr>,
    energy: Energy,
    actuators: Option<Actuators>,
    controller: Option<Controller>,
    printed: Option<RawPrinted>,
}

pub(crate) fn load(source: Source) -> Result<Spec, SpecError> {
    let mut cx = Cx::new(&source);
    let root = match DeTable::parse(&source.text) {
        Ok(t) => t,
        Err(e) => {
            let span = e.span().map(Span::from).unwrap_or_default();
            let msg = e.message().trim().to_string();
            cx.error(ErrorKind::TomlSyntax, span, format!("TOML: {msg}"));
            return Err(SpecError {
                diagnostics: cx.diags,
            });
        }
    };
    let mut s = read_sections(&mut cx, root.get_ref());
    if cx.has_errors() {
        return Err(SpecError {
            diagnostics: cx.diags,
        });
    }
    let mut scope = resolve::base_scope(&s);
    let base = scope.clone();
    let defs = std::mem::take(&mut s.defs);
    let definitions = resolve::model(&mut cx, &s, defs, &mut scope);
    let printed = s
        .printed
        .take()
        .map(|p| resolve::printed(&mut cx, &base, p));
    if cx.has_errors() {
        return Err(SpecError {
            diagnostics: cx.diags,
        });
    }
    let (Some(elastic), Some(controller)) = (s.energy.elastic, s.controller) else {
        // Unreachable: a missing key was reported as an error above.
        return Err(SpecError {
            diagnostics: cx.diags,
        });
    };
    let spec = Spec {
        source: source.clone(),
        name: s.model.name,
        title: s.model.title,
        reference: s.model.reference,
        joints: s.coords.joints,
        deflections: s.coords.deflections,
        parameters: s.parameters,
        definitions,
        tip: s.tip,
        bodies: s.bodies,
        rotors: s.rotors,
        elastic,
        gravity: s.energy.gravity,
        actuators: s.actuators,
        controller,
        printed,
        first_order_kinematics: s.chain.as_ref().is_some_and(|c| c.chain.first_order),
        chain: s.chain.map(|c| c.chain),
        warnings: cx.diags,
    };
    checked(spec)
}

/// Every section, in file-format order (the order of the diagnostics).
fn read_sections(cx: &mut Cx, root: &DeTable<'_>) -> Sections {
    cx.check_keys(root, "the spec", &sections::SECTIONS);
    let model = sections::model(cx, root);
    let coords = sections::coordinates(cx, root);
    let parameters = sections::parameters(cx, root);
    let mut defs = sections::definitions(cx, root);
    let chain = chain::chain(cx, root, &coords);
    let kinematics_tip = sections::kinematics(cx, root, chain.is_some());
    let pose = chain.as_ref().and_then(|c| c.chain.pose);
    if let (Some(span), Some(_)) = (pose, &kinematics_tip) {
        cx.error_help(
            ErrorKind::Shape,
            span,
            "chain.task = \"pose\" needs the tip to be the frame chain.tip, and [kinematics] gives another tip",
            "remove [kinematics] tip (the pose task is the frame chain.tip: its origin and its rotation)",
        );
    }
    let tip = match (kinematics_tip, &chain) {
        (Some(tip), _) => tip,
        (None, Some(c)) => {
            let f = c.chain.frames.iter().find(|f| f.name == c.chain.tip);
            let span = f.map_or(Span::default(), |f| f.span);
            let b = chain::Build { span };
            (0..3)
                .map(|k| b.index(&chain::origin_name(&c.chain.tip), k))
                .collect()
        }
        (None, None) => Vec::new(),
    };
    let m = if tip.is_empty() {
        coords.n_r
    } else {
        tip.len()
    };
    // The task's dimension: the tip's, or six for a pose task.
    let task = if pose.is_some() { 6 } else { m };
    if pose.is_some() && task < coords.n_r && !controller::has_posture(root) {
        cx.push(
            crate::diag::Severity::Warning,
            ErrorKind::Shape,
            pose.unwrap_or_default(),
            format!(
                "the pose task has 6 coordinates and there are {} joints, and [controller] gives no posture: the pose law takes the weighted minimum-velocity solution and leaves the spare joints' self-motion free (under gravity it drifts)",
                coords.n_r
            ),
            Some("give [controller] posture = [rad, one per joint] and posture_gain = k0 (1/s): the spare joints are drawn to the posture in the null space of the pose Jacobian (DESIGN 3e)".into()),
        );
    }
    if pose.is_some() && task > coords.n_r {
        cx.error_help(
            ErrorKind::Shape,
            pose.unwrap_or_default(),
            format!(
                "chain.task = \"pose\" has 6 task coordinates and there are {} joints: the pose cannot be controlled",
                coords.n_r
            ),
            "a pose task needs at least six joints; a position task (the default) needs as many joints as tip coordinates",
        );
    }
    if pose.is_none() && !tip.is_empty() && coords.n_r > 0 && m != coords.n_r {
        let span = tip.first().map_or(Span::default(), |e| e.span);
        cx.push(
            crate::diag::Severity::Warning,
            ErrorKind::Shape,
            span,
            format!(
                "the tip has {m} coordinates and there are {} joints: the model functions are generated, but not the controller's tick, and the generated model does not implement ArmModel",
                coords.n_r
            ),
            Some("the Cartesian controller and the plant need as many tip coordinates as joints (J_theta square)".into()),
        );
    }
    let frames: Vec<String> = chain
        .iter()
        .flat_map(|c| c.chain.frames.iter().map(|f| f.name.clone()))
        .collect();
    let bodies = sections::bodies(cx, root, m, &frames);
    let rotors = sections::rotors(cx, root, coords.n_r);
    let beams = chain.as_ref().and_then(|c| c.elastic.clone());
    let energy = sections::energy(cx, root, coords.n_f, m, beams);
    if let Some(c) = &chain {
        defs.extend(c.defs.iter().cloned());
    }
    let actuators = sections::actuators(cx, root, coords.n_r);
    let controller = controller::controller(cx, root, coords.n_f, task, coords.n_r, pose);
    let printed = sections::printed(cx, root);
    Sections {
        model,
        coords,
        parameters,
        defs,
        tip,
        chain,
        bodies,
        rotors,
        energy,
        actuators,
        controller,
        printed,
    }
}

/// The dimensional analysis of the model (what the code is generated from) and the constant
/// checks: their errors fail the load, their warnings join the spec's. The printed
/// transcription's dimensional findings are `units::check`'s warnings.
fn checked(mut spec: Spec) -> Result<Spec, SpecError> {
    let dimension_errors = crate::units::check_model(&spec);
    if !dimension_errors.is_empty() {
        let mut diagnostics = spec.warnings;
        diagnostics.extend(dimension_errors);
        return Err(SpecError { diagnostics });
    }
    // Constants that are not finite, and physical values out of range.
    let (errors, warnings): (Vec<_>, Vec<_>) = crate::consts::check(&spec)
        .into_iter()
        .partition(|d| d.severity == Severity::Error);
    spec.warnings.extend(warnings);
    if !errors.is_empty() {
        let mut diagnostics = spec.warnings;
        diagnostics.extend(errors);
        return Err(SpecError { diagnostics });
    }
    Ok(spec)
}
