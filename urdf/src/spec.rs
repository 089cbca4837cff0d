//! The spec an import builds, as data ([`SpecDoc`]), and its TOML text, written by `toml_edit`:
//! values are `toml_edit` values (strings quoted and escaped by the library), comments are
//! decor (made one line each here, the only text this module writes itself). Expressions are
//! written as TOML literal strings (`'j1_x'`) when they can be (the spec's habit: literal
//! strings map an expression's error back to its column exactly), numbers in their shortest
//! round-trip form.

use toml_edit::{Array, ArrayOfTables, DocumentMut, InlineTable, Item, Table, Value};

/// A parameter: `name = { value, unit, source }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: String,
    pub value: f64,
    pub unit: String,
    pub source: String,
}

/// `[[chain.joints]]` (with its axis) or `[[chain.fixed]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub comment: String,
    pub name: String,
    pub parent: String,
    /// Expressions.
    pub xyz: [String; 3],
    pub rpy: [f64; 3],
    /// `Some(axis)` for a joint.
    pub axis: Option<[f64; 3]>,
}

/// `[[chain.beams]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Beam {
    pub comment: String,
    pub name: String,
    pub parent: String,
    /// Expressions.
    pub length: String,
    pub ei_y: String,
    pub ei_z: String,
    pub gj: Option<String>,
    /// Coordinate names.
    pub y: String,
    pub z: String,
    pub twist: Option<String>,
}

/// `[[bodies]]` on a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Comment lines before the entry's header (a note about what precedes it).
    pub note: Vec<String>,
    pub comment: String,
    pub name: String,
    pub frame: String,
    /// Expressions.
    pub mass: String,
    pub position: [String; 3],
    pub inertia: Option<[[String; 3]; 3]>,
}

/// A whole spec as an import writes it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpecDoc {
    /// Comment lines at the top.
    pub header: Vec<String>,
    pub name: String,
    pub title: String,
    pub coordinates_comment: String,
    pub joints: Vec<String>,
    pub deflections: Vec<String>,
    pub parameters: Vec<Param>,
    pub tip_comment: String,
    pub tip: String,
    /// `beam_rotation = "cayley"` in `[chain]`.
    pub cayley: bool,
    /// `task = "pose"` in `[chain]` (issue 26).
    pub pose: bool,
    pub joint_frames: Vec<Frame>,
    pub fixed_frames: Vec<Frame>,
    pub beams: Vec<Beam>,
    pub bodies: Vec<Body>,
    /// Comment lines after the bodies (what was left out after the last one).
    pub after_bodies: Vec<String>,
    /// `[rotors]`: its comment and one expression per joint.
    pub rotors: Option<(String, Vec<String>)>,
    pub energy_comment: String,
    pub gravity: [String; 3],
    pub actuators_comment: Vec<String>,
    pub psi: Vec<String>,
    pub omega: Vec<String>,
    pub controller_comment: Vec<String>,
    pub ts: Param,
    pub scale: String,
    pub poles: Vec<[f64; 2]>,
    pub kp: Vec<f64>,
    pub ki: Vec<f64>,
    pub voltage_limit: f64,
    /// `posture` and `posture_gain` (a redundant pose task's spare joints, issue 26).
    pub posture: Option<(Vec<f64>, f64)>,
}

impl Default for Param {
    fn default() -> Self {
        Param {
            name: String::new(),
            value: 0.0,
            unit: String::new(),
            source: String::new(),
        }
    }
}

/// A comment's text on one line.
pub fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

fn comments(lines: &[String]) -> String {
    lines
        .iter()
        .map(|l| format!("# {}\n", one_line(l)))
        .collect()
}

/// An expression as a TOML literal string when it can be one, else a basic string.
fn expr(text: &str) -> Value {
    let literal = !text.contains('\'') && !text.chars().any(char::is_control);
    match format!("'{text}'").parse::<Value>() {
        Ok(v) if literal && v.as_str() == Some(text) => v,
        _ => Value::from(text),
    }
}

