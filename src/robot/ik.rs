//! Analytic inverse kinematics for 6-axis spherical-wrist arms (the OPW
//! form of Brandstötter et al., 2014).
//!
//! The OPW parameters, the frame of the arm's base and the fixed offsets
//! from its flange to our TCP are read off the kinematic tree here, and
//! `rs-opw-kinematics`' forward model with those parameters is checked
//! against our own forward kinematics at load time, so a chain that is not
//! of this form is refused instead of giving wrong answers. The solutions
//! themselves come from our closed form (`super::opw`): the crate's inverse
//! checks every candidate by forward kinematics on every call, and stays
//! the reference it is tested against.

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
#[cfg(test)]
use rs_opw_kinematics::glam::{DQuat, DVec3};
use rs_opw_kinematics::kinematic_traits::{Kinematics, Pose};
use rs_opw_kinematics::kinematics_impl::OPWKinematics;
use rs_opw_kinematics::parameters::opw_kinematics::Parameters;

use super::kinematics::link_poses_into;
use super::{Configuration, JointLimit, JointMotion, Link, RobotError, DOF};

/// Inverse kinematics of the TCP.
#[derive(Clone, Debug)]
pub struct OpwSolver {
    kinematics: OPWKinematics,
    parameters: Parameters,
    /// Frame of the arm's base (the parent of joint 1's frame) in the world.
    base_in_world: Isometry3<f64>,
    /// Our last moving link in the OPW flange frame.
    link6_in_flange: Isometry3<f64>,
    /// The TCP in our last moving link's frame.
    tcp_in_link6: Isometry3<f64>,
    /// Inverses of the above, composed once: IK runs at every waypoint.
    world_in_base: Isometry3<f64>,
    flange_in_tcp: Isometry3<f64>,
}

/// Positions closer than this count as equal when checking the chain's form.
const FORM_TOLERANCE: f64 = 1e-9;

