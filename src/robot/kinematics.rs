//! Forward kinematics of every link.

use nalgebra::{Isometry3, UnitQuaternion};

use super::{Configuration, JointMotion, Link, Robot};

/// World pose of every link, indexed like [`Robot::links`].
pub type LinkPoses = Vec<Isometry3<f64>>;

/// Pose of `links[i]`'s joint frame after moving by `q` (parents first).
pub(crate) fn link_poses_into(links: &[Link], q: &Configuration, out: &mut LinkPoses) {
    out.clear();
    for link in links {
        let pose = match &link.parent {
            None => Isometry3::identity(),
            Some(p) => {
                let mut pose = out[p.link] * p.origin;
                if let JointMotion::Revolute { index, axis } = &p.motion {
                    pose.rotation *= UnitQuaternion::from_axis_angle(axis, q[*index]);
                }
                pose
            }
        };
        out.push(pose);
    }
}

impl Robot {
    /// World pose of every link at configuration `q`.
    pub fn link_poses(&self, q: &Configuration) -> LinkPoses {
        let mut out = Vec::with_capacity(self.links.len());
        link_poses_into(&self.links, q, &mut out);
        out
    }

    /// Like [`Robot::link_poses`], reusing `out`'s allocation.
    /// Whether `link` is `ancestor` or lies beyond it in the tree.
    pub fn is_descendant(&self, link: usize, ancestor: usize) -> bool {
        let mut l = link;
        loop {
            if l == ancestor {
                return true;
            }
            match &self.links[l].parent {
                Some(p) => l = p.link,
                None => return false,
            }
        }
    }

    pub fn link_poses_into(&self, q: &Configuration, out: &mut LinkPoses) {
        link_poses_into(&self.links, q, out);
    }

    /// World pose of the TCP at configuration `q`.
    pub fn tcp_pose(&self, q: &Configuration) -> Isometry3<f64> {
        self.link_poses(q)[self.tcp_link]
    }
}
