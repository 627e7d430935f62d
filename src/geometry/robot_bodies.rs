//! The robot's collision shapes as parry3d shapes, and the link pairs that
//! are checked against each other.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Vector};
use parry3d::shape::{Capsule, ConvexPolyhedron, Cuboid, Cylinder, SharedShape, SupportMap};

use super::convert;
use super::polytope::Polytope;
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
    /// For a convex hull: its vertices laid out for fast support queries.
    pub polytope: Option<Polytope>,
}

impl Body {
    /// A body of `link` at `origin` (in the link frame).
    fn new(link: usize, origin: Isometry3<f64>, shape: BodyShape, is_static: bool) -> Body {
        let local_aabb = match &shape {
            BodyShape::Capsule(c) => super::element_bodies::capsule_aabb(c),
            BodyShape::Shape(s) => s.compute_local_aabb(),
        };
        let local_sphere = match &shape {
            BodyShape::Capsule(c) => parry3d::shape::Shape::compute_local_bounding_sphere(c),
            BodyShape::Shape(s) => s.compute_local_bounding_sphere(),
        };
        let polytope = match &shape {
            BodyShape::Shape(s) => s
                .as_convex_polyhedron()
                .and_then(|h| Polytope::new(h.points())),
            BodyShape::Capsule(_) => None,
        };
        Body {
            link,
            origin,
            shape,
            is_static,
            local_aabb,
            local_sphere,
            polytope,
        }
    }

    /// The body's support function (body frame, mm), for GJK.
    pub fn support_map(&self) -> &dyn SupportMap {
        if let Some(p) = &self.polytope {
            return p;
        }
        match &self.shape {
            BodyShape::Capsule(c) => c,
            BodyShape::Shape(s) => s
                .as_support_map()
                .expect("robot bodies are boxes, cylinders, capsules or hulls"),
        }
    }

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

    /// Balls (centre in the body frame and radius, mm) whose union holds
    /// the body: a capsule's two end balls, a hull's vertices, else the
    /// corners of its bounds. Each point's distance from a line is at most
    /// the largest of theirs (that distance is convex).
    pub fn points_mm(&self) -> Vec<(nalgebra::Point3<f64>, f64)> {
        let point = |v: Vector| nalgebra::Point3::new(v.x as f64, v.y as f64, v.z as f64);
        if let BodyShape::Capsule(c) = &self.shape {
            let r = c.radius as f64;
            return vec![(point(c.segment.a), r), (point(c.segment.b), r)];
        }
        if let Some(p) = &self.polytope {
            return p.vertices().into_iter().map(|v| (point(v), 0.0)).collect();
        }
        let (lo, hi) = (self.local_aabb.mins, self.local_aabb.maxs);
        (0..8)
            .map(|i| {
                let pick = |bit: usize, a: f32, b: f32| if i & bit == 0 { a } else { b };
                let v = Vector::new(
                    pick(1, lo.x, hi.x),
                    pick(2, lo.y, hi.y),
                    pick(4, lo.z, hi.z),
                );
                (point(v), 0.0)
            })
            .collect()
    }

    /// The bounding sphere in the link frame: centre and radius, metres.
    pub fn sphere_in_link_m(&self) -> (nalgebra::Point3<f64>, f64) {
        let c = self.local_sphere.center;
        let local = nalgebra::Point3::new(c.x as f64, c.y as f64, c.z as f64) / convert::MM_PER_M;
        (
            self.origin * local,
            self.local_sphere.radius as f64 / convert::MM_PER_M,
        )
    }

    /// The body's local bounding box placed at `pose` (world, mm).
    pub fn oriented_box(&self, pose: &Pose) -> super::oriented_box::OrientedBox {
        super::oriented_box::OrientedBox::new(&self.local_aabb, pose)
    }

