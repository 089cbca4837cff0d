//! The `urdf_import` and `experiment_loader` targets' logic, as plain functions with no
//! libFuzzer dependency and only `flebot-urdf` and `flebot-model-spec` behind them, so that
//! the stable replay tests (`urdf/tests/urdf/fuzz_corpus.rs`)
//! run exactly the code the cargo-fuzz targets run.
//!
//! `urdf_import` is structure-aware: the input's bytes choose a URDF (links, joints, their
//! names, kinds, parents and numbers, mimics) and the import's options (flexible links,
//! locks, the tip) from tables of the values that break importers (names that sanitise alike
//! or are too long or are keywords, 0, negative and absurd numbers, malformed number lists,
//! loops and second parents), so that most inputs are URDFs the reader takes and the import
//! itself is what is fuzzed. The property: the import returns normally, and what it writes
//! loads, checks without errors, and exports to a URDF that parses.
#![allow(dead_code)]

use std::fmt::Write as _;

/// The input's bytes, read one choice at a time; once they run out, a fixed stream that
/// makes the common choices (so that a short input is a plain URDF, not a degenerate one).
pub struct Bytes<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Bytes<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Bytes { data, at: 0 }
    }
    pub fn byte(&mut self) -> u8 {
        let b = self
            .data
            .get(self.at)
            .copied()
            .unwrap_or((self.at.wrapping_mul(37).wrapping_add(11) % 251) as u8 | 1);
        self.at += 1;
        b
    }
    /// One of `n` (n > 0).
    pub fn pick(&mut self, n: usize) -> usize {
        self.byte() as usize % n
    }
    pub fn done(&self) -> bool {
        self.at >= self.data.len()
    }
    /// One of `n` from the input only (`None` once it has run out).
    pub fn pick_input(&mut self, n: usize) -> Option<usize> {
        (!self.done()).then(|| self.pick(n))
    }
}

const NAMES: &[&str] = &[
    "l",
    "l-1",
    "l.1",
    "l 1",
    "l_1",
    "fn",
    "base",
    "o_l",
    "R_l",
    "1st",
    "",
    "_",
    "j",
    "a_very_long_name_that_goes_on_and_on_past_the_sixty_four_bytes_a_spec_allows_for_names",
    "&amp;",
    "tip",
    "Psi_j",
    "L_l",
    "l_y",
    "ünï",
    "sin",
];

const NUMBERS: &[&str] = &[
    "0", "1", "-1", "0.1", "-0.25", "0.5", "2", "1e-9", "1e-300", "1e300", "-1e300", "3.5e7",
    "1e-12", "nan", "inf", "0.3", "-0.7", "1e6", "7", "", "1 2", "x",
];

/// How many of [`NUMBERS`] parse as one number (the rest are malformed lists).
const WELL_FORMED: usize = 19;

fn number(b: &mut Bytes) -> &'static str {
    // Mostly plain numbers: the hostile ones one time in sixteen.
    match b.pick(64) {
        0 => NUMBERS[b.pick(NUMBERS.len())],
        1..=3 => NUMBERS[b.pick(WELL_FORMED)],
        _ => ["0", "0.1", "0.2", "-0.15", "0.3", "1", "0.05", "-0.4"][b.pick(8)],
    }
}

fn triple(b: &mut Bytes) -> String {
    match b.pick(256) {
        0 => number(b).to_string(),
        1 => format!("{} {}", number(b), number(b)),
        2 => format!("{} {} {} {}", number(b), number(b), number(b), number(b)),
        _ => format!("{} {} {}", number(b), number(b), number(b)),
    }
}

