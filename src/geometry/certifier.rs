//! CERTIFYPATH: conservative advancement along a piecewise-linear joint
//! path, body by body.
//!
//! Every body (and every checked pair of links) carries a budget: how much
//! closer it may come to its nearest obstacle before the required
//! clearance is at risk, measured at some configuration. Moving along a
//! segment at `t`-rate `V` (the lever bound of [`super::RobotBodies::body_levers_mm`],
//! tightened where the rest of the segment starts by [`super::motion_bound`])
//! spends `V · Δt` of it; a body just measured is stepped instead, while its
//! budget lasts, by the joints' contributions summed as vectors
//! ([`super::motion_bound::JointAxes::body_rate_within_mm`]) where that is
//! smaller. The path advances to where the first budget runs
//! out; there only the bodies whose budgets are (nearly) spent are measured
//! again. A body far from everything is measured once for many segments,
//! the nozzle near the structure often; every configuration of the path is
//! covered, between waypoints too.

use nalgebra::Isometry3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;

use super::clearance::{aabb_gap_mm, body_body_mm, MotionClearance, Nearest, PROOF_CAP_MM};
use super::collision::CollisionChecker;
use super::convert;
use super::distance_hints::{DistanceHints, HintKey};
use super::robot_bodies::BodyShape;
use crate::problem::PrintedSet;
use crate::robot::{Configuration, DOF};

/// More measurement rounds than this on one path is treated as a contact
/// (a motion that grazes an obstacle along its whole length).
const MAX_ROUNDS: usize = 200_000;

/// A budget this small (or a share this small of what it was measured
/// at) is renewed at the next round, so nearly spent budgets are renewed
/// together rather than one round each.
const RENEW_SHARE: f32 = 0.25;

/// Where a path stands: the configuration reached and every budget.
pub struct Certifier<'a> {
    checker: &'a CollisionChecker,
    printed: &'a PrintedSet,
    q: Configuration,
    /// Per body: slack left (mm) and the slack it was measured with.
    budget: Vec<(f32, f32)>,
    /// Per self-pair group: the same.
    group_budget: Vec<(f32, f32)>,
    links: Vec<Isometry3<f64>>,
    /// How fast (mm per unit of the segment's parameter) each body, link
    /// and group closes in on the current segment; kept to reuse. A body's
    /// rate holds up to the parameter in `until` (see [`Self::tighten`]);
    /// `rest_rates` hold for the whole rest of the segment.
    rates: Vec<f32>,
    until: Vec<f64>,
    rest_rates: Vec<f32>,
    /// The current segment's joint change, once a segment is under way.
    dq: Option<[f64; DOF]>,
    link_rates: Vec<f32>,
    group_rates: Vec<f32>,
    /// What was met: nearest obstacles, and measurement rounds in `steps`.
    pub clearance: MotionClearance,
    /// Waypoints reached (the start is 0).
    waypoint: usize,
    /// Distances are measured up to this (mm).
    cap_mm: f32,
    /// Whether a link's hull is measured before its bodies (see
    /// [`HULL_ENOUGH_MM`]); not where the nearest obstacle itself is
    /// wanted ([`CollisionChecker::nearest`]).
    hulls_first: bool,
    /// Axes of the pairs' last exact distances (see [`DistanceHints`]).
    hints: DistanceHints,
}

/// A link's hull (or two links' stand-ins) whose slack is at least this
/// (mm) renews the budgets of all the link's bodies (the group's pairs);
/// nearer, each is measured. Duck, default robot, `bench robot`:
/// SAMPLEEXTRUSION's median success 1.77–1.88 ms from 0.2 to 1 mm, 2.16
/// at 2 mm, 2.87 at 10 mm; PLANMOTION flat up to 5 mm.
const HULL_ENOUGH_MM: f32 = 0.5;

/// How much nearer than its bodies a link's hull may measure for the f32
/// round-off of its vertices (mm): taken off its distances.
pub(super) const HULL_ROUND_OFF_MM: f32 = 1e-3;

impl<'a> Certifier<'a> {
    /// Starts a path at `q0` among `printed`: `Err` with what is too near if
    /// `q0` itself breaks the clearance.
    pub fn start(
        checker: &'a CollisionChecker,
        q0: &Configuration,
        printed: &'a PrintedSet,
    ) -> Result<Self, Nearest> {
        let hulls_first = checker.settings().link_hulls_first;
        Self::start_capped(checker, q0, printed, PROOF_CAP_MM, hulls_first)
    }

