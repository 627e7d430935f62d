//! URDF → kinematic tree, with collision shapes (primitives and STL meshes).

use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use super::{
    CollisionGeometry, Geometry, JointLimit, JointMotion, Link, LinkParent, MeshSource, RobotError,
    DOF,
};

/// The parts of a URDF the planner uses.
pub(crate) struct Tree {
    pub name: String,
    pub links: Vec<Link>,
    pub joint_names: Vec<String>,
    pub limits: [JointLimit; DOF],
    pub tcp_link: usize,
}

/// Pose of a URDF `origin` (xyz in metres, fixed-axis roll–pitch–yaw in radians).
fn pose_of(o: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = o.xyz.0;
    let [r, p, yw] = o.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yw),
    )
}

/// The links of a URDF as a tree: names, each child's joint, and a
/// breadth-first order from the root (parents before children).
struct LinkGraph<'u> {
    by_name: HashMap<&'u str, usize>,
    /// child link → the joint that moves it
    parent_joint: HashMap<usize, usize>,
    /// Breadth-first from the root; `order[0]` is the root.
    order: Vec<usize>,
    /// URDF link index → index in `order`.
    new_index: Vec<usize>,
}

/// The movable joints on the chain root → TCP.
struct Chain {
    /// URDF joint index → joint index in the chain.
    index: HashMap<usize, usize>,
    names: Vec<String>,
    limits: Vec<JointLimit>,
}

pub(crate) fn read_tree(
    text: &str,
    file: &Path,
    meshes: MeshSource,
    tcp_name: &str,
) -> Result<Tree, RobotError> {
    let urdf = urdf_rs::read_from_string(text).map_err(|e| RobotError::Urdf {
        file: file.to_path_buf(),
        reason: e.to_string(),
    })?;
    if urdf.links.is_empty() {
        return Err(RobotError::Urdf {
            file: file.to_path_buf(),
            reason: "it has no <link>".into(),
        });
    }
    let g = link_graph(&urdf, file)?;
    let tcp_old = *g.by_name.get(tcp_name).ok_or_else(|| RobotError::Urdf {
        file: file.to_path_buf(),
        reason: format!("it has no TCP link `{tcp_name}`"),
    })?;
    let chain = chain_to(&urdf, file, &g, tcp_old, tcp_name)?;
    let links = g
        .order
        .iter()
        .map(|&old| read_link(&urdf, file, meshes, &g, &chain, old, tcp_name))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Tree {
        name: urdf.name.clone(),
        links,
        joint_names: chain.names,
        limits: chain.limits.try_into().expect("DOF limits checked"),
        tcp_link: g.new_index[tcp_old],
    })
}

fn link_graph<'u>(urdf: &'u urdf_rs::Robot, file: &Path) -> Result<LinkGraph<'u>, RobotError> {
    let mut by_name: HashMap<&str, usize> = HashMap::new();
    for (i, l) in urdf.links.iter().enumerate() {
        if by_name.insert(l.name.as_str(), i).is_some() {
            return Err(RobotError::field(
                file,
                format!("link `{}`", l.name),
                "defined twice",
            ));
        }
    }
    // child link → joint
    let mut parent_joint: HashMap<usize, usize> = HashMap::new();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); urdf.links.len()];
    for (j, joint) in urdf.joints.iter().enumerate() {
        let item = format!("joint `{}`", joint.name);
        let parent = *by_name.get(joint.parent.link.as_str()).ok_or_else(|| {
            RobotError::field(
                file,
                &item,
                format!("parent link `{}` does not exist", joint.parent.link),
            )
        })?;
        let child = *by_name.get(joint.child.link.as_str()).ok_or_else(|| {
            RobotError::field(
                file,
                &item,
                format!("child link `{}` does not exist", joint.child.link),
            )
        })?;
        if parent_joint.insert(child, j).is_some() {
            return Err(RobotError::field(
                file,
                &item,
                format!("link `{}` already has a parent joint", joint.child.link),
            ));
        }
        children[parent].push(child);
    }
    let roots: Vec<usize> = (0..urdf.links.len())
        .filter(|i| !parent_joint.contains_key(i))
        .collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots.iter().map(|&i| urdf.links[i].name.as_str()).collect();
        return Err(RobotError::Urdf {
            file: file.to_path_buf(),
            reason: format!(
                "the links must form one tree, but {} have no parent: {}",
                names.len(),
                names.join(", ")
            ),
        });
    }
    // Breadth-first order from the root: parents before children.
    let mut order = Vec::with_capacity(urdf.links.len());
    let mut queue = VecDeque::from([roots[0]]);
    while let Some(l) = queue.pop_front() {
        order.push(l);
        queue.extend(children[l].iter().copied());
    }
    if order.len() != urdf.links.len() {
        return Err(RobotError::Urdf {
            file: file.to_path_buf(),
            reason: "the joints form a cycle".into(),
        });
    }
    let mut new_index = vec![0usize; urdf.links.len()];
    for (k, &l) in order.iter().enumerate() {
        new_index[l] = k;
    }
    Ok(LinkGraph {
        by_name,
        parent_joint,
        order,
        new_index,
    })
}