fn name(b: &mut Bytes, prefix: &str, k: usize) -> String {
    match b.pick(8) {
        0 => format!("{prefix}{}", NAMES[b.pick(NAMES.len())]),
        _ => format!("{prefix}{k}"),
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('"', "&quot;")
}

fn inertial(b: &mut Bytes, out: &mut String) {
    match b.pick(6) {
        0 => {}
        1 => out.push_str("<inertial><mass value=\"0\"/><inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/></inertial>"),
        _ => {
            let m = if b.pick(3) == 0 { number(b) } else { "1.5" };
            let diag = ["0.01", "0.012", "0.015", "0.011", "0", "1", "3"];
            let n = if b.pick(8) == 0 { 7 } else { 4 };
            let (x, y, z) = (diag[b.pick(n)], diag[b.pick(n)], diag[b.pick(n)]);
            let off = if b.pick(3) == 0 { number(b) } else { "0" };
            let _ = write!(
                out,
                "<inertial><origin xyz=\"{}\" rpy=\"{}\"/><mass value=\"{m}\"/><inertia ixx=\"{x}\" ixy=\"{off}\" ixz=\"0\" iyy=\"{y}\" iyz=\"0\" izz=\"{z}\"/></inertial>",
                triple(b),
                triple(b)
            );
        }
    }
}

/// The URDF text and the import's options an input stands for.
pub fn urdf_case(data: &[u8]) -> (String, flebot_urdf::ImportOptions) {
    let mut b = Bytes::new(data);
    let n_links = 1 + b.pick(10).max(b.pick(10));
    let mut links = Vec::new();
    let mut s = String::from("<?xml version=\"1.0\"?>\n<robot name=\"fuzz\">\n");
    for k in 0..n_links {
        let l = name(&mut b, "l", k);
        let _ = write!(s, "<link name=\"{}\">", escape(&l));
        inertial(&mut b, &mut s);
        s.push_str("</link>\n");
        links.push(l);
    }
    let mut joints = Vec::new();
    for k in 1..n_links {
        let kinds = [
            "revolute",
            "revolute",
            "revolute",
            "revolute",
            "revolute",
            "revolute",
            "revolute",
            "revolute",
            "continuous",
            "continuous",
            "fixed",
            "fixed",
            "fixed",
            "prismatic",
            "floating",
            "planar",
        ];
        let kind = kinds[b.pick(kinds.len()) % if b.pick(4) == 0 { 16 } else { 13 }];
        // A chain mostly, a tree (a parent before) often, any link sometimes (loops, second
        // parents).
        let parent = match b.pick(32) {
            0 => b.pick(n_links),
            1..=2 => b.pick(k),
            _ => k - 1,
        };
        let child = if b.pick(16) == 0 { b.pick(n_links) } else { k };
        let j = name(&mut b, "j", k);
        let _ = write!(
            s,
            "<joint name=\"{}\" type=\"{kind}\"><parent link=\"{}\"/><child link=\"{}\"/><origin xyz=\"{}\" rpy=\"{}\"/><axis xyz=\"{}\"/><limit lower=\"-3\" upper=\"3\" effort=\"{}\" velocity=\"{}\"/>",
            escape(&j),
            escape(&links[parent]),
            escape(&links[child]),
            triple(&mut b),
            triple(&mut b),
            ["0 0 1", "0 1 0", "1 0 0"][b.pick(3)].to_string()
                + if b.pick(64) == 0 { " 0" } else { "" },
            number(&mut b),
            number(&mut b),
        );
        if !joints.is_empty() && b.pick(6) == 0 {
            let leader: &String = &joints[b.pick(joints.len())];
            let _ = write!(
                s,
                "<mimic joint=\"{}\" multiplier=\"{}\" offset=\"{}\"/>",
                escape(leader),
                number(&mut b),
                number(&mut b)
            );
        }
        s.push_str("</joint>\n");
        joints.push(j);
    }
    // A tool off the last link, so that the default tip is not on the last joint's axis.
    let _ = write!(
        s,
        "<link name=\"tool\">{}</link>\n<joint name=\"tool_joint\" type=\"fixed\"><parent link=\"{}\"/><child link=\"tool\"/><origin xyz=\"0.1 0.05 0.02\" rpy=\"0 0 0\"/></joint>\n</robot>\n",
        if b.pick(2) == 0 { "" } else { "<inertial><mass value=\"0.5\"/><inertia ixx=\"0.001\" ixy=\"0\" ixz=\"0\" iyy=\"0.001\" iyz=\"0\" izz=\"0.001\"/></inertial>" },
        escape(&links[n_links - 1])
    );
    let mut opts = flebot_urdf::ImportOptions::new("fuzz.urdf");
    while let Some(choice) = b.pick_input(4) {
        match choice {
            0 if !links.is_empty() => {
                let l = &links[b.pick(links.len())];
                let ei = ["20", "1e300", "1e-300", "5,7", "10,10,3"][b.pick(5)];
                if let Ok(f) = flebot_urdf::parse_flexible(&format!("{l}={ei}")) {
                    opts.flexible.push(f);
                }
            }
            1 if !joints.is_empty() => {
                let j = &joints[b.pick(joints.len())];
                let v = ["", "=0.5", "=-1", "=1e300", "=0"][b.pick(5)];
                if let Ok(l) = flebot_urdf::parse_lock(&format!("{j}{v}")) {
                    opts.lock.push(l);
                }
            }
            2 if !links.is_empty() => opts.tip = Some(links[b.pick(links.len())].clone()),
            _ => break,
        }
    }
    (s, opts)
}

/// Structure-aware URDF import: never a panic; what is written loads, checks without
/// errors, and exports to a URDF that parses.
pub fn urdf_import(data: &[u8]) {
    let (text, opts) = urdf_case(data);
    urdf_text(&text, &opts);
}

/// Bytes as a URDF text itself (lossy UTF-8), imported with no options.
pub fn urdf_raw(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    urdf_text(&text, &flebot_urdf::ImportOptions::new("fuzz.urdf"));
}

fn urdf_text(text: &str, opts: &flebot_urdf::ImportOptions) {
    let Ok(u) = flebot_urdf::parse("fuzz.urdf", text) else {
        return;
    };
    let imported = match flebot_urdf::import(&u, opts) {
        Ok(i) => i,
        // The import's own check caught a spec that does not load: a bug all the same.
        Err(e @ flebot_urdf::UrdfError::Unsound { .. }) => panic!("{e}\n{text}"),
        Err(_) => return,
    };
    let toml = imported.to_toml();
    let spec = match flebot_model_spec::load("fuzz.toml", &toml) {
        Ok(s) => s,
        Err(e) => panic!("import wrote a spec that does not load:\n{e}\n{toml}\n{text}"),
    };
    let errors: Vec<String> = flebot_model_spec::units::check(&spec)
        .iter()
        .filter(|d| d.severity == flebot_model_spec::Severity::Error)
        .map(|d| d.to_string())
        .collect();
    assert!(errors.is_empty(), "{errors:?}\n{toml}");
    if let Ok(xml) = flebot_urdf::export(&spec) {
        if let Err(e) = flebot_urdf::parse("again.urdf", &xml) {
            panic!("export wrote a URDF that does not parse: {e}\n{xml}");
        }
    }
}

/// Bytes (lossy UTF-8) → the experiment loader; when it loads, what it promises holds: the
/// limits of `flebot_model_spec::experiment` (trials, T, hold, the sweep's points) and
/// finite numbers.
pub fn experiment_loader(data: &[u8]) {
    use flebot_model_spec::experiment as x;
    let text = String::from_utf8_lossy(data);
    if let Ok(e) = x::load("fuzz.toml", &text) {
        assert!(
            (1..=x::MAX_TRIALS).contains(&e.trials),
            "{} trials",
            e.trials
        );
        assert!(
            e.t_motion.is_finite() && e.t_motion <= x::MAX_T,
            "T {}",
            e.t_motion
        );
        assert!(
            e.hold.is_finite() && (0.0..=x::MAX_HOLD).contains(&e.hold),
            "hold {}",
            e.hold
        );
        if let Some(s) = &e.sweep {
            assert!(s.points() <= x::MAX_SWEEP_POINTS, "{} points", s.points());
        }
        // Each deflection of the paper's figures once.
        let names = &e.deflection_figures;
        for (i, (n, _)) in names.iter().enumerate() {
            assert!(!names[..i].iter().any(|(m, _)| m == n), "`{n}` twice");
        }
    }
}
