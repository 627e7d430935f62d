//! KUKA KRL PROGRAMS for a KR C4: a main program (`NAME.src`/`NAME.dat`)
//! that runs a BCO move to the initial configuration and calls modules
//! (`NAME_001.src`/`.dat`, …) holding the motions, each within a line
//! budget the controller loads comfortably.
//!
//! - Transits are `PTP` to axis-specific targets (degrees), exact stops at
//!   every waypoint: the validator proved the straight joint segments
//!   between waypoints, and approximating (`C_PTP`) would cut corners
//!   it never checked.
//! - Approach, extrusion and retreat are `LIN` to Cartesian `FRAME`s of the
//!   TCP in the robot base frame (mm, KUKA's A-B-C = Z-Y'-X'' Euler angles,
//!   degrees) at a constant `$VEL.CP`: a controller interpolates a LIN in
//!   Cartesian space, so the bead is laid at a steady speed, which dense
//!   joint moves (axis-percentage speeds) would not give. Interior points
//!   are approximated with `C_DIS`: they are collinear, so blending leaves
//!   the line unchanged and the TCP does not stop along the bar; a motion's
//!   last point is an exact stop, where the extruder switches.
//! - The extruder is `$OUT[n]`, set TRUE between the approach's end and the
//!   extrusion's first LIN, FALSE after its last: output statements stop the
//!   advance run, so they take effect with the robot at the node.
//!
//! The controller's `TOOL_DATA[t]` must hold the TCP in the flange frame
//! (written in the main program's header), and `BASE_DATA[b]` the robot
//! base (`--base 0`: `$NULLFRAME`, the robot root). Axis values are the
//! URDF's joint values in degrees: right for descriptions that follow
//! ROS-Industrial's KUKA conventions (zeros and directions of A1–A6 as the
//! controller's; `tests/krl.rs` pins the reference model to them).

use std::fmt::Write;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};

use crate::motion::MotionKind;
use crate::robot::{Configuration, JointMotion, Robot, DOF};
use crate::Named;

/// Lines per module at most (a KR C4 loads far larger files; smaller ones
/// keep the editor and the advance run responsive).
pub const DEFAULT_MODULE_LINES: usize = 4000;
/// Our own limit on a line's length, well under the controller's.
pub const MAX_LINE_CHARS: usize = 200;
/// KRL names: a letter first, then letters, digits or `_`, 24 at most.
pub const MAX_NAME_CHARS: usize = 24;

/// What the program is set up with.
#[derive(Clone, Debug, PartialEq)]
pub struct KrlSettings {
    /// Program name (the main module); modules are `NAME_001`, ….
    pub name: String,
    /// `TOOL_DATA[tool]`, 1–16.
    pub tool: u32,
    /// `BASE_DATA[base]`, 1–32, or 0 for the robot root (`$NULLFRAME`).
    pub base: u32,
    /// The extruder's digital output `$OUT[n]`, 1–4096.
    pub extruder_output: u32,
    /// Share of each axis' maximum speed and acceleration for PTP, (0, 1].
    pub speed_scale: f64,
    pub print_speed_m_s: f64,
    pub approach_speed_m_s: f64,
    pub tcp_accel_m_s2: f64,
    pub max_module_lines: usize,
}

/// Settings a controller would refuse, or a plan it cannot run.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum KrlError {
    #[error("--krl-name `{0}`: a KRL name is a letter, then letters, digits or `_`, at most 20 characters (modules add `_001`)")]
    Name(String),
    #[error("--tool {0}: KUKA tools are numbered 1–16")]
    Tool(u32),
    #[error("--base {0}: KUKA bases are numbered 1–32 (0: the robot root)")]
    Base(u32),
    #[error("--extruder-output {0}: digital outputs are numbered 1–4096")]
    Output(u32),
    #[error("--speed-scale {0}: must be in (0, 1]")]
    SpeedScale(f64),
    #[error(
        "{what} {value} mm/s: must be in (0, {max}] (the controller's $VEL.CP limit is 2 m/s)"
    )]
    Speed {
        what: &'static str,
        value: f64,
        max: f64,
    },
    #[error("--module-lines {0}: must be at least 100")]
    ModuleLines(usize),
    #[error("the robot has no link moved by its 6th joint (the flange)")]
    NoFlange,
}