/// The movable joints from the root to `tcp_old`, with their limits; the
/// planner needs exactly [`DOF`] of them.
fn chain_to(
    urdf: &urdf_rs::Robot,
    file: &Path,
    g: &LinkGraph,
    tcp_old: usize,
    tcp_name: &str,
) -> Result<Chain, RobotError> {
    let mut path = Vec::new();
    let mut l = tcp_old;
    while let Some(&j) = g.parent_joint.get(&l) {
        path.push(j);
        l = g.by_name[urdf.joints[j].parent.link.as_str()];
    }
    path.reverse();
    let mut chain_index: HashMap<usize, usize> = HashMap::new();
    let mut joint_names = Vec::new();
    let mut limits = Vec::new();
    for &j in &path {
        let joint = &urdf.joints[j];
        let item = format!("joint `{}`", joint.name);
        match joint.joint_type {
            urdf_rs::JointType::Fixed => {}
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                let (lo, hi) = if joint.joint_type == urdf_rs::JointType::Continuous {
                    (-2.0 * std::f64::consts::PI, 2.0 * std::f64::consts::PI)
                } else {
                    (joint.limit.lower, joint.limit.upper)
                };
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(RobotError::field(
                        file,
                        &item,
                        format!("limit lower={lo} upper={hi} is not a finite interval with lower < upper"),
                    ));
                }
                chain_index.insert(j, joint_names.len());
                joint_names.push(joint.name.clone());
                limits.push(JointLimit {
                    lower_rad: lo,
                    upper_rad: hi,
                    velocity_rad_s: joint.limit.velocity.max(0.0),
                });
            }
            ref other => {
                return Err(RobotError::field(
                    file,
                    &item,
                    format!(
                        "{other:?} joints are not supported (revolute, continuous and fixed are)"
                    ),
                ))
            }
        }
    }
    if joint_names.len() != DOF {
        return Err(RobotError::Urdf {
            file: file.to_path_buf(),
            reason: format!(
                "the chain from `{}` to `{tcp_name}` has {} movable joints; the planner needs {DOF}",
                urdf.links[g.order[0]].name,
                joint_names.len()
            ),
        });
    }
    Ok(Chain {
        index: chain_index,
        names: joint_names,
        limits,
    })
}

/// URDF link `old` with its parent joint and collision geometry.
fn read_link(
    urdf: &urdf_rs::Robot,
    file: &Path,
    meshes: MeshSource,
    g: &LinkGraph,
    chain: &Chain,
    old: usize,
    tcp_name: &str,
) -> Result<Link, RobotError> {
    let ul = &urdf.links[old];
    let parent = match g.parent_joint.get(&old) {
        None => None,
        Some(&j) => {
            let joint = &urdf.joints[j];
            let motion = match chain.index.get(&j) {
                Some(&index) => {
                    let a = Vector3::from(joint.axis.xyz.0);
                    let axis = Unit::try_new(a, 1e-9).ok_or_else(|| {
                        RobotError::field(
                            file,
                            format!("joint `{}`", joint.name),
                            "axis has zero length",
                        )
                    })?;
                    JointMotion::Revolute { index, axis }
                }
                None if joint.joint_type == urdf_rs::JointType::Fixed => JointMotion::Fixed,
                None => {
                    return Err(RobotError::field(
                        file,
                        format!("joint `{}`", joint.name),
                        format!("movable, but not on the chain to the TCP `{tcp_name}`"),
                    ))
                }
            };
            Some(LinkParent {
                link: g.new_index[g.by_name[joint.parent.link.as_str()]],
                joint_name: joint.name.clone(),
                origin: pose_of(&joint.origin),
                motion,
            })
        }
    };
    let mut collision = Vec::new();
    for c in &ul.collision {
        let geometry = read_geometry(&c.geometry, file, &ul.name, meshes)?;
        collision.push(CollisionGeometry {
            origin: pose_of(&c.origin),
            geometry,
        });
    }
    Ok(Link {
        name: ul.name.clone(),
        parent,
        collision,
    })
}

fn positive(v: f64, file: &Path, link: &str, what: &str) -> Result<f64, RobotError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(RobotError::field(
            file,
            format!("link `{link}` collision {what}"),
            format!("{v} is not a positive length"),
        ))
    }
}