    /// [`Self::start`] measuring distances up to `cap_mm`, links' hulls
    /// first or not (see [`super::CollisionSettings::link_hulls_first`]).
    pub fn start_capped(
        checker: &'a CollisionChecker,
        q0: &Configuration,
        printed: &'a PrintedSet,
        cap_mm: f32,
        hulls_first: bool,
    ) -> Result<Self, Nearest> {
        let n_bodies = checker.bodies().bodies.len();
        let n_groups = checker.bodies().self_groups.len();
        let mut c = Certifier {
            checker,
            printed,
            q: *q0,
            budget: vec![(0.0, 0.0); n_bodies],
            group_budget: vec![(0.0, 0.0); n_groups],
            links: Vec::new(),
            rates: Vec::with_capacity(n_bodies),
            until: vec![f64::INFINITY; n_bodies],
            rest_rates: Vec::with_capacity(n_bodies),
            dq: None,
            link_rates: Vec::new(),
            group_rates: Vec::with_capacity(n_groups),
            clearance: MotionClearance::default(),
            waypoint: 0,
            cap_mm,
            hulls_first,
            hints: DistanceHints::default(),
        };
        c.measure(0.0, true)?;
        Ok(c)
    }

    /// Advances along the straight joint-space segment to `b`: `Err` with
    /// the motion parameter and what is too near where the clearance breaks.
    pub fn advance(&mut self, b: &Configuration) -> Result<(), (f64, Nearest)> {
        let a = self.q;
        let mut dq = [0.0; DOF];
        for k in 0..DOF {
            dq[k] = b[k] - a[k];
        }
        self.waypoint += 1;
        let checker = self.checker;
        checker.robot().link_poses_into(&a, &mut self.links);
        self.dq = Some(dq);
        self.update_rates(&dq, 1.0);
        self.tighten_all(0.0);
        self.run_segment(&a, b, &dq)
    }

    /// Body `i`'s rate for as long as its budget lasts from `t` (its link
    /// poses in `self.links`), from the vector sum of the joints'
    /// contributions ([`CollisionChecker::body_rate_within_mm`]) where that
    /// is below the rate for the rest of the segment (for the default
    /// robot's tool, random configurations and turns, the rest rate is
    /// 3.2–3.5× the start speed).
    fn tighten(&mut self, i: usize, t: f64) {
        let Some(dq) = self.dq else { return };
        self.rates[i] = self.rest_rates[i];
        self.until[i] = f64::INFINITY;
        let Some((start, growth)) = self.checker.body_rate_within_mm(i, &self.links, &dq) else {
            return;
        };
        let left = self.budget[i].0.max(0.0) as f64;
        // The stretch the budget lasts at the start speed, within the segment.
        let h = if start > 0.0 {
            (left / start).min(1.0 - t)
        } else {
            1.0 - t
        };
        // Rounded up into f32, so the bound stays a bound.
        let rate = ((start + h * growth) * (1.0 + 1e-6)) as f32;
        if h > 0.0 && rate < self.rest_rates[i] {
            self.rates[i] = rate;
            self.until[i] = t + h;
        }
    }

    fn tighten_all(&mut self, t: f64) {
        for i in 0..self.rates.len() {
            self.tighten(i, t);
        }
    }