impl KrlSettings {
    /// Checks every setting against what the controller accepts.
    pub fn validate(&self) -> Result<(), KrlError> {
        let n = &self.name;
        let ok = n.len() <= MAX_NAME_CHARS - 4
            && n.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok {
            return Err(KrlError::Name(n.clone()));
        }
        if !(1..=16).contains(&self.tool) {
            return Err(KrlError::Tool(self.tool));
        }
        if self.base > 32 {
            return Err(KrlError::Base(self.base));
        }
        if !(1..=4096).contains(&self.extruder_output) {
            return Err(KrlError::Output(self.extruder_output));
        }
        if !(self.speed_scale > 0.0 && self.speed_scale <= 1.0) {
            return Err(KrlError::SpeedScale(self.speed_scale));
        }
        for (what, v) in [
            ("--print-speed-mm-s", self.print_speed_m_s),
            ("--approach-speed-mm-s", self.approach_speed_m_s),
        ] {
            if !(v > 0.0 && v <= 2.0) {
                return Err(KrlError::Speed {
                    what,
                    value: v * 1e3,
                    max: 2000.0,
                });
            }
        }
        if self.max_module_lines < 100 {
            return Err(KrlError::ModuleLines(self.max_module_lines));
        }
        Ok(())
    }
}

/// A name a KRL program can have, from any text: non-name characters
/// become `_`, a leading digit gets a `P`, cut to fit `NAME_001`.
pub fn krl_name(text: &str) -> String {
    let mut s: String = text
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !s.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) {
        s.insert(0, 'P');
    }
    s.truncate(MAX_NAME_CHARS - 4);
    s
}

/// One file of the program.
#[derive(Clone, Debug, PartialEq)]
pub struct KrlFile {
    pub name: String,
    pub text: String,
}

/// A motion as the writer needs it.
pub struct KrlMotion<'a> {
    pub kind: MotionKind,
    pub element: Option<usize>,
    pub path: &'a [Configuration],
}

/// KUKA's frame values of a pose: X, Y, Z in mm; A, B, C in degrees with
/// R = Rz(A)·Ry(B)·Rx(C).
pub fn kuka_frame(pose: &Isometry3<f64>) -> [f64; 6] {
    let t = pose.translation.vector * 1e3;
    let r = pose.rotation.to_rotation_matrix();
    let m = r.matrix();
    let b = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
    let (a, c) = if m[(2, 0)].abs() < 1.0 - 1e-12 {
        (m[(1, 0)].atan2(m[(0, 0)]), m[(2, 1)].atan2(m[(2, 2)]))
    } else {
        // Gimbal lock (B = ±90°): A and C turn about one axis; put it all in A.
        ((-m[(0, 1)]).atan2(m[(1, 1)]), 0.0)
    };
    [
        t.x,
        t.y,
        t.z,
        a.to_degrees(),
        b.to_degrees(),
        c.to_degrees(),
    ]
}

