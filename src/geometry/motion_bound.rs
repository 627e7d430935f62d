//! MOTIONBOUND: how far (mm) any point of each robot body can move along a
//! straight joint-space segment, per unit of the segment's parameter,
//! measured at the segment's start.
//!
//! A point `p` of a body moves at `Σ_k |q̇_k| · dist(p, axis_k)`. The
//! configuration-free lever of [`super::RobotBodies::body_levers_mm`]
//! bounds `dist(p, axis_k)` over every configuration; at a given start it
//! is at most the distance of the body's bounding sphere centre from axis
//! k plus the sphere's radius, and along the segment that distance changes
//! only through the joints between k and the body (the joints before k move
//! the axis and the body together; k itself turns the body about it), each
//! by at most its lever times its turn. The smaller of the two bounds
//! holds, joint by joint, for the whole segment; near a joint's axis it is
//! much the smaller, so conservative advancement takes longer steps.

use nalgebra::{Isometry3, Point3, Unit, Vector3};

use super::robot_bodies::RobotBodies;
use crate::robot::{JointMotion, Robot, DOF};

/// The actuated joints' axes, and which joints lie beyond which.
#[derive(Clone, Debug)]
pub struct JointAxes {
    /// Per joint: the child link (whose frame is the joint frame) and the
    /// axis in that frame.
    axes: [(usize, Unit<Vector3<f64>>); DOF],
    /// `beyond[k][j]`: joint j moves with joint k (its child link descends
    /// from joint k's), j ≠ k.
    beyond: [[bool; DOF]; DOF],
    /// Per body: its link and bounding sphere in the link frame (m).
    spheres: Vec<(usize, Point3<f64>, f64)>,
}

impl JointAxes {
    /// `None` when the robot does not have exactly one revolute joint per index.
    pub fn new(robot: &Robot, bodies: &RobotBodies) -> Option<Self> {
        let mut axes = [None; DOF];
        for (l, link) in robot.links.iter().enumerate() {
            if let Some(p) = &link.parent {
                if let JointMotion::Revolute { index, axis } = p.motion {
                    if index >= DOF || axes[index].replace((l, axis)).is_some() {
                        return None;
                    }
                }
            }
        }
        if axes.iter().any(Option::is_none) {
            return None;
        }
        let axes = axes.map(|a| a.expect("checked"));
        let mut beyond = [[false; DOF]; DOF];
        for k in 0..DOF {
            for j in 0..DOF {
                beyond[k][j] = j != k && robot.is_descendant(axes[j].0, axes[k].0);
            }
        }
        let spheres = bodies
            .bodies
            .iter()
            .map(|b| {
                let (c, r) = b.sphere_in_link_m();
                (b.link, c, r)
            })
            .collect();
        Some(JointAxes {
            axes,
            beyond,
            spheres,
        })
    }

    /// Per body, the rate (mm per unit of the segment parameter) at which
    /// any of its points can move along the straight segment that starts
    /// at the configuration whose link poses are `links` and changes the
    /// joints by `dq_rad`; `levers_mm` are the configuration-free levers.
    pub fn body_rates_mm(
        &self,
        links: &[Isometry3<f64>],
        dq_rad: &[f64; DOF],
        levers_mm: &[[f32; DOF]],
        out: &mut Vec<f32>,
    ) {
        out.clear();
        let axes: [(Point3<f64>, Vector3<f64>); DOF] = self.axes.map(|(l, axis)| {
            let pose = &links[l];
            (
                Point3::from(pose.translation.vector),
                pose.rotation * axis.into_inner(),
            )
        });
        for ((link, centre, radius_m), lever) in self.spheres.iter().zip(levers_mm) {
            let c = links[*link] * centre;
            let mut rate = 0.0f64;
            for k in 0..DOF {
                let (turn, l) = (dq_rad[k].abs(), lever[k] as f64);
                if turn == 0.0 || l == 0.0 {
                    continue;
                }
                let (origin, axis) = &axes[k];
                let off = c - origin;
                let from_axis_mm = (off - axis * off.dot(axis)).norm() * 1e3 + radius_m * 1e3;
                let drift_mm: f64 = (0..DOF)
                    .filter(|&j| self.beyond[k][j])
                    .map(|j| lever[j] as f64 * dq_rad[j].abs())
                    .sum();
                rate += turn * l.min(from_axis_mm + drift_mm);
            }
            // Rounded up into f32, so the bound stays a bound.
            out.push((rate * (1.0 + 1e-6)) as f32);
        }
    }
}