    /// The rates of every body, link and self-pair group for the rest of
    /// the segment (`remaining` of its parameter range) from the
    /// configuration whose link poses are in `self.links`.
    fn update_rates(&mut self, dq: &[f64; DOF], remaining: f64) {
        let checker = self.checker;
        let rest: [f64; DOF] = std::array::from_fn(|k| dq[k] * remaining);
        checker.body_rates_mm(&self.links, &rest, &mut self.rest_rates);
        // Rates over the rest's own parameter, per unit of the segment's.
        if remaining < 1.0 {
            let scale = (1.0 / remaining) as f32 * (1.0 + 1e-6);
            for r in &mut self.rest_rates {
                *r *= scale;
            }
        }
        self.rates.clone_from(&self.rest_rates);
        self.until.fill(f64::INFINITY);
        self.link_rates.clear();
        self.link_rates.resize(checker.robot().links.len(), 0.0);
        for (body, &r) in checker.bodies().bodies.iter().zip(&self.rest_rates) {
            self.link_rates[body.link] = self.link_rates[body.link].max(r);
        }
        // A group's links close in no faster than the sum of their rates,
        // nor than the joints that move only one of them allow (which holds
        // for the whole segment; per unit of its parameter).
        self.group_rates.clear();
        let link_rates = &self.link_rates;
        self.group_rates.extend(
            checker
                .bodies()
                .self_groups
                .iter()
                .zip(checker.group_levers_mm())
                .map(|(g, lever)| {
                    let relative: f64 = (0..DOF).map(|k| lever[k] as f64 * dq[k].abs()).sum();
                    let relative = (relative * (1.0 + 1e-6)) as f32;
                    (link_rates[g.links.0] + link_rates[g.links.1]).min(relative)
                }),
        );
    }

    /// Steps from `a` (t = 0) to `b` (t = 1) until a budget runs out,
    /// measuring again where one does.
    fn run_segment(
        &mut self,
        a: &Configuration,
        b: &Configuration,
        dq: &[f64; DOF],
    ) -> Result<(), (f64, Nearest)> {
        let mut t = 0.0f64;
        // What was left of the segment when the rates were computed.
        let mut rates_for = 1.0f64;
        loop {
            // How far (in t) until the first budget is spent.
            let mut step = 1.0 - t;
            for ((&(left, _), &r), &until) in self.budget.iter().zip(&self.rates).zip(&self.until) {
                if r > 0.0 {
                    step = step.min(left as f64 / r as f64);
                }
                step = step.min(until - t);
            }
            for (&(left, _), &r) in self.group_budget.iter().zip(&self.group_rates) {
                if r > 0.0 {
                    step = step.min(left as f64 / r as f64);
                }
            }
            let step = step.max(0.0);
            for (b, &r) in self.budget.iter_mut().zip(&self.rates) {
                b.0 -= (r as f64 * step) as f32;
            }
            for (b, &r) in self.group_budget.iter_mut().zip(&self.group_rates) {
                b.0 -= (r as f64 * step) as f32;
            }
            t += step;
            let done = t >= 1.0 - 1e-12;
            for k in 0..DOF {
                self.q[k] = if done { b[k] } else { a[k] + dq[k] * t };
            }
            if done {
                return Ok(());
            }
            if self.clearance.steps >= MAX_ROUNDS {
                let n = self.clearance.nearest.or(self.clearance.nearest_tip);
                return Err((t, n.expect("something was measured").1));
            }
            self.measure(t, false).map_err(|n| (t, n))?;
            // The rates hold for the whole rest of the segment; they are
            // tightened (the drift bound shrinks with what is left) each
            // time what is left has halved, not every round: computing
            // them costs about what a round of measurements does.
            if 1.0 - t <= 0.5 * rates_for {
                rates_for = 1.0 - t;
                self.update_rates(dq, rates_for);
                self.tighten_all(t);
            }
        }
    }