/// The pose of KUKA frame values (inverse of [`kuka_frame`]).
pub fn pose_of_kuka_frame(f: &[f64; 6]) -> Isometry3<f64> {
    let r = Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), f[3].to_radians())
        * Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), f[4].to_radians())
        * Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), f[5].to_radians());
    Isometry3::from_parts(
        Translation3::new(f[0] * 1e-3, f[1] * 1e-3, f[2] * 1e-3),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// The link the 6th joint moves: KUKA's flange.
pub fn flange_link(robot: &Robot) -> Option<usize> {
    robot.links.iter().position(|l| {
        matches!(&l.parent, Some(p) if matches!(p.motion, JointMotion::Revolute { index, .. } if index == DOF - 1))
    })
}

/// `v` with `digits` decimals, never "-0.000".
fn fixed(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

fn axis_target(q: &Configuration) -> String {
    let mut s = String::from("{");
    for (k, v) in q.iter().enumerate() {
        let _ = write!(
            s,
            "{}A{} {}",
            if k > 0 { ", " } else { "" },
            k + 1,
            fixed(v.to_degrees(), 5)
        );
    }
    s.push('}');
    s
}

fn frame_target(f: &[f64; 6]) -> String {
    format!(
        "{{X {}, Y {}, Z {}, A {}, B {}, C {}}}",
        fixed(f[0], 4),
        fixed(f[1], 4),
        fixed(f[2], 4),
        fixed(f[3], 5),
        fixed(f[4], 5),
        fixed(f[5], 5)
    )
}

/// The file attributes, the DEF line, then the comments (only `&`
/// attributes go before a DEF).
fn header(name: &str, comment: &[String]) -> String {
    let mut s = String::from("&ACCESS RVP\n&REL 1\n");
    let _ = writeln!(s, "DEF {name}( )");
    for c in comment {
        let _ = writeln!(s, "; {c}");
    }
    s
}

fn dat(name: &str, body: &str) -> KrlFile {
    KrlFile {
        name: format!("{name}.dat"),
        text: format!("&ACCESS RVP\n&REL 1\nDEFDAT {name}\n{body}ENDDAT\n"),
    }
}

/// The program for `motions` (a complete plan, in execution order).
/// `summary` lines go into the main program's header.
pub fn write_krl(
    motions: &[KrlMotion],
    robot: &Robot,
    settings: &KrlSettings,
    summary: &[String],
) -> Result<Vec<KrlFile>, KrlError> {
    settings.validate()?;
    let flange = flange_link(robot).ok_or(KrlError::NoFlange)?;
    let q0 = motions
        .first()
        .and_then(|m| m.path.first())
        .copied()
        .unwrap_or(robot.initial_configuration);
    let poses = robot.link_poses(&q0);
    let tool = kuka_frame(&(poses[flange].inverse() * poses[robot.tcp_link]));
    let out = settings.extruder_output;
    let pct = (settings.speed_scale * 100.0).round().clamp(1.0, 100.0) as u32;

    // Body lines per motion, then modules filled up to the line budget.
    let mut last = q0;
    let mut blocks: Vec<Vec<String>> = Vec::with_capacity(motions.len());
    for (i, m) in motions.iter().enumerate() {
        let mut b = Vec::new();
        let what = match (m.kind, m.element) {
            (MotionKind::Transit, _) => format!("motion {i}: transit"),
            (k, Some(e)) => format!("motion {i}: {} of bar {e}", k.name()),
            (k, None) => format!("motion {i}: {}", k.name()),
        };
        b.push(format!("; {what}"));
        let targets: Vec<&Configuration> = m
            .path
            .iter()
            .filter(|q| {
                let new = crate::motion::max_joint_gap_rad(q, &last) > 1e-12;
                if new {
                    last = **q;
                }
                new
            })
            .collect();
        match m.kind {
            MotionKind::Transit => {
                b.extend((1..=DOF).map(|k| format!("$VEL_AXIS[{k}] = {pct}")));
                for q in targets {
                    b.push(format!("PTP {}", axis_target(q)));
                }
            }
            kind => {
                let speed = if kind == MotionKind::Extrusion {
                    settings.print_speed_m_s
                } else {
                    settings.approach_speed_m_s
                };
                if kind == MotionKind::Extrusion {
                    b.push(format!("$OUT[{out}] = TRUE"));
                }
                b.push(format!("$VEL.CP = {speed:.6}"));
                let n = targets.len();
                for (j, q) in targets.into_iter().enumerate() {
                    let f = kuka_frame(&robot.tcp_pose(q));
                    b.push(format!(
                        "LIN {}{}",
                        frame_target(&f),
                        if j + 1 < n { " C_DIS" } else { "" }
                    ));
                }
                if kind == MotionKind::Extrusion {
                    b.push(format!("$OUT[{out}] = FALSE"));
                }
            }
        }
        blocks.push(b);
    }
    let budget = settings.max_module_lines.saturating_sub(12);
    let mut modules: Vec<Vec<String>> = vec![Vec::new()];
    for b in blocks {
        let cur = modules.last_mut().unwrap();
        if !cur.is_empty() && cur.len() + b.len() > budget {
            modules.push(b);
        } else {
            cur.extend(b);
        }
    }
    let name = &settings.name;
    let mut files = Vec::new();
    // Main program.
    let mut main = header(name, summary);
    main.push_str(";FOLD INI\n  BAS (#INITMOV, 0)\n;ENDFOLD\n");
    let _ = writeln!(
        main,
        "; TOOL_DATA[{}] must be the TCP in the flange frame: {}",
        settings.tool,
        frame_target(&tool)
    );
    let _ = writeln!(main, "$TOOL = TOOL_DATA[{}]", settings.tool);
    if settings.base == 0 {
        main.push_str("$BASE = $NULLFRAME\n");
    } else {
        let _ = writeln!(
            main,
            "; BASE_DATA[{b}] must be the robot base: targets are in the robot base frame\n$BASE = BASE_DATA[{b}]",
            b = settings.base
        );
    }
    let _ = writeln!(main, "$OUT[{out}] = FALSE");
    for k in 1..=DOF {
        let _ = writeln!(main, "$VEL_AXIS[{k}] = {pct}");
        let _ = writeln!(main, "$ACC_AXIS[{k}] = {pct}");
    }
    let _ = writeln!(main, "$ACC.CP = {:.6}", settings.tcp_accel_m_s2);
    main.push_str("$APO.CDIS = 0.5\n");
    main.push_str("; BCO run: to the plan's initial configuration\nPTP XSTART\n");
    for k in 0..modules.len() {
        let _ = writeln!(main, "{name}_{:03}( )", k + 1);
    }
    let _ = writeln!(main, "$OUT[{out}] = FALSE\nEND");
    files.push(KrlFile {
        name: format!("{name}.src"),
        text: main,
    });
    files.push(dat(
        name,
        &format!("DECL AXIS XSTART = {}\n", axis_target(&q0)),
    ));
    for (k, lines) in modules.iter().enumerate() {
        let module = format!("{name}_{:03}", k + 1);
        let mut s = header(&module, &[format!("module {} of {}", k + 1, modules.len())]);
        for l in lines {
            s.push_str(l);
            s.push('\n');
        }
        s.push_str("END\n");
        files.push(KrlFile {
            name: format!("{module}.src"),
            text: s,
        });
        files.push(dat(&module, ""));
    }
    Ok(files)
}

/// A move as read back from a program.
#[derive(Clone, Debug, PartialEq)]
pub enum KrlMove {
    /// A PTP to axis values, degrees.
    Ptp {
        axes_deg: [f64; DOF],
        extruder_on: bool,
    },
    /// A LIN to a frame (mm, degrees).
    Lin {
        frame: [f64; 6],
        extruder_on: bool,
        approximated: bool,
    },
}

fn parse_aggregate(text: &str, keys: &[&str]) -> Option<Vec<f64>> {
    let inner = text.trim().strip_prefix('{')?.strip_suffix('}')?;
    let mut out = vec![f64::NAN; keys.len()];
    for part in inner.split(',') {
        let mut it = part.split_whitespace();
        let (k, v) = (it.next()?, it.next()?);
        let i = keys.iter().position(|x| *x == k)?;
        out[i] = v.parse().ok()?;
    }
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// Reads the moves of a program written by [`write_krl`], in execution
/// order, following the main program's module calls and the extruder
/// output. A small reader for round trips, not a KRL interpreter.
pub fn read_krl(
    files: &[KrlFile],
    main: &str,
    extruder_output: u32,
) -> Result<Vec<KrlMove>, String> {
    let find = |n: &str| files.iter().find(|f| f.name == n).map(|f| &f.text);
    let out_on = format!("$OUT[{extruder_output}] = TRUE");
    let out_off = format!("$OUT[{extruder_output}] = FALSE");
    let mut moves = Vec::new();
    let mut on = false;
    let mut read =
        |name: &str, moves: &mut Vec<KrlMove>, calls: &mut Vec<String>| -> Result<(), String> {
            let text = find(&format!("{name}.src")).ok_or(format!("{name}.src is missing"))?;
            let dat = find(&format!("{name}.dat")).cloned().unwrap_or_default();
            for (ln, raw) in text.lines().enumerate() {
                let line = raw.split(';').next().unwrap_or("").trim();
                let bad = || format!("{name}.src line {}: cannot read `{raw}`", ln + 1);
                if line == out_on {
                    on = true;
                } else if line == out_off {
                    on = false;
                } else if let Some(rest) = line.strip_prefix("PTP ") {
                    let agg = if rest.trim().starts_with('{') {
                        rest.trim().to_string()
                    } else {
                        // A declared point: DECL AXIS NAME = {…} in the .dat.
                        let decl = format!("DECL AXIS {} = ", rest.trim());
                        dat.lines()
                            .find_map(|l| l.strip_prefix(&decl))
                            .ok_or_else(bad)?
                            .to_string()
                    };
                    let v = parse_aggregate(&agg, &["A1", "A2", "A3", "A4", "A5", "A6"])
                        .ok_or_else(bad)?;
                    moves.push(KrlMove::Ptp {
                        axes_deg: std::array::from_fn(|k| v[k]),
                        extruder_on: on,
                    });
                } else if let Some(rest) = line.strip_prefix("LIN ") {
                    let (agg, approximated) = match rest.strip_suffix(" C_DIS") {
                        Some(a) => (a, true),
                        None => (rest, false),
                    };
                    let v =
                        parse_aggregate(agg, &["X", "Y", "Z", "A", "B", "C"]).ok_or_else(bad)?;
                    moves.push(KrlMove::Lin {
                        frame: std::array::from_fn(|k| v[k]),
                        extruder_on: on,
                        approximated,
                    });
                } else if let Some(call) = line.strip_suffix("( )") {
                    if !call.contains(' ') && !call.starts_with("DEF") {
                        calls.push(call.to_string());
                    }
                }
            }
            Ok(())
        };
    let mut calls = Vec::new();
    read(main, &mut moves, &mut calls)?;
    // The main program's own moves come first (the BCO run), then each call.
    for c in calls {
        let mut nested = Vec::new();
        read(&c, &mut moves, &mut nested)?;
        if !nested.is_empty() {
            return Err(format!("{c}.src calls further modules"));
        }
    }
    Ok(moves)
}

/// What a controller's editor would reject in a program written by
/// [`write_krl`]: unbalanced DEF/END, DEFDAT/ENDDAT or FOLD/ENDFOLD, a DEF
/// whose name is not its file's, calls to missing modules, identifiers
/// neither KRL's, a system variable's, nor declared, long lines, modules
/// over `max_lines`.
pub fn check_krl_syntax(files: &[KrlFile], max_lines: usize) -> Vec<String> {
    const KEYWORDS: [&str; 8] = [
        "PTP",
        "LIN",
        "C_DIS",
        "BAS",
        "TRUE",
        "FALSE",
        "TOOL_DATA",
        "BASE_DATA",
    ];
    let mut problems = Vec::new();
    let modules: Vec<&str> = files
        .iter()
        .filter_map(|f| f.name.strip_suffix(".src"))
        .collect();
    for f in files {
        let lines: Vec<&str> = f.text.lines().collect();
        if lines.len() > max_lines {
            problems.push(format!(
                "{}: {} lines (limit {max_lines})",
                f.name,
                lines.len()
            ));
        }
        let (stem, is_src) = match (f.name.strip_suffix(".src"), f.name.strip_suffix(".dat")) {
            (Some(s), _) => (s, true),
            (_, Some(s)) => (s, false),
            _ => {
                problems.push(format!("{}: neither .src nor .dat", f.name));
                continue;
            }
        };
        let mut depth_def = 0i32;
        let mut depth_fold = 0i32;
        let mut declared: Vec<String> = Vec::new();
        if is_src {
            if let Some(d) = files.iter().find(|g| g.name == format!("{stem}.dat")) {
                for l in d.text.lines() {
                    if let Some(rest) = l.trim().strip_prefix("DECL AXIS ") {
                        declared.push(rest.split_whitespace().next().unwrap_or("").to_string());
                    }
                }
            } else {
                problems.push(format!("{}: no {stem}.dat beside it", f.name));
            }
        }
        for (ln, raw) in lines.iter().enumerate() {
            let at = format!("{} line {}", f.name, ln + 1);
            if raw.chars().count() > MAX_LINE_CHARS {
                problems.push(format!(
                    "{at}: {} characters (limit {MAX_LINE_CHARS})",
                    raw.chars().count()
                ));
            }
            let t = raw.trim();
            if t.starts_with(";FOLD") {
                depth_fold += 1;
                continue;
            }
            if t.starts_with(";ENDFOLD") {
                depth_fold -= 1;
                continue;
            }
            let code = t.split(';').next().unwrap_or("").trim();
            if code.is_empty() || code.starts_with('&') {
                continue;
            }
            let first = code
                .split(|c: char| c == ' ' || c == '(')
                .next()
                .unwrap_or("");
            match (is_src, first) {
                (true, "DEF") => {
                    depth_def += 1;
                    let n = code[3..]
                        .trim()
                        .trim_end_matches("( )")
                        .trim_end_matches("()")
                        .trim();
                    if n != stem {
                        problems.push(format!("{at}: DEF {n} in a file named {stem}"));
                    }
                }
                (true, "END") => depth_def -= 1,
                (false, "DEFDAT") => {
                    depth_def += 1;
                    if code[6..].trim() != stem {
                        problems.push(format!(
                            "{at}: DEFDAT {} in a file named {stem}",
                            code[6..].trim()
                        ));
                    }
                }
                (false, "ENDDAT") => depth_def -= 1,
                (false, "DECL") => {}
                (false, _) => problems.push(format!("{at}: `{code}` in a data list")),
                (true, _) => {
                    if depth_def != 1 {
                        problems.push(format!("{at}: a statement outside DEF … END"));
                    }
                    // Identifiers: system variables ($…), enum values (#…),
                    // keywords, declared points, modules.
                    let words = code
                        .split(|c: char| {
                            !(c.is_ascii_alphanumeric()
                                || c == '_'
                                || c == '$'
                                || c == '#'
                                || c == '.')
                        })
                        .filter(|w| {
                            !w.is_empty()
                                && !w.starts_with(|c: char| {
                                    c.is_ascii_digit() || c == '-' || c == '.'
                                })
                        });
                    for w in words {
                        let known = w.starts_with('$')
                            || w.starts_with('#')
                            || KEYWORDS.contains(&w)
                            || (w.len() == 2
                                && w.starts_with('A')
                                && w[1..].parse::<u8>().is_ok_and(|d| (1..=6).contains(&d)))
                            || ["X", "Y", "Z", "A", "B", "C"].contains(&w)
                            || declared.iter().any(|d| d == w)
                            || modules.contains(&w);
                        if !known {
                            problems.push(format!("{at}: `{w}` is not declared"));
                        }
                    }
                }
            }
            if depth_def < 0 || depth_def > 1 {
                problems.push(format!(
                    "{at}: unbalanced {}",
                    if is_src { "DEF/END" } else { "DEFDAT/ENDDAT" }
                ));
            }
        }
        if depth_def != 0 {
            problems.push(format!(
                "{}: {} not closed",
                f.name,
                if is_src { "DEF" } else { "DEFDAT" }
            ));
        }
        if depth_fold != 0 {
            problems.push(format!("{}: FOLD/ENDFOLD unbalanced", f.name));
        }
    }
    problems
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kuka_abc_round_trips_and_matches_the_zyx_convention() {
        // A = 90° alone turns x onto y.
        let p = pose_of_kuka_frame(&[1.0, 2.0, 3.0, 90.0, 0.0, 0.0]);
        let x = p.rotation * nalgebra::Vector3::x();
        assert!((x - nalgebra::Vector3::y()).norm() < 1e-12);
        assert!((p.translation.vector - nalgebra::Vector3::new(1e-3, 2e-3, 3e-3)).norm() < 1e-15);
        for f in [
            [10.0, -20.0, 30.0, 12.0, -34.0, 56.0],
            [0.0, 0.0, 0.0, -170.0, 80.0, 179.0],
        ] {
            let back = kuka_frame(&pose_of_kuka_frame(&f));
            for k in 0..6 {
                assert!((back[k] - f[k]).abs() < 1e-9, "{f:?} → {back:?}");
            }
        }
        // Gimbal lock still gives the same rotation.
        let g = pose_of_kuka_frame(&[0.0, 0.0, 0.0, 30.0, 90.0, 20.0]);
        let back = pose_of_kuka_frame(&kuka_frame(&g));
        assert!(back.rotation.angle_to(&g.rotation) < 1e-9);
    }

    #[test]
    fn names_are_made_krl_safe() {
        assert_eq!(krl_name("duck"), "duck");
        assert_eq!(krl_name("3d-frame.v2"), "P3d_frame_v2");
        assert_eq!(krl_name("a_very_long_structure_name_indeed").len(), 20);
    }
}
