//! The robot's collision shapes as parry3d shapes, and the link pairs that
//! are checked against each other.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Vector};
use parry3d::shape::{Capsule, ConvexPolyhedron, Cuboid, Cylinder, SharedShape};

use super::convert;
use crate::robot::{Geometry, JointMotion, Robot, RobotError, DOF};

/// A shape in its body frame. Capsules (and spheres, as capsules with a
/// zero-length segment) get an exact segment-distance test; everything else
/// goes through parry3d's GJK.
#[derive(Clone)]
pub enum BodyShape {
    Capsule(Capsule),
    Shape(SharedShape),
}

/// One collision shape attached to a link.
#[derive(Clone)]
pub struct Body {
    pub link: usize,
    /// Body frame in the link frame (f64, composed with the link pose before conversion).
    pub origin: Isometry3<f64>,
    pub shape: BodyShape,
    /// Attached to the root through fixed joints only: it never moves.
    pub is_static: bool,
    /// Bounds in the body frame, so that a world AABB costs O(1) even for a
    /// hull of thousands of vertices.
    local_aabb: parry3d::bounding_volume::Aabb,
    /// A sphere around the shape in the body frame (mm): a cheap rejection
    /// test before GJK against long diagonal bars, whose AABBs are loose.
    local_sphere: parry3d::bounding_volume::BoundingSphere,
}

impl Body {
    /// Centre (world, mm) and radius (mm) of the bounding sphere at `pose`.
    pub fn bounding_sphere(&self, pose: &Pose) -> (Vector, f32) {
        (pose * self.local_sphere.center, self.local_sphere.radius)
    }

    /// World-frame AABB at body pose `pose` (for hulls, the bounds of the
    /// transformed local box: looser, but constant time).
    pub fn aabb(&self, pose: &Pose) -> parry3d::bounding_volume::Aabb {
        match &self.shape {
            BodyShape::Capsule(c) => super::element_bodies::capsule_aabb(&c.transform_by(pose)),
            BodyShape::Shape(_) => self.local_aabb.transform_by(pose),
        }
    }

    /// Lowest world z of the body at `pose`, in millimetres; exact when it is
    /// at or below `floor_z`, a lower bound otherwise.
    pub fn min_z(&self, pose: &Pose, floor_z: f32) -> f32 {
        match &self.shape {
            BodyShape::Capsule(c) => {
                let w = c.transform_by(pose);
                w.segment.a.z.min(w.segment.b.z) - c.radius
            }
            BodyShape::Shape(s) => {
                let bound = self.local_aabb.transform_by(pose).mins.z;
                if bound > floor_z {
                    return bound;
                }
                match s.as_support_map() {
                    Some(m) => m.support_point(pose, -Vector::Z).z,
                    None => bound,
                }
            }
        }
    }
}

/// Random configurations behind [`RobotBodies::joint_levers_m`].
const LEVER_SAMPLES: usize = 500;

/// All bodies of a robot and the body pairs checked for self-collision.
#[derive(Clone)]
pub struct RobotBodies {
    pub bodies: Vec<Body>,
    /// Body index pairs on different links that are neither disabled in the
    /// SRDF, adjacent, nor both static.
    pub self_pairs: Vec<(usize, usize)>,
}