    /// Measures, at the current configuration, every body and self-pair
    /// group whose budget is nearly spent (all of them with `all`).
    fn measure(&mut self, t: f64, all: bool) -> Result<(), Nearest> {
        let checker = self.checker;
        self.clearance.steps += 1;
        checker.robot().link_poses_into(&self.q, &mut self.links);
        let bodies = &checker.bodies().bodies;
        let renew = |b: &(f32, f32)| all || b.0 <= 1e-6 || b.0 <= RENEW_SHARE * b.1;
        let pose_of = |i: usize, links: &[Isometry3<f64>]| -> (Pose, Aabb) {
            let pose = convert::pose(&(links[bodies[i].link] * bodies[i].origin));
            (pose, bodies[i].aabb(&pose))
        };
        let at = (self.waypoint, t);
        let min_slack_mm = checker.settings().min_slack_mm;
        for group in &checker.bodies().link_groups {
            let range = group.bodies.clone();
            if !range.clone().any(|i| renew(&self.budget[i])) {
                for i in range {
                    // A rate that holds no further is taken again here.
                    if self.until[i] <= t {
                        self.tighten(i, t);
                    }
                }
                continue;
            }
            // The link's hull first: far from everything, one distance
            // renews every body's budget (each at most as near as the hull).
            if let (Some(hull), true) = (&group.hull, self.hulls_first) {
                let pose = convert::pose(&(self.links[group.link] * hull.origin));
                let aabb = hull.aabb(&pose);
                let required = range
                    .clone()
                    .map(|i| checker.required_mm(i))
                    .fold(0.0, f32::max);
                let key = HintKey::hull(bodies.len(), group.link);
                let mut n = checker.nearest_to_body(
                    hull,
                    required,
                    false,
                    &pose,
                    &aabb,
                    self.printed,
                    self.cap_mm,
                    Some((&mut self.hints, key)),
                );
                // What f32 round-off of the hull's vertices may leave out.
                n.distance_mm = (n.distance_mm - HULL_ROUND_OFF_MM).max(0.0);
                if n.distance_mm - required - min_slack_mm >= HULL_ENOUGH_MM {
                    for i in range {
                        let slack = n.distance_mm - checker.required_mm(i) - min_slack_mm;
                        if renew(&self.budget[i]) || slack > self.budget[i].0 {
                            self.budget[i] = (slack, slack);
                            self.tighten(i, t);
                        } else if self.until[i] <= t {
                            self.tighten(i, t);
                        }
                    }
                    self.note(at, n);
                    continue;
                }
            }
            for i in range {
                if !renew(&self.budget[i]) {
                    if self.until[i] <= t {
                        self.tighten(i, t);
                    }
                    continue;
                }
                let (pose, aabb) = pose_of(i, &self.links);
                let hints = Some((&mut self.hints, i as u32));
                let n = checker.body_nearest(i, &pose, &aabb, self.printed, self.cap_mm, hints);
                let slack = n.distance_mm - n.required_mm - min_slack_mm;
                if slack < 0.0 {
                    return Err(n);
                }
                self.budget[i] = (slack, slack);
                self.note(at, n);
                self.tighten(i, t);
            }
        }
        let groups = &checker.bodies().self_groups;
        if !groups
            .iter()
            .enumerate()
            .any(|(g, _)| renew(&self.group_budget[g]))
        {
            return Ok(());
        }
        // Poses and bounds of every body, for the groups.
        let (poses, aabbs): (Vec<Pose>, Vec<Aabb>) =
            (0..bodies.len()).map(|i| pose_of(i, &self.links)).unzip();
        let mut link_aabbs: Vec<Option<Aabb>> = vec![None; checker.robot().links.len()];
        for (i, b) in bodies.iter().enumerate() {
            let slot = &mut link_aabbs[b.link];
            *slot = Some(match slot {
                Some(x) => x.merged(&aabbs[i]),
                None => aabbs[i],
            });
        }
        let mut pairs: Vec<(f32, usize, usize)> = Vec::new();
        for (g, group) in groups.iter().enumerate() {
            if !renew(&self.group_budget[g]) {
                continue;
            }
            let required = group.required_mm(checker);
            let (la, lb) = group.links;
            let (Some(a), Some(b)) = (&link_aabbs[la], &link_aabbs[lb]) else {
                continue;
            };
            // Links whose bounds are far apart are at least that far apart:
            // the gap, uncapped, is the budget, and no distance is measured.
            let gap = aabb_gap_mm(a, b);
            let mut lowest = gap;
            let cap = self.cap_mm;
            // The links' stand-ins (hulls) far enough apart answer for every pair.
            let enough_mm = required + min_slack_mm + HULL_ENOUGH_MM;
            let stand_ins = (gap < cap)
                .then(|| checker.stand_ins_apart_mm(group, &poses, Some(enough_mm)))
                .flatten();
            if let Some(d) = stand_ins {
                lowest = d.min(cap);
            } else if gap < cap {
                lowest = cap;
                let mut nearest: Option<Nearest> = None;
                // Nearest bounds first: the first distances prune the rest.
                pairs.clear();
                pairs.extend(group.pairs.iter().filter_map(|&(i, j)| {
                    let gap = aabb_gap_mm(&aabbs[i], &aabbs[j]);
                    (gap < cap).then_some((gap, i, j))
                }));
                pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
                for &(gap, i, j) in pairs.iter() {
                    if gap >= lowest {
                        break;
                    }
                    let floor_mm = required + min_slack_mm;
                    let d = self.pair_distance_mm(i, j, &poses, floor_mm);
                    if d < lowest {
                        lowest = d;
                        nearest = Some(Nearest::self_pair(bodies, i, j, d, required));
                    }
                }
                if let Some(n) = nearest {
                    if n.distance_mm - required < checker.settings().min_slack_mm {
                        return Err(n);
                    }
                    self.note(at, n);
                }
            }
            let slack = lowest - required - checker.settings().min_slack_mm;
            self.group_budget[g] = (slack, slack);
        }
        Ok(())
    }

