//! A robot back to URDF text: the links with their collision primitives and
//! the joints, so that a fitted envelope can be saved, read and reviewed.

use std::fmt::Write;

use nalgebra::Isometry3;

use super::{Geometry, JointMotion, Robot};

fn origin_attrs(o: &Isometry3<f64>) -> String {
    let t = o.translation.vector;
    let (r, p, y) = o.rotation.euler_angles();
    let angle = |v: f64| {
        let s = format!("{:.12}", v);
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_string()
        } else {
            s.to_string()
        }
    };
    format!(
        "xyz=\"{} {} {}\" rpy=\"{} {} {}\"",
        m(t.x),
        m(t.y),
        m(t.z),
        angle(r),
        angle(p),
        angle(y)
    )
}

/// Lengths are written to 0.1 µm: finer than anything the collision model resolves.
fn m(v: f64) -> String {
    let s = format!("{:.7}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

impl Robot {
    /// URDF text of this robot: kinematics as loaded, collision shapes as
    /// primitives and meshes by the names they were loaded with (see
    /// [`Robot::hull_stl_files`]), `header` as a comment.
    pub fn to_urdf_string(&self, header: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "<?xml version=\"1.0\"?>\n<!--\n{}\n-->",
            header.trim_end()
        );
        let _ = writeln!(s, "<robot name=\"{}\">", self.name);
        for link in &self.links {
            if link.collision.is_empty() {
                let _ = writeln!(s, "  <link name=\"{}\"/>", link.name);
                continue;
            }
            let _ = writeln!(s, "  <link name=\"{}\">", link.name);
            for c in &link.collision {
                let geometry = match &c.geometry {
                    Geometry::Box { half_extents_m: h } => format!(
                        "<box size=\"{} {} {}\"/>",
                        m(2.0 * h[0]),
                        m(2.0 * h[1]),
                        m(2.0 * h[2])
                    ),
                    Geometry::Cylinder {
                        radius_m,
                        half_length_m,
                    } => format!(
                        "<cylinder radius=\"{}\" length=\"{}\"/>",
                        m(*radius_m),
                        m(2.0 * half_length_m)
                    ),
                    Geometry::Capsule {
                        radius_m,
                        half_length_m,
                    } => format!(
                        "<capsule radius=\"{}\" length=\"{}\"/>",
                        m(*radius_m),
                        m(2.0 * half_length_m)
                    ),
                    Geometry::Sphere { radius_m } => {
                        format!("<sphere radius=\"{}\"/>", m(*radius_m))
                    }
                    Geometry::ConvexHull { mesh, .. } => {
                        format!("<mesh filename=\"{mesh}\"/>")
                    }
                };
                let _ = writeln!(
                    s,
                    "    <collision><origin {}/><geometry>{geometry}</geometry></collision>",
                    origin_attrs(&c.origin)
                );
            }
            let _ = writeln!(s, "  </link>");
        }
        for link in &self.links {
            let Some(p) = &link.parent else { continue };
            let parent = &self.links[p.link].name;
            match &p.motion {
                JointMotion::Fixed => {
                    let _ = writeln!(
                        s,
                        "  <joint name=\"{}\" type=\"fixed\">\n    <origin {}/>\n    <parent link=\"{parent}\"/>\n    <child link=\"{}\"/>\n  </joint>",
                        p.joint_name,
                        origin_attrs(&p.origin),
                        link.name
                    );
                }
                JointMotion::Revolute { index, axis } => {
                    let l = self.limits[*index];
                    let _ = writeln!(
                        s,
                        "  <joint name=\"{}\" type=\"revolute\">\n    <origin {}/>\n    <parent link=\"{parent}\"/>\n    <child link=\"{}\"/>\n    <axis xyz=\"{} {} {}\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"0\" velocity=\"{}\"/>\n  </joint>",
                        p.joint_name,
                        origin_attrs(&p.origin),
                        link.name,
                        axis.x,
                        axis.y,
                        axis.z,
                        l.lower_rad,
                        l.upper_rad,
                        l.velocity_rad_s
                    );
                }
            }
        }
        s.push_str("</robot>\n");
        s
    }

    /// Every convex hull shape as (its mesh name, a binary STL of its hull
    /// in metres), in link order: written beside the URDF under those names,
    /// they load back as the same shapes. `None` if one spans no volume.
    pub fn hull_stl_files(&self) -> Option<Vec<(String, Vec<u8>)>> {
        let mut out = Vec::new();
        for link in &self.links {
            for c in &link.collision {
                if let Geometry::ConvexHull { mesh, points_m } = &c.geometry {
                    out.push((mesh.clone(), super::stl::hull_stl(points_m)?));
                }
            }
        }
        Some(out)
    }
}