/// A finite number in its shortest round-trip form (`1e-7`, `15.0`).
fn float(x: f64) -> Value {
    match crate::num(x).parse::<Value>() {
        Ok(v) if v.as_float() == Some(if x == 0.0 { 0.0 } else { x }) => v,
        _ => Value::from(x),
    }
}

fn exprs<'a>(items: impl IntoIterator<Item = &'a String>) -> Value {
    Value::Array(items.into_iter().map(|s| expr(s)).collect::<Array>())
}

fn floats(items: &[f64]) -> Value {
    Value::Array(items.iter().map(|x| float(*x)).collect::<Array>())
}

fn names<'a>(items: impl IntoIterator<Item = &'a String>) -> Value {
    Value::Array(
        items
            .into_iter()
            .map(|s| Value::from(s.as_str()))
            .collect::<Array>(),
    )
}

fn inline(pairs: Vec<(&str, Value)>) -> Value {
    let mut t = InlineTable::new();
    for (k, v) in pairs {
        t.insert(k, v);
    }
    t.fmt();
    Value::InlineTable(t)
}

/// A table of `pairs`, its first key preceded by `comment` lines.
fn table(comment: &str, pairs: Vec<(&str, Value)>) -> Table {
    let mut t = Table::new();
    let first = pairs.first().map(|(k, _)| k.to_string());
    for (k, v) in pairs {
        t.insert(k, Item::Value(v));
    }
    if let (Some(k), false) = (first, comment.is_empty()) {
        if let Some(mut key) = t.key_mut(&k) {
            key.leaf_decor_mut().set_prefix(comment);
        }
    }
    t
}

fn param_value(p: &Param) -> Value {
    inline(vec![
        ("value", float(p.value)),
        ("unit", Value::from(p.unit.as_str())),
        ("source", Value::from(p.source.as_str())),
    ])
}

fn frame_table(f: &Frame) -> Table {
    let rpy: Vec<String> = f.rpy.iter().map(|x| crate::num(*x)).collect();
    let mut pairs = vec![
        ("name", Value::from(f.name.as_str())),
        ("parent", Value::from(f.parent.as_str())),
        (
            "origin",
            inline(vec![("xyz", exprs(&f.xyz)), ("rpy", exprs(&rpy))]),
        ),
    ];
    if let Some(a) = f.axis {
        pairs.push(("axis", floats(&a)));
    }
    table(&comments(std::slice::from_ref(&f.comment)), pairs)
}

fn beam_table(b: &Beam) -> Table {
    let mut defl = vec![
        ("y", Value::from(b.y.as_str())),
        ("z", Value::from(b.z.as_str())),
    ];
    if let Some(t) = &b.twist {
        defl.push(("twist", Value::from(t.as_str())));
    }
    let mut pairs = vec![
        ("name", Value::from(b.name.as_str())),
        ("parent", Value::from(b.parent.as_str())),
        ("length", expr(&b.length)),
        ("deflections", inline(defl)),
        ("rotation", Value::from("free")),
        (
            "ei",
            inline(vec![("y", expr(&b.ei_y)), ("z", expr(&b.ei_z))]),
        ),
    ];
    if let Some(g) = &b.gj {
        pairs.push(("gj", expr(g)));
    }
    table(&comments(std::slice::from_ref(&b.comment)), pairs)
}

fn body_table(b: &Body) -> Table {
    let mut pairs = vec![
        ("name", Value::from(b.name.as_str())),
        ("mass", expr(&b.mass)),
        ("frame", Value::from(b.frame.as_str())),
        ("position", exprs(&b.position)),
    ];
    if let Some(i) = &b.inertia {
        let rows: Array = i.iter().map(exprs).collect();
        pairs.push(("inertia", Value::Array(rows)));
    }
    let mut t = table(&comments(std::slice::from_ref(&b.comment)), pairs);
    if !b.note.is_empty() {
        t.decor_mut()
            .set_prefix(format!("\n{}\n", comments(&b.note)));
    }
    t
}

fn array_of(tables: impl IntoIterator<Item = Table>) -> Item {
    let mut a = ArrayOfTables::new();
    for t in tables {
        a.push(t);
    }
    Item::ArrayOfTables(a)
}