    /// A lower bound on the distance (mm) between bodies `i` and `j` at
    /// `poses`, hinted where that exceeds `floor_mm` (see [`DistanceHints`]).
    fn pair_distance_mm(&mut self, i: usize, j: usize, poses: &[Pose], floor_mm: f32) -> f32 {
        let bodies = &self.checker.bodies().bodies;
        let (a, b) = (&bodies[i], &bodies[j]);
        if matches!(
            (&a.shape, &b.shape),
            (BodyShape::Capsule(_), BodyShape::Capsule(_))
        ) {
            return body_body_mm(a, &poses[i], b, &poses[j]);
        }
        let key = HintKey::Pair(i as u32, j as u32);
        let pos12 = poses[i].inv_mul(&poses[j]);
        self.hints
            .distance_mm(key, &pos12, a.support_map(), b.support_map(), 0.0, floor_mm)
    }

    /// Keeps the nearest obstacle met (of the bodies held to the clearance,
    /// and of the tip), with the waypoint and `t` where it was.
    fn note(&mut self, (waypoint, t): (usize, f64), n: Nearest) {
        let slot = if n.tip {
            &mut self.clearance.nearest_tip
        } else {
            &mut self.clearance.nearest
        };
        // Position along the path in waypoints: segment k runs from k − 1 to k.
        let position = if waypoint == 0 {
            0.0
        } else {
            waypoint as f64 - 1.0 + t
        };
        if slot.is_none_or(|(_, m)| n.distance_mm < m.distance_mm) {
            *slot = Some((position, n));
        }
    }
}