fn read_geometry(
    g: &urdf_rs::Geometry,
    file: &Path,
    link: &str,
    meshes: MeshSource,
) -> Result<Geometry, RobotError> {
    Ok(match g {
        urdf_rs::Geometry::Box { size } => {
            let [x, y, z] = size.0;
            Geometry::Box {
                half_extents_m: [
                    positive(x, file, link, "box size")? / 2.0,
                    positive(y, file, link, "box size")? / 2.0,
                    positive(z, file, link, "box size")? / 2.0,
                ],
            }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius_m: positive(*radius, file, link, "cylinder radius")?,
            half_length_m: positive(*length, file, link, "cylinder length")? / 2.0,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius_m: positive(*radius, file, link, "capsule radius")?,
            half_length_m: positive(*length, file, link, "capsule length")? / 2.0,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere {
            radius_m: positive(*radius, file, link, "sphere radius")?,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let scale = scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]);
            for s in scale {
                positive(s, file, link, "mesh scale")?;
            }
            let points_m = read_mesh_points(filename, file, meshes)?
                .into_iter()
                .map(|p| [p[0] * scale[0], p[1] * scale[1], p[2] * scale[2]])
                .collect();
            Geometry::ConvexHull {
                mesh: filename.clone(),
                points_m,
            }
        }
    })
}

/// The vertices of a mesh reference: an embedded file by its name, or a
/// file (see [`resolve_mesh`]).
fn read_mesh_points(
    filename: &str,
    file: &Path,
    meshes: MeshSource,
) -> Result<Vec<[f64; 3]>, RobotError> {
    let err = |reason: String| RobotError::Mesh {
        file: file.to_path_buf(),
        mesh: filename.to_string(),
        reason,
    };
    let is_stl = |p: &Path| {
        p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("stl"))
    };
    if !is_stl(Path::new(filename)) {
        return Err(err("only STL collision meshes are supported".into()));
    }
    match meshes {
        MeshSource::None => Err(err("meshes are not allowed here".into())),
        MeshSource::Embedded(files) => {
            let (_, bytes) = files
                .iter()
                .find(|(name, _)| *name == filename)
                .ok_or_else(|| err("not among the embedded meshes".into()))?;
            super::stl::stl_points(bytes).map_err(err)
        }
        MeshSource::Dir(dir) => {
            let path = resolve_mesh(filename, dir).map_err(err)?;
            let bytes =
                std::fs::read(&path).map_err(|e| err(format!("{}: {e}", path.display())))?;
            super::stl::stl_points(&bytes).map_err(|r| err(format!("{}: {r}", path.display())))
        }
    }
}

/// Resolves a mesh reference: a path relative to the URDF's directory
/// `dir`, `file://…`, or `package://NAME/…` (NAME looked up among the
/// directory's ancestors).
fn resolve_mesh(filename: &str, dir: &Path) -> Result<PathBuf, String> {
    let path = if let Some(rest) = filename.strip_prefix("file://") {
        PathBuf::from(rest)
    } else if let Some(rest) = filename.strip_prefix("package://") {
        let (package, inner) = rest.split_once('/').unwrap_or((rest, ""));
        let root = dir
            .ancestors()
            .find(|a| a.file_name().is_some_and(|n| n == package))
            .ok_or_else(|| {
                format!(
                    "package `{package}` is not a directory above {}",
                    dir.display()
                )
            })?;
        root.join(inner)
    } else {
        dir.join(filename)
    };
    if !path.is_file() {
        return Err(format!("{} does not exist", path.display()));
    }
    Ok(path)
}

/// The collision meshes a URDF file loads, each by the reference the URDF
/// makes to it and the file it resolves to (see [`resolve_mesh`]), once
/// each, in the order the URDF names them.
pub(crate) fn collision_mesh_files(
    text: &str,
    file: &Path,
) -> Result<Vec<(String, PathBuf)>, RobotError> {
    let urdf = urdf_rs::read_from_string(text).map_err(|e| RobotError::Urdf {
        file: file.to_path_buf(),
        reason: e.to_string(),
    })?;
    let dir = file.parent().unwrap_or(Path::new(""));
    let mut out: Vec<(String, PathBuf)> = Vec::new();
    for link in &urdf.links {
        for c in &link.collision {
            if let urdf_rs::Geometry::Mesh { filename, .. } = &c.geometry {
                if out.iter().any(|(n, _)| n == filename) {
                    continue;
                }
                let path = resolve_mesh(filename, dir).map_err(|reason| RobotError::Mesh {
                    file: file.to_path_buf(),
                    mesh: filename.clone(),
                    reason,
                })?;
                out.push((filename.clone(), path));
            }
        }
    }
    Ok(out)
}
