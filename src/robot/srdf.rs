//! The parts of an SRDF the planner uses: `disable_collisions` pairs and the
//! `group_state` named [`INITIAL_STATE`] (the initial configuration).

use std::path::{Path, PathBuf};

use super::RobotError;

/// Name of the `group_state` read as the initial configuration.
pub const INITIAL_STATE: &str = "initial";

pub(crate) struct Srdf {
    pub path: PathBuf,
    pub robot_name: String,
    pub disabled_pairs: Vec<(String, String)>,
    pub initial_state: Option<Vec<(String, f64)>>,
}

pub(crate) fn read_srdf(text: &str, path: &Path) -> Result<Srdf, RobotError> {
    let err = |reason: String| RobotError::Srdf {
        file: path.to_path_buf(),
        reason,
    };
    let doc = roxmltree::Document::parse(text).map_err(|e| err(e.to_string()))?;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(err(format!(
            "the root element is <{}>, not <robot>",
            root.tag_name().name()
        )));
    }
    let attr = |n: roxmltree::Node, a: &str| -> Result<String, RobotError> {
        n.attribute(a).map(str::to_string).ok_or_else(|| {
            err(format!(
                "<{}> at line {} has no `{a}` attribute",
                n.tag_name().name(),
                doc.text_pos_at(n.range().start).row
            ))
        })
    };
    let mut disabled_pairs = Vec::new();
    let mut initial_state = None;
    for n in root.children().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "disable_collisions" => disabled_pairs.push((attr(n, "link1")?, attr(n, "link2")?)),
            "group_state" if n.attribute("name") == Some(INITIAL_STATE) => {
                let mut values = Vec::new();
                for j in n
                    .children()
                    .filter(|c| c.is_element() && c.tag_name().name() == "joint")
                {
                    let name = attr(j, "name")?;
                    let raw = attr(j, "value")?;
                    let v: f64 = raw
                        .trim()
                        .parse()
                        .ok()
                        .filter(|v: &f64| v.is_finite())
                        .ok_or_else(|| err(format!("group_state `{INITIAL_STATE}`, joint `{name}`: value `{raw}` is not a number")))?;
                    values.push((name, v));
                }
                initial_state = Some(values);
            }
            _ => {}
        }
    }
    Ok(Srdf {
        path: path.to_path_buf(),
        robot_name: root.attribute("name").unwrap_or_default().to_string(),
        disabled_pairs,
        initial_state,
    })
}

/// Finds the SRDF of a URDF file: `STEM.srdf` beside it or in `../srdf/`,
/// else the one SRDF in `../srdf/` whose robot name equals the URDF's.
pub(crate) fn find_srdf(urdf_path: &Path, urdf_text: &str) -> Option<PathBuf> {
    let dir = urdf_path.parent()?;
    let stem = urdf_path.file_stem()?.to_str()?;
    let srdf_dir = dir.join("..").join("srdf");
    for candidate in [
        dir.join(format!("{stem}.srdf")),
        srdf_dir.join(format!("{stem}.srdf")),
    ] {
        if candidate.is_file() {
            return Some(candidate);
        }
    }
    let urdf_name = roxmltree::Document::parse(urdf_text)
        .ok()?
        .root_element()
        .attribute("name")?
        .to_string();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&srdf_dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "srdf"))
        .collect();
    entries.sort();
    entries.into_iter().find(|p| {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|t| read_srdf(&t, p).ok())
            .is_some_and(|s| s.robot_name == urdf_name)
    })
}