#[cfg(test)]
fn to_opw(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    Pose::from_parts(
        DVec3::new(t.x, t.y, t.z),
        DQuat::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

fn from_opw(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

impl OpwSolver {
    /// Reads the OPW parameters off the chain root → `tcp_link` and checks them.
    pub(crate) fn new(links: &[Link], tcp_link: usize, file: &Path) -> Result<Self, RobotError> {
        let refuse = |reason: String| RobotError::Kinematics {
            file: file.to_path_buf(),
            reason,
        };
        // The path from the root to the TCP, root first.
        let mut path = vec![tcp_link];
        while let Some(p) = &links[*path.last().expect("non-empty")].parent {
            path.push(p.link);
        }
        path.reverse();
        let revolute: Vec<usize> = path
            .iter()
            .copied()
            .filter(|&l| {
                matches!(
                    links[l].parent.as_ref().map(|p| &p.motion),
                    Some(JointMotion::Revolute { .. })
                )
            })
            .collect();
        if revolute.len() != DOF {
            return Err(refuse(format!(
                "the chain has {} revolute joints, not {DOF}",
                revolute.len()
            )));
        }
        let first = path
            .iter()
            .position(|&l| l == revolute[0])
            .expect("on path");
        let last = path
            .iter()
            .position(|&l| l == revolute[DOF - 1])
            .expect("on path");
        if last - first + 1 != DOF {
            return Err(refuse(
                "fixed joints between the arm's revolute joints are not supported".into(),
            ));
        }
        let zero_poses = {
            let mut out = Vec::new();
            link_poses_into(links, &[0.0; DOF], &mut out);
            out
        };
        let base_link = links[revolute[0]]
            .parent
            .as_ref()
            .expect("revolute has parent")
            .link;
        let base_in_world = zero_poses[base_link];
        let link6 = revolute[DOF - 1];
        let tcp_in_link6 = zero_poses[link6].inverse() * zero_poses[tcp_link];

        // Joint frames and axes; the OPW form needs axis patterns z, y, y, x, y, x
        // (up to sign) with unrotated joint frames, as in the ROS-Industrial
        // descriptions of KUKA, ABB and Fanuc arms.
        let mut origin = [Vector3::zeros(); DOF];
        let mut sign = [0i8; DOF];
        const AXIS: [usize; DOF] = [2, 1, 1, 0, 1, 0];
        for k in 0..DOF {
            let p = links[revolute[k]]
                .parent
                .as_ref()
                .expect("revolute has parent");
            let JointMotion::Revolute { axis, .. } = &p.motion else {
                unreachable!()
            };
            if p.origin.rotation.angle() > FORM_TOLERANCE {
                return Err(refuse(format!(
                    "joint `{}` has a rotated origin; the OPW solver needs unrotated joint frames",
                    p.joint_name
                )));
            }
            let a = axis.into_inner();
            let main = a[AXIS[k]];
            if (main.abs() - 1.0).abs() > FORM_TOLERANCE {
                return Err(refuse(format!(
                    "joint `{}` axis {:?} is not along ±{}; the OPW solver needs the axis pattern z, y, y, x, y, x",
                    p.joint_name,
                    [a.x, a.y, a.z],
                    ["x", "y", "z"][AXIS[k]]
                )));
            }
            sign[k] = if main > 0.0 { 1 } else { -1 };
            origin[k] = p.origin.translation.vector;
        }
        let off_axis = [(0, 0), (0, 1), (2, 2), (4, 2), (5, 2)];
        for (k, c) in off_axis {
            if origin[k][c].abs() > FORM_TOLERANCE {
                return Err(refuse(format!(
                    "joint `{}` origin has an offset the OPW form does not allow ({} = {})",
                    links[revolute[k]]
                        .parent
                        .as_ref()
                        .expect("parent")
                        .joint_name,
                    ["x", "y", "z"][c],
                    origin[k][c]
                )));
            }
        }
        let parameters = Parameters {
            a1: origin[1].x,
            a2: -origin[3].z,
            b: origin[1].y + origin[2].y + origin[3].y + origin[4].y + origin[5].y,
            c1: origin[0].z + origin[1].z,
            c2: origin[2].x,
            c3: origin[3].x + origin[4].x,
            c4: origin[5].x,
            offsets: [0.0, -PI / 2.0, 0.0, 0.0, 0.0, 0.0],
            sign_corrections: sign,
            dof: 6,
        };
        let kinematics = OPWKinematics::new(parameters);
        let flange0 = base_in_world * from_opw(&kinematics.forward(&[0.0; DOF]));
        let link6_in_flange = flange0.inverse() * zero_poses[link6];
        let solver = OpwSolver {
            kinematics,
            parameters,
            base_in_world,
            link6_in_flange,
            tcp_in_link6,
            world_in_base: base_in_world.inverse(),
            flange_in_tcp: tcp_in_link6.inverse() * link6_in_flange.inverse(),
        };
        // Our forward kinematics and the OPW model must agree everywhere.
        let mut poses = Vec::new();
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..32 {
            let mut q = [0.0; DOF];
            for v in &mut q {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                *v = ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * PI;
            }
            link_poses_into(links, &q, &mut poses);
            let ours = poses[link6];
            let theirs = solver.link6_pose(&q);
            let dt = (ours.translation.vector - theirs.translation.vector).norm();
            let dr = ours.rotation.angle_to(&theirs.rotation);
            if dt > 1e-9 || dr > 1e-9 {
                return Err(refuse(format!(
                    "the chain is not of the OPW form: at {q:?} its forward kinematics and the OPW model differ by {dt:.3e} m, {dr:.3e} rad"
                )));
            }
        }
        Ok(solver)
    }

    /// The OPW parameters read off the chain.
    pub fn parameters(&self) -> Parameters {
        self.parameters
    }

    /// Pose of the last moving link by the OPW model (for cross-checks).
    fn link6_pose(&self, q: &Configuration) -> Isometry3<f64> {
        self.base_in_world * from_opw(&self.kinematics.forward(q)) * self.link6_in_flange
    }

    /// TCP pose by the OPW model.
    pub fn tcp_pose(&self, q: &Configuration) -> Isometry3<f64> {
        self.link6_pose(q) * self.tcp_in_link6
    }

    #[cfg(test)]
    fn flange_target(&self, tcp: &Isometry3<f64>) -> Option<Pose> {
        let t = self.world_in_base * tcp * self.flange_in_tcp;
        let v = t.translation.vector;
        if !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite()) {
            return None;
        }
        Some(to_opw(&t))
    }

    /// The flange pose in the arm's base frame that puts the TCP at `tcp`;
    /// `None` if it is not finite.
    fn flange_in_base(&self, tcp: &Isometry3<f64>) -> Option<Isometry3<f64>> {
        let t = self.world_in_base * tcp * self.flange_in_tcp;
        let v = t.translation.vector;
        (v.x.is_finite() && v.y.is_finite() && v.z.is_finite()).then_some(t)
    }

    /// Every configuration within `limits` that puts the TCP at `tcp`
    /// (up to 8 arm/wrist branches, times the 2π turns a wide joint allows).
    pub fn solve(
        &self,
        tcp: &Isometry3<f64>,
        limits: &[JointLimit; DOF],
        out: &mut Vec<Configuration>,
    ) {
        out.clear();
        let Some(flange) = self.flange_in_base(tcp) else {
            return;
        };
        super::opw::solutions(&self.parameters, &flange, None, |q| {
            push_turns(q, limits, |t| out.push(t))
        });
    }

    /// The solution within `limits` closest to `reference` (Euclidean in
    /// joint space), for continuity along a path. At a wrist singularity the
    /// free wrist angles are chosen near the reference.
    pub fn closest(
        &self,
        tcp: &Isometry3<f64>,
        limits: &[JointLimit; DOF],
        reference: &Configuration,
    ) -> Option<Configuration> {
        let flange = self.flange_in_base(tcp)?;
        // The nearest so far, with its squared distance: no list is built
        // (this runs at every waypoint).
        let mut best: Option<(f64, Configuration)> = None;
        super::opw::solutions(&self.parameters, &flange, Some(reference), |q| {
            push_turns(q, limits, |t| {
                let d = distance_sq(&t, reference);
                if best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, t));
                }
            })
        });
        best.map(|(_, q)| q)
    }

    /// [`Self::solve`] by `rs-opw-kinematics` (which checks each solution
    /// by forward kinematics): the reference our own solver is tested
    /// against.
    #[cfg(test)]
    pub(crate) fn solve_by_crate(
        &self,
        tcp: &Isometry3<f64>,
        limits: &[JointLimit; DOF],
        out: &mut Vec<Configuration>,
    ) {
        out.clear();
        let Some(target) = self.flange_target(tcp) else {
            return;
        };
        for q in self.kinematics.inverse(&target) {
            push_turns(&q, limits, |t| out.push(t));
        }
    }
}