    /// Lowest world z of the body at `pose`, in millimetres, exact.
    pub fn lowest_z(&self, pose: &Pose) -> f32 {
        match &self.shape {
            BodyShape::Capsule(c) => {
                let w = c.transform_by(pose);
                w.segment.a.z.min(w.segment.b.z) - c.radius
            }
            BodyShape::Shape(_) => self.support_map().support_point(pose, -Vector::Z).z,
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
            BodyShape::Shape(_) => {
                let bound = self.local_aabb.transform_by(pose).mins.z;
                if bound > floor_z {
                    return bound;
                }
                self.support_map().support_point(pose, -Vector::Z).z
            }
        }
    }
}

impl RobotBodies {
    /// Slots of the kept separating axes
    /// ([`super::separating_axes::with_axis`]): one per body, then one per
    /// link group (its stand-in).
    pub fn axis_slots(&self) -> usize {
        self.bodies.len() + self.link_groups.len()
    }

    /// Which bodies form the nozzle tip: bodies of the nozzle link (see
    /// [`Robot::nozzle_link`]) whose every point lies within `zone_m` of the
    /// TCP. They are held to touching nothing rather than to the clearance:
    /// at a node the tip is where the material fuses, and element bodies
    /// are shortened by as much at every node.
    pub fn tip_bodies(&self, robot: &Robot, zone_m: f64) -> Vec<bool> {
        let nozzle = robot.nozzle_link();
        let tcp = robot.tcp_in_nozzle_link().translation.vector;
        self.bodies
            .iter()
            .map(|b| {
                if b.link != nozzle {
                    return false;
                }
                let (centre, radius_m) = b.sphere_in_link_m();
                (centre.coords - tcp).norm() + radius_m <= zone_m
            })
            .collect()
    }

    /// For every body and actuated joint, an upper bound on the distance of
    /// any point of the body from the joint's axis, over **all**
    /// configurations (millimetres; 0 for joints the body does not move
    /// with). Turning joint k by δ moves no point of the body more than
    /// `lever[k] · δ` (the bound conservative advancement steps by).
    ///
    /// Walking from the body's link to the root, every point of the body
    /// is a ball that holds it whatever the joints passed so far do: at a
    /// revolute joint its distance from the axis plus its radius is the
    /// lever there, and the joint's turn sweeps it into the ball about its
    /// foot on the axis, wider by that distance. Next to the body this is
    /// exact (a forearm turning about its own length moves its points by
    /// their distance from it, not by its length); farther up it is never
    /// looser than the chain of joint offsets plus the body's reach, which
    /// also holds and is taken where smaller.
    pub fn body_levers_mm(&self, robot: &Robot) -> Vec<[f32; DOF]> {
        self.bodies
            .iter()
            .map(|b| {
                let (centre, radius_m) = b.sphere_in_link_m();
                let body_reach_m = centre.coords.norm() + radius_m;
                let mut lever = [0.0f32; DOF];
                // The chain bound: `chain_m` is the length of the joint
                // offsets between the current link's joint frame and the body.
                let mut chain_m = body_reach_m;
                // The balls, in the current link's frame (m); with the
                // bounding sphere's centre, whose speed the rates taken at
                // a configuration bound by these levers too
                // (`JointAxes::body_rate_within_mm`).
                let mut balls: Vec<(nalgebra::Point3<f64>, f64)> = b
                    .points_mm()
                    .into_iter()
                    .map(|(p, r)| (b.origin * (p / convert::MM_PER_M), r / convert::MM_PER_M))
                    .chain([(centre, 0.0)])
                    .collect();
                let mut l = b.link;
                while let Some(p) = &robot.links[l].parent {
                    if let JointMotion::Revolute { index, axis } = p.motion {
                        let mut ball_m = 0.0f64;
                        for (c, r) in &mut balls {
                            let foot =
                                nalgebra::Point3::from(axis.into_inner() * c.coords.dot(&axis));
                            let d = (*c - foot).norm();
                            ball_m = ball_m.max(d + *r);
                            (*c, *r) = (foot, *r + d);
                        }
                        let bound_m = ball_m.min(chain_m);
                        lever[index] = lever[index].max(convert::length(bound_m));
                    }
                    for (c, _) in &mut balls {
                        *c = p.origin * *c;
                    }
                    chain_m += p.origin.translation.vector.norm();
                    l = p.link;
                }
                lever
            })
            .collect()
    }

