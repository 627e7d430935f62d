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

    /// How fast body `i` can move (mm per unit of the segment parameter)
    /// along the straight segment `dq_rad` from the configuration whose
    /// link poses are `links`: `(s, g)` such that over the next `h` of the
    /// parameter no point of it moves faster than `s + h · g`. For short
    /// stretches far below [`Self::body_rates_mm`]'s bound, which sums the
    /// joints' contributions as if they never cancelled (on the default
    /// robot's tool, random configurations and turns: 3.2–3.5× `s`).
    ///
    /// A point p of the body moves at `v(p) = Σ_k q̇_k ẑ_k × (p − o_k)`.
    /// Here, at the sphere's centre c, `v(c)` and the angular velocity
    /// `Ω = Σ_k q̇_k ẑ_k` are summed as vectors, and every point of the
    /// sphere moves at most at `|v(c)| + |Ω| r`. Along the segment joint
    /// k's term `ẑ_k × (p − o_k)`, of length at most its lever `L_k`,
    /// changes only as the joints before k turn the axis (its direction
    /// turns by at most their summed turns), as k turns p about it, and as
    /// the joints beyond k move p, each by at most its lever times its
    /// turn; so over a further `h` of the parameter the speed grows by at
    /// most `h · Σ_k |q̇_k| ((Σ_{j ≤ k} |q̇_j|) L_k + Σ_{j > k} |q̇_j| L_j)`.
    pub fn body_rate_within_mm(
        &self,
        i: usize,
        links: &[Isometry3<f64>],
        dq_rad: &[f64; DOF],
        lever_mm: &[f32; DOF],
    ) -> (f64, f64) {
        let (link, centre, radius_m) = &self.spheres[i];
        let c = links[*link] * centre;
        let (mut v, mut omega) = (Vector3::zeros(), Vector3::zeros());
        let mut growth_mm = 0.0f64;
        for k in 0..DOF {
            let l = lever_mm[k] as f64;
            if l == 0.0 || dq_rad[k] == 0.0 {
                continue;
            }
            let (joint, axis) = &self.axes[k];
            let pose = &links[*joint];
            let (origin, axis) = (
                Point3::from(pose.translation.vector),
                pose.rotation * axis.into_inner(),
            );
            v += axis.cross(&(c - origin)) * dq_rad[k];
            omega += axis * dq_rad[k];
            let turns_axis: f64 = (0..DOF)
                .filter(|&j| j == k || self.beyond[j][k])
                .map(|j| dq_rad[j].abs())
                .sum();
            let moves_point: f64 = (0..DOF)
                .filter(|&j| self.beyond[k][j])
                .map(|j| lever_mm[j] as f64 * dq_rad[j].abs())
                .sum();
            growth_mm += dq_rad[k].abs() * (turns_axis * l + moves_point);
        }
        ((v.norm() + omega.norm() * radius_m) * 1e3, growth_mm)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::geometry::{CollisionChecker, CollisionSettings, ElementBodies};
    use crate::problem::generate::default_problem;

    /// Points anywhere in each body's bounding sphere, followed along
    /// random straight joint motions in fine steps, never move faster than
    /// `s + h · g` over the `h` after the configuration the rate was taken
    /// at; and the bound is not vacuous (it is often well under the
    /// joint-by-joint sum). Both the primitive robot and, where ../shared
    /// has it, the reference mesh robot.
    #[test]
    fn body_points_move_no_faster_than_the_rate_within() {
        let problem = default_problem();
        let elements = Arc::new(ElementBodies::new(&problem, Default::default()));
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for robot in crate::robot::test_robots() {
            let c = CollisionChecker::new(
                Arc::new(robot),
                elements.clone(),
                CollisionSettings::default(),
            )
            .unwrap();
            let axes = JointAxes::new(c.robot(), c.bodies()).unwrap();
            let robot = c.robot().clone();
            let (mut links, mut later, mut next) = (Vec::new(), Vec::new(), Vec::new());
            let (mut worst, mut below_sum, mut rated) = (0.0f64, 0usize, 0usize);
            let mut sums = Vec::new();
            for _ in 0..300 {
                let a: [f64; DOF] = std::array::from_fn(|k| {
                    let l = &robot.limits[k];
                    rng.random_range(l.lower_rad..=l.upper_rad)
                });
                let dq: [f64; DOF] = std::array::from_fn(|_| rng.random_range(-1.0..=1.0));
                robot.link_poses_into(&a, &mut links);
                axes.body_rates_mm(&links, &dq, c.levers_mm(), &mut sums);
                let horizon = rng.random_range(0.02..=0.3);
                let steps = 60;
                for (i, (link, centre, radius_m)) in axes.spheres.iter().enumerate() {
                    let (s, g) = c.body_rate_within_mm(i, &links, &dq).unwrap();
                    rated += 1;
                    below_sum += (s < 0.5 * sums[i] as f64) as usize;
                    // A point of the sphere, fixed in the link frame.
                    let dir = Vector3::new(
                        rng.random_range(-1.0..=1.0),
                        rng.random_range(-1.0..=1.0),
                        rng.random_range(-1.0..=1.0),
                    )
                    .normalize();
                    let p = centre + dir * *radius_m * rng.random_range(0.0..=1.0);
                    for step in 0..steps {
                        let (t0, t1) = (
                            horizon * step as f64 / steps as f64,
                            horizon * (step + 1) as f64 / steps as f64,
                        );
                        let q =
                            |t: f64| -> [f64; DOF] { std::array::from_fn(|k| a[k] + dq[k] * t) };
                        robot.link_poses_into(&q(t0), &mut later);
                        robot.link_poses_into(&q(t1), &mut next);
                        let moved_mm = ((next[*link] * p) - (later[*link] * p)).norm() * 1e3;
                        let allowed_mm = (s + t1 * g) * (t1 - t0);
                        assert!(
                            moved_mm <= allowed_mm * (1.0 + 1e-9) + 1e-9,
                            "body {i}: {moved_mm} mm in a step that allows {allowed_mm} mm"
                        );
                        worst = worst.max(moved_mm / allowed_mm.max(1e-12));
                    }
                }
            }
            // Not vacuous: some steps come near the bound, and it is often
            // under half of the joint-by-joint sum.
            assert!(worst > 0.5, "largest step only {worst} of the bound");
            assert!(
                below_sum * 4 > rated,
                "{below_sum} of {rated} under half the sum"
            );
        }
    }
}