impl SpecDoc {
    /// The spec's TOML text.
    pub fn to_toml(&self) -> String {
        let mut doc = DocumentMut::new();
        let mut model = table(
            "",
            vec![
                ("name", Value::from(self.name.as_str())),
                ("title", Value::from(self.title.as_str())),
            ],
        );
        model
            .decor_mut()
            .set_prefix(format!("{}\n", comments(&self.header)));
        doc.insert("model", Item::Table(model));
        doc.insert(
            "coordinates",
            Item::Table(table(
                &comments(std::slice::from_ref(&self.coordinates_comment)),
                vec![
                    ("joints", names(&self.joints)),
                    ("deflections", names(&self.deflections)),
                ],
            )),
        );
        let params = self
            .parameters
            .iter()
            .map(|p| (p.name.as_str(), param_value(p)))
            .collect();
        doc.insert("parameters", Item::Table(table("", params)));
        let mut chain = table(
            &comments(std::slice::from_ref(&self.tip_comment)),
            vec![("tip", Value::from(self.tip.as_str()))],
        );
        if self.cayley {
            chain.insert("beam_rotation", Item::Value(Value::from("cayley")));
        }
        if self.pose {
            chain.insert("task", Item::Value(Value::from("pose")));
        }
        for (key, item) in [
            (
                "joints",
                self.joint_frames
                    .iter()
                    .map(frame_table)
                    .collect::<Vec<_>>(),
            ),
            ("fixed", self.fixed_frames.iter().map(frame_table).collect()),
            ("beams", self.beams.iter().map(beam_table).collect()),
        ] {
            if !item.is_empty() {
                chain.insert(key, array_of(item));
            }
        }
        doc.insert("chain", Item::Table(chain));
        doc.insert("bodies", array_of(self.bodies.iter().map(body_table)));
        let mut after = if self.after_bodies.is_empty() {
            None
        } else {
            Some(format!("\n{}\n", comments(&self.after_bodies)))
        };
        if let Some((comment, inertia)) = &self.rotors {
            let mut t = table(
                &comments(std::slice::from_ref(comment)),
                vec![("inertia", exprs(inertia))],
            );
            if let Some(a) = after.take() {
                t.decor_mut().set_prefix(a);
            }
            doc.insert("rotors", Item::Table(t));
        }
        let mut energy = table(
            &comments(std::slice::from_ref(&self.energy_comment)),
            vec![("gravity", exprs(&self.gravity))],
        );
        if let Some(a) = after.take() {
            energy.decor_mut().set_prefix(a);
        }
        doc.insert("energy", Item::Table(energy));
        doc.insert(
            "actuators",
            Item::Table(table(
                &comments(&self.actuators_comment),
                vec![("psi", exprs(&self.psi)), ("omega", exprs(&self.omega))],
            )),
        );
        let poles: Array = self.poles.iter().map(|p| floats(p)).collect();
        doc.insert(
            "controller",
            Item::Table(table(
                &comments(&self.controller_comment),
                vec![
                    ("Ts", param_value(&self.ts)),
                    ("scale", expr(&self.scale)),
                    ("poles", Value::Array(poles)),
                    ("KP", floats(&self.kp)),
                    ("KI", floats(&self.ki)),
                    ("voltage_limit", float(self.voltage_limit)),
                ]
                .into_iter()
                .chain(self.posture.iter().flat_map(|(theta, gain)| {
                    [("posture", floats(theta)), ("posture_gain", float(*gain))]
                }))
                .collect(),
            )),
        );
        // Tables in the order they were inserted (arrays of tables element by element).
        let mut position = 0;
        set_positions(doc.as_table_mut(), &mut position);
        doc.to_string()
    }
}

fn set_positions(t: &mut Table, position: &mut isize) {
    t.set_position(Some(*position));
    *position += 1;
    for (_, item) in t.iter_mut() {
        match item {
            Item::Table(sub) => set_positions(sub, position),
            Item::ArrayOfTables(a) => {
                for sub in a.iter_mut() {
                    set_positions(sub, position);
                }
            }
            _ => {}
        }
    }
}