impl RobotBodies {
    pub fn new(robot: &Robot) -> Result<Self, RobotError> {
        let mut is_static = vec![false; robot.links.len()];
        for (i, link) in robot.links.iter().enumerate() {
            is_static[i] = match &link.parent {
                None => true,
                Some(p) => matches!(p.motion, JointMotion::Fixed) && is_static[p.link],
            };
        }
        // URDF cylinders and capsules run along z; parry3d's along y.
        let z_to_y = Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2),
        );
        let mut bodies = Vec::new();
        for (li, link) in robot.links.iter().enumerate() {
            for c in &link.collision {
                let (origin, shape) = match &c.geometry {
                    Geometry::Box { half_extents_m: h } => (
                        c.origin,
                        BodyShape::Shape(SharedShape::new(Cuboid::new(convert::vector(*h)))),
                    ),
                    Geometry::Cylinder {
                        radius_m,
                        half_length_m,
                    } => (
                        c.origin * z_to_y,
                        BodyShape::Shape(SharedShape::new(Cylinder::new(
                            convert::length(*half_length_m),
                            convert::length(*radius_m),
                        ))),
                    ),
                    Geometry::Capsule {
                        radius_m,
                        half_length_m,
                    } => (
                        // Along y like parry3d's canonical capsule.
                        c.origin * z_to_y,
                        BodyShape::Capsule(Capsule::new_y(
                            convert::length(*half_length_m),
                            convert::length(*radius_m),
                        )),
                    ),
                    Geometry::Sphere { radius_m } => (
                        c.origin,
                        BodyShape::Capsule(Capsule::new_y(0.0, convert::length(*radius_m))),
                    ),
                    Geometry::ConvexHull { mesh, points_m } => {
                        let pts: Vec<Vector> =
                            points_m.iter().map(|p| convert::vector(*p)).collect();
                        let hull = ConvexPolyhedron::from_convex_hull(&pts).ok_or_else(|| {
                            RobotError::Mesh {
                                file: robot.source.clone(),
                                mesh: mesh.clone(),
                                reason: "its vertices do not span a volume (no convex hull)".into(),
                            }
                        })?;
                        (c.origin, BodyShape::Shape(SharedShape::new(hull)))
                    }
                };
                let local_aabb = match &shape {
                    BodyShape::Capsule(c) => super::element_bodies::capsule_aabb(c),
                    BodyShape::Shape(s) => s.compute_local_aabb(),
                };
                let local_sphere = match &shape {
                    BodyShape::Capsule(c) => {
                        parry3d::shape::Shape::compute_local_bounding_sphere(c)
                    }
                    BodyShape::Shape(s) => s.compute_local_bounding_sphere(),
                };
                bodies.push(Body {
                    link: li,
                    origin,
                    shape,
                    is_static: is_static[li],
                    local_aabb,
                    local_sphere,
                });
            }
        }
        let mut self_pairs = Vec::new();
        for i in 0..bodies.len() {
            for j in i + 1..bodies.len() {
                let (a, b) = (&bodies[i], &bodies[j]);
                if a.link != b.link
                    && !(a.is_static && b.is_static)
                    && !robot.is_disabled_pair(a.link, b.link)
                {
                    self_pairs.push((i, j));
                }
            }
        }
        Ok(RobotBodies { bodies, self_pairs })
    }

    /// For each actuated joint, the largest distance of any body point
    /// beyond it from its axis (metres): a joint turning by δ rad moves no
    /// point by more than lever × δ. The distance depends only on the joints
    /// after it; it is taken as the maximum over a fixed set of random
    /// configurations within the limits, plus 10 %.
    pub fn joint_levers_m(&self, robot: &Robot) -> [f64; DOF] {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x1e7e5);
        let mut lever = [0.0f64; DOF];
        let mut links = Vec::new();
        // The joint frame of each actuated joint is its child link's frame.
        let joints: Vec<(usize, usize, nalgebra::Unit<Vector3<f64>>)> = robot
            .links
            .iter()
            .enumerate()
            .filter_map(|(l, link)| match &link.parent {
                Some(p) => match p.motion {
                    JointMotion::Revolute { index, axis } => Some((l, index, axis)),
                    JointMotion::Fixed => None,
                },
                None => None,
            })
            .collect();
        for _ in 0..LEVER_SAMPLES {
            let mut q = [0.0; DOF];
            for (v, l) in q.iter_mut().zip(&robot.limits) {
                *v = rng.random_range(l.lower_rad..=l.upper_rad);
            }
            robot.link_poses_into(&q, &mut links);
            for &(l, index, axis) in &joints {
                let origin = links[l].translation.vector;
                let u = links[l].rotation * axis.into_inner();
                for b in self
                    .bodies
                    .iter()
                    .filter(|b| robot.is_descendant(b.link, l))
                {
                    let c = b.local_sphere.center;
                    let local = nalgebra::Point3::new(c.x as f64, c.y as f64, c.z as f64) * 1e-3;
                    let p = (links[b.link] * b.origin * local).coords - origin;
                    let d = p.cross(&u).norm() + b.local_sphere.radius as f64 * 1e-3;
                    lever[index] = lever[index].max(d);
                }
            }
        }
        lever.map(|l| l * 1.1)
    }
}