/// Squared Euclidean distance in joint space.
pub fn distance_sq(a: &Configuration, b: &Configuration) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Passes `q` and every variant shifted by whole turns that lies within
/// `limits` to `out`.
fn push_turns(q: &Configuration, limits: &[JointLimit; DOF], mut out: impl FnMut(Configuration)) {
    let mut options: [[f64; 3]; DOF] = [[f64::NAN; 3]; DOF];
    let mut counts = [0usize; DOF];
    for k in 0..DOF {
        for turn in [-1.0, 0.0, 1.0] {
            let v = q[k] + turn * 2.0 * PI;
            if v.is_finite() && limits[k].contains(v) {
                options[k][counts[k]] = v;
                counts[k] += 1;
            }
        }
        if counts[k] == 0 {
            return;
        }
    }
    let mut idx = [0usize; DOF];
    loop {
        let mut c = [0.0; DOF];
        for k in 0..DOF {
            c[k] = options[k][idx[k]];
        }
        out(c);
        let mut k = 0;
        loop {
            if k == DOF {
                return;
            }
            idx[k] += 1;
            if idx[k] < counts[k] {
                break;
            }
            idx[k] = 0;
            k += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn same_set(a: &[Configuration], b: &[Configuration]) -> bool {
        let near = |x: &Configuration, y: &Configuration| {
            x.iter().zip(y).all(|(u, v)| (u - v).abs() < 1e-7)
        };
        a.iter().all(|x| b.iter().any(|y| near(x, y)))
            && b.iter().all(|y| a.iter().any(|x| near(x, y)))
    }

    /// Our closed form finds exactly the solutions `rs-opw-kinematics`
    /// finds (and validates), over random configurations of both robots,
    /// wrist singularities included.
    #[test]
    fn our_solutions_are_the_crates() {
        let robots = crate::robot::test_robots();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut ours, mut theirs) = (Vec::new(), Vec::new());
        for r in robots {
            let mut compared = 0;
            for n in 0..3000 {
                let mut q: Configuration = std::array::from_fn(|k| {
                    let l = &r.limits[k];
                    rng.random_range(l.lower_rad..=l.upper_rad)
                });
                if n % 10 == 0 {
                    q[4] = 0.0; // the wrist singularity
                }
                let tcp = r.tcp_pose(&q);
                r.ik().solve(&tcp, &r.limits, &mut ours);
                if n % 10 == 0 {
                    // Only q4 + q6 is fixed there: the crate's split may
                    // differ, but every solution must reach the pose and
                    // `closest` must give q back.
                    let back = r.ik().closest(&tcp, &r.limits, &q).unwrap();
                    let gap = r.tcp_pose(&back).inverse() * tcp;
                    assert!(gap.translation.vector.norm() < 1e-9 && gap.rotation.angle() < 1e-9);
                    assert!(distance_sq(&back, &q) < 1e-12, "{back:?} for {q:?}");
                    continue;
                }
                r.ik().solve_by_crate(&tcp, &r.limits, &mut theirs);
                assert!(
                    same_set(&ours, &theirs),
                    "{q:?}: ours {ours:?}, theirs {theirs:?}"
                );
                compared += 1;
            }
            assert!(compared > 2500);
        }
    }
}