impl CollisionChecker {
    /// CERTIFYPATH over `path` among `printed`: `Ok` with the nearest
    /// obstacles met when every configuration on it keeps the clearance;
    /// `Err` with the segment's end waypoint, the parameter on it and what
    /// is too near.
    pub fn certified_path(
        &self,
        path: &[Configuration],
        printed: &PrintedSet,
    ) -> Result<MotionClearance, (usize, f64, Nearest)> {
        let Some(first) = path.first() else {
            return Ok(MotionClearance::default());
        };
        let mut c = Certifier::start(self, first, printed).map_err(|n| (0, 0.0, n))?;
        for (w, q) in path.iter().enumerate().skip(1) {
            c.advance(q).map_err(|(t, n)| (w, t, n))?;
        }
        Ok(c.clearance)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::super::clearance::body_body_mm;
    use super::super::{CollisionChecker, CollisionSettings, ElementBodies, ElementBodySettings};
    use super::convert;
    use crate::problem::generate::default_problem;
    use crate::robot::DOF;

    /// Along straight joint motions, finely sampled, no checked self pair
    /// comes closer (or moves apart) faster than its group's levers allow:
    /// the bound CERTIFYPATH steps self pairs by. Both the primitive robot
    /// and, where ../shared has it, the reference mesh robot.
    /// The default robot's link 2 and link 4 bodies along a smooth turn of
    /// joint 4: parry3d's GJK answers 24.9 mm at one step (a tetrahedron
    /// round-off puts around the origin) where its neighbours, 1 mrad
    /// away, measure 0.9 mm. The checked distance follows its neighbours.
    #[test]
    fn a_distance_gjk_gets_wrong_is_caught() {
        let robot = crate::robot::Robot::default_robot().unwrap();
        let problem = default_problem();
        let elements = Arc::new(ElementBodies::new(&problem, ElementBodySettings::default()));
        let c =
            CollisionChecker::new(Arc::new(robot), elements, CollisionSettings::default()).unwrap();
        let (robot, bodies) = (c.robot().clone(), c.bodies());
        let q0 = [
            0.5358197655754245,
            -1.2217190516569207,
            -1.8272684668786408,
            3.228210509485498,
            1.2828119426615647,
            2.678738450006142,
        ];
        let body_of = |name: &str| {
            let l = robot.links.iter().position(|l| l.name == name).unwrap();
            bodies.bodies.iter().position(|b| b.link == l).unwrap()
        };
        let (i, j) = (body_of("robot_link_2"), body_of("robot_link_4"));
        let mut links = Vec::new();
        let mut d = Vec::new();
        for s in -3..=3 {
            let mut q = q0;
            q[3] += s as f64 * 0.001;
            robot.link_poses_into(&q, &mut links);
            let pose =
                |k: usize| convert::pose(&(links[bodies.bodies[k].link] * bodies.bodies[k].origin));
            d.push(body_body_mm(
                &bodies.bodies[i],
                &pose(i),
                &bodies.bodies[j],
                &pose(j),
            ));
        }
        for w in d.windows(2) {
            assert!((w[1] - w[0]).abs() < 0.05, "{d:?}");
        }
        assert!(d.iter().all(|&x| x > 0.5 && x < 1.5), "{d:?}");
    }

    #[test]
    fn self_pairs_close_in_no_faster_than_their_group_levers() {
        let robots = crate::robot::test_robots();
        let problem = default_problem();
        let elements = Arc::new(ElementBodies::new(&problem, ElementBodySettings::default()));
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for robot in robots {
            let c = CollisionChecker::new(
                Arc::new(robot),
                elements.clone(),
                CollisionSettings::default(),
            )
            .unwrap();
            let (robot, bodies) = (c.robot().clone(), c.bodies());
            let mut tighter = false;
            let (mut worst, mut links) = (0.0f64, Vec::new());
            for _ in 0..60 {
                let a: [f64; DOF] = std::array::from_fn(|k| {
                    let l = &robot.limits[k];
                    rng.random_range(l.lower_rad..=l.upper_rad)
                });
                let dq: [f64; DOF] = std::array::from_fn(|_| rng.random_range(-0.6..=0.6));
                let steps = 80;
                let mut last: Option<Vec<f32>> = None;
                for s in 0..=steps {
                    let t = s as f64 / steps as f64;
                    let q: [f64; DOF] = std::array::from_fn(|k| a[k] + dq[k] * t);
                    robot.link_poses_into(&q, &mut links);
                    let pose = |i: usize| {
                        convert::pose(&(links[bodies.bodies[i].link] * bodies.bodies[i].origin))
                    };
                    let d: Vec<f32> = bodies
                        .self_groups
                        .iter()
                        .flat_map(|g| g.pairs.iter())
                        .map(|&(i, j)| {
                            body_body_mm(&bodies.bodies[i], &pose(i), &bodies.bodies[j], &pose(j))
                        })
                        .collect();
                    if let Some(prev) = &last {
                        let mut p = 0;
                        for (g, lever) in bodies.self_groups.iter().zip(c.group_levers_mm()) {
                            let rate: f64 = (0..DOF).map(|k| lever[k] as f64 * dq[k].abs()).sum();
                            let allowed = rate / steps as f64;
                            for _ in &g.pairs {
                                let change = (d[p] - prev[p]).abs() as f64;
                                // GJK's error on millimetre distances.
                                assert!(
                                    change <= allowed + 0.02,
                                    "links {:?}: {change} mm in a step that allows {allowed} mm",
                                    g.links
                                );
                                worst = worst.max(change / allowed.max(1e-9));
                                p += 1;
                            }
                        }
                    }
                    last = Some(d);
                }
            }
            // The bound is not vacuous: some changes come near it.
            assert!(worst > 0.2, "largest change only {worst} of the bound");
            // And it is tighter than the two links' own levers summed for
            // some group (the joints that move both cancel).
            for (g, lever) in bodies.self_groups.iter().zip(c.group_levers_mm()) {
                let own: f32 = g
                    .pairs
                    .iter()
                    .flat_map(|&(i, j)| [i, j])
                    .map(|b| c.levers_mm()[b].iter().sum::<f32>())
                    .fold(0.0, f32::max);
                tighter |= lever.iter().sum::<f32>() < own;
            }
            assert!(tighter);
        }
    }
}