    /// For every self-pair group and actuated joint, an upper bound on how
    /// fast the group's two links close in on each other per radian of the
    /// joint (mm), over **all** configurations: a joint that moves both
    /// links (or neither) moves them rigidly together and changes no
    /// distance between them; a joint that moves one of them moves its
    /// points by at most their lever ([`Self::body_levers_mm`]). On a
    /// serial arm the upper arm and the forearm's bodies then close in
    /// only through the elbow and the joints between them, not through the
    /// base's turn, which the world-frame rates of both links count twice.
    pub fn group_levers_mm(&self, robot: &Robot, body_levers_mm: &[[f32; DOF]]) -> Vec<[f32; DOF]> {
        let moved_by = |link: usize| {
            let mut moved = [false; DOF];
            let mut l = link;
            while let Some(p) = &robot.links[l].parent {
                if let JointMotion::Revolute { index, .. } = p.motion {
                    moved[index] = true;
                }
                l = p.link;
            }
            moved
        };
        self.self_groups
            .iter()
            .map(|g| {
                let (ma, mb) = (moved_by(g.links.0), moved_by(g.links.1));
                // The largest lever of the group's bodies on each link.
                let (mut la, mut lb) = ([0.0f32; DOF], [0.0f32; DOF]);
                for &(i, j) in &g.pairs {
                    for b in [i, j] {
                        let side = if self.bodies[b].link == g.links.0 {
                            &mut la
                        } else {
                            &mut lb
                        };
                        for k in 0..DOF {
                            side[k] = side[k].max(body_levers_mm[b][k]);
                        }
                    }
                }
                std::array::from_fn(|k| {
                    let mut lever = 0.0;
                    if ma[k] && !mb[k] {
                        lever += la[k];
                    }
                    if mb[k] && !ma[k] {
                        lever += lb[k];
                    }
                    lever
                })
            })
            .collect()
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
    /// The same pairs grouped by link pair, so whole links far apart are skipped at once.
    pub self_groups: Vec<SelfPairGroup>,
    /// For each of `self_pairs`, its group in `self_groups`.
    pub pair_groups: Vec<usize>,
    /// The bodies of each link that has any, in body order.
    pub link_groups: Vec<LinkGroup>,
}

/// The bodies of one link (consecutive in [`RobotBodies::bodies`]) and,
/// for a link of several convex bodies, the convex hull of them all: it
/// holds every one of them, so what it does not touch none of them
/// touches, and its distance to an obstacle is at most theirs. The
/// default robot's hotend is 3 K-DOPs (the nozzle tip, the nozzle, the
/// body); away from the structure one test of their hull answers for all.
#[derive(Clone)]
pub struct LinkGroup {
    pub link: usize,
    pub bodies: std::ops::Range<usize>,
    /// `None` for a single body, or where a body is not a convex polytope.
    /// Its frame is the first body's (its `origin` is that body's).
    pub hull: Option<Body>,
}

impl LinkGroup {
    /// One body that holds all of the link's: the hull, or the only body.
    pub fn stand_in<'a>(&'a self, bodies: &'a [Body]) -> Option<&'a Body> {
        match &self.hull {
            Some(h) => Some(h),
            None => (self.bodies.len() == 1).then(|| &bodies[self.bodies.start]),
        }
    }
}

/// The checked body pairs between two links.
#[derive(Clone, Debug)]
pub struct SelfPairGroup {
    pub links: (usize, usize),
    pub pairs: Vec<(usize, usize)>,
    /// The two links' [`LinkGroup`]s, where both have a stand-in
    /// ([`LinkGroup::stand_in`]) and the group has more than one pair: the
    /// stand-ins are tested first.
    pub stand_ins: Option<(usize, usize)>,
}

impl SelfPairGroup {
    /// The clearance the pair must keep (mm): the larger of the two bodies'.
    pub fn required_mm(&self, checker: &super::CollisionChecker) -> f32 {
        let (i, j) = self.pairs[0];
        checker.required_mm(i).max(checker.required_mm(j))
    }
}

/// Each link's bodies, with the hull of them all where there are several
/// convex polytopes (in the link frame, from their vertices placed by
/// their origins; the hull is computed in f64 like a mesh's).
fn link_groups(bodies: &[Body]) -> Vec<LinkGroup> {
    let mut groups = Vec::new();
    let mut start = 0;
    while start < bodies.len() {
        let link = bodies[start].link;
        let end = start
            + bodies[start..]
                .iter()
                .take_while(|b| b.link == link)
                .count();
        let members = &bodies[start..end];
        let mut points_m: Vec<[f64; 3]> = Vec::new();
        let mut convex = members.len() > 1;
        let frame = members[0].origin;
        for b in members {
            // From the body's frame into the first body's.
            let to_frame = frame.inverse() * b.origin;
            match &b.shape {
                BodyShape::Shape(s) if convex => match s.as_convex_polyhedron() {
                    Some(h) => points_m.extend(h.points().iter().map(|p| {
                        let v = to_frame
                            * (nalgebra::Point3::new(p.x as f64, p.y as f64, p.z as f64)
                                / convert::MM_PER_M);
                        [v.x, v.y, v.z]
                    })),
                    None => convex = false,
                },
                _ => convex = false,
            }
        }
        let hull = convex
            .then(|| collision_hull(&points_m))
            .flatten()
            .map(|h| {
                let shape = BodyShape::Shape(SharedShape::new(h));
                Body::new(link, frame, shape, members[0].is_static)
            });
        groups.push(LinkGroup {
            link,
            bodies: start..end,
            hull,
        });
        start = end;
    }
    groups
}

/// The collision shape of a mesh: its convex hull, computed in f64 so that
/// every extreme vertex is kept (parry3d's f32 hull drops some of a flat,
/// wide set's, shrinking the body), with parry3d's own hull of the kept
/// vertices as the fallback where parry3d refuses that triangulation.
fn collision_hull(points_m: &[[f64; 3]]) -> Option<ConvexPolyhedron> {
    let pts: Vec<Vector3<f64>> = points_m.iter().map(|p| Vector3::from(*p)).collect();
    let hull = super::convex_hull::convex_hull(&pts)?;
    let mm: Vec<Vector> = hull
        .vertices
        .iter()
        .map(|p| convert::vector((*p).into()))
        .collect();
    let r = ConvexPolyhedron::from_convex_mesh(mm.clone(), &hull.triangles);
    if r.is_none() {
        eprintln!("DBGHULL fallback {} pts", mm.len());
    }
    r.or_else(|| ConvexPolyhedron::from_convex_hull(&mm))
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
                        let hull = collision_hull(points_m).ok_or_else(|| RobotError::Mesh {
                            file: robot.source.clone(),
                            mesh: mesh.clone(),
                            reason: "its vertices do not span a volume (no convex hull)".into(),
                        })?;
                        (c.origin, BodyShape::Shape(SharedShape::new(hull)))
                    }
                };
                bodies.push(Body::new(li, origin, shape, is_static[li]));
            }
        }
        let link_groups = link_groups(&bodies);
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
        let mut self_groups: Vec<SelfPairGroup> = Vec::new();
        for &(i, j) in &self_pairs {
            let links = (bodies[i].link, bodies[j].link);
            match self_groups.iter_mut().find(|g| g.links == links) {
                Some(g) => g.pairs.push((i, j)),
                None => self_groups.push(SelfPairGroup {
                    links,
                    pairs: vec![(i, j)],
                    stand_ins: None,
                }),
            }
        }
        let group_of = |link: usize| {
            link_groups
                .iter()
                .position(|g| g.link == link)
                .filter(|&k| link_groups[k].stand_in(&bodies).is_some())
        };
        for g in &mut self_groups {
            if g.pairs.len() > 1 {
                g.stand_ins = group_of(g.links.0).zip(group_of(g.links.1));
            }
        }
        let pair_groups = self_pairs
            .iter()
            .map(|&(i, j)| {
                let links = (bodies[i].link, bodies[j].link);
                self_groups
                    .iter()
                    .position(|g| g.links == links)
                    .expect("every pair is in its group")
            })
            .collect();
        Ok(RobotBodies {
            bodies,
            self_pairs,
            self_groups,
            pair_groups,
            link_groups,
        })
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
                    let (centre, radius_m) = b.sphere_in_link_m();
                    let p = (links[b.link] * centre).coords - origin;
                    let d = p.cross(&u).norm() + radius_m;
                    lever[index] = lever[index].max(d);
                }
            }
        }
        lever.map(|l| l * 1.1)
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// Turning one joint by a small angle at random configurations moves
    /// no ball of a body (centre displacement plus radius times the turn)
    /// farther than the joint's lever allows; and at the joint next to the
    /// body the lever is met (it is the farthest ball's distance from the
    /// axis, whatever the configuration), not a chain of offsets that, for
    /// the forearm turning about its own length, is several times that.
    #[test]
    fn body_levers_bound_point_speeds_and_are_tight_next_to_the_body() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for robot in crate::robot::test_robots() {
            let bodies = RobotBodies::new(&robot).unwrap();
            let levers = bodies.body_levers_mm(&robot);
            // The joint next to each body: the first revolute one up the chain.
            let next_joint = |mut l: usize| {
                while let Some(p) = &robot.links[l].parent {
                    if let JointMotion::Revolute { index, .. } = p.motion {
                        return Some(index);
                    }
                    l = p.link;
                }
                None
            };
            let mut best = vec![0.0f64; bodies.bodies.len()];
            let delta = 1e-4;
            for _ in 0..100 {
                let q: [f64; DOF] = std::array::from_fn(|k| {
                    let l = &robot.limits[k];
                    rng.random_range(l.lower_rad..=l.upper_rad)
                });
                let before = robot.link_poses(&q);
                for k in 0..DOF {
                    let mut turned = q;
                    turned[k] += delta;
                    let after = robot.link_poses(&turned);
                    for (i, b) in bodies.bodies.iter().enumerate() {
                        // The balls and the bounding sphere's centre (link frame, m).
                        let balls = b
                            .points_mm()
                            .into_iter()
                            .map(|(p, r)| (b.origin * (p / convert::MM_PER_M), r))
                            .chain([(b.sphere_in_link_m().0, 0.0)]);
                        let moved_mm = balls
                            .map(|(local, r)| {
                                let d = (after[b.link] * local - before[b.link] * local).norm();
                                d * convert::MM_PER_M + r * delta
                            })
                            .fold(0.0, f64::max);
                        let allowed_mm = levers[i][k] as f64 * delta;
                        assert!(
                            moved_mm <= allowed_mm * (1.0 + 1e-4) + 1e-9,
                            "body {i}, joint {k}: {moved_mm} mm where the lever allows {allowed_mm}"
                        );
                        if Some(k) == next_joint(b.link) && allowed_mm > 0.0 {
                            best[i] = best[i].max(moved_mm / allowed_mm);
                        }
                    }
                }
            }
            for (i, b) in bodies.bodies.iter().enumerate() {
                if let Some(k) = next_joint(b.link) {
                    if levers[i][k] > 1.0 {
                        assert!(best[i] > 0.99, "body {i} ({}): {}", b.link, best[i]);
                    }
                }
            }
        }
    }
}
