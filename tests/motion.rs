//! Collision model, SAMPLEEXTRUSION and PLANMOTION.

use std::sync::Arc;

use filament::geometry::{
    convert, BodyShape, CheckMethod, CollisionChecker, CollisionSettings, ElementBodies,
    ElementBodySettings, Obstacle, StepCache,
};
use filament::motion::{
    max_joint_gap_rad, plan_motion, CoreProof, DrawWindow, ExtrusionFailure, ExtrusionPlanner,
    ExtrusionSettings, ObstructionStream, ToolBlockProof, TransitFailure, TransitSettings,
};
use filament::problem::generate::default_problem;
use filament::problem::PrintedSet;
use filament::problem::{Element, Material, Problem};
use filament::robot::{Configuration, Robot};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn checker(problem: &Problem, floor_z_m: f64) -> CollisionChecker {
    checker_for(Robot::default_robot().unwrap(), problem, floor_z_m)
}

/// The default robot as it was when the duck's floor-star seeds were
/// measured (`tests/data/kr6_r900_fixed_kdops`: the reference meshes in
/// K-DOPs of fixed directions only, 39 bodies). Its looser nozzle makes
/// the floor star hard enough that draws alone fail there; the present
/// default reaches more of it.
fn fixed_kdop_robot() -> Robot {
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/kr6_r900_fixed_kdops/kr6_r900_fixed_kdops.urdf");
    Robot::from_urdf_file(&urdf, None).unwrap()
}

fn checker_for(robot: Robot, problem: &Problem, floor_z_m: f64) -> CollisionChecker {
    let robot = Arc::new(robot);
    let bodies = Arc::new(ElementBodies::new(problem, ElementBodySettings::default()));
    CollisionChecker::new(
        robot,
        bodies,
        CollisionSettings {
            floor_z_m,
            ..CollisionSettings::default()
        },
    )
    .unwrap()
}

fn planner(problem: &Problem) -> ExtrusionPlanner {
    ExtrusionPlanner::new(
        problem,
        checker(problem, -0.002),
        ExtrusionSettings::default(),
    )
}

/// A structure of bars given by their end points in millimetres (first node of each bar grounded).
fn bars(list: &[([f64; 3], [f64; 3])]) -> Problem {
    let mut points = Vec::new();
    let mut elements = Vec::new();
    for (a, b) in list {
        points.push((*a, true, [true; 6]));
        points.push((*b, false, [true; 6]));
        elements.push(Element {
            nodes: [points.len() - 2, points.len() - 1],
            layer_id: None,
        });
    }
    Problem::from_parts(
        "bars".into(),
        points,
        elements,
        Material::pla_rod(),
        [0.0; 3],
    )
}

#[test]
fn bvh_filtered_check_equals_brute_force_narrow_phase() {
    let problem = default_problem();
    // Floor far below: only element contacts are compared; configurations come
    // from extrusions in the empty scene, so they are self-collision-free.
    let c = checker(&problem, -100.0);
    let p = ExtrusionPlanner::new(&problem, c.clone(), ExtrusionSettings::default());
    let m = problem.elements.len();
    let empty = PrintedSet::empty(m);
    let mut configs = Vec::new();
    for e in (0..m).step_by(3) {
        let [a, b] = problem.elements[e].nodes;
        if let (Ok(t), _) = p.sample_extrusion_from(e, &[a, b], &empty, 1, e as u64) {
            configs.extend(t.configurations().step_by(4).copied());
        }
    }
    assert!(configs.len() > 100);
    let robot = c.robot().clone();
    let bodies = c.bodies();
    let elements = c.elements();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut hits, mut misses) = (0, 0);
    for q in &configs {
        let mut printed = PrintedSet::empty(m);
        for e in 0..m {
            if rng.random_bool(0.5) {
                printed.insert(e);
            }
        }
        let links = robot.link_poses(q);
        let brute = bodies.bodies.iter().any(|b| {
            let pose = convert::pose(&(links[b.link] * b.origin));
            let shape: &dyn parry3d::shape::Shape = match &b.shape {
                BodyShape::Capsule(c) => c,
                BodyShape::Shape(s) => s.as_ref(),
            };
            printed.iter().any(|e| {
                elements.canonical[e].as_ref().is_some_and(|(cpose, cap)| {
                    parry3d::query::intersection_test(&pose, shape, cpose, cap)
                        .unwrap()
                        .intersecting
                })
            })
        });
        let fast = c.collision(q, &printed);
        assert_eq!(fast.is_some(), brute, "at {q:?}");
        if let Some(contact) = fast {
            let Obstacle::Element(e) = contact.obstacle else {
                panic!("{contact:?}")
            };
            assert!(printed.contains(e), "contact with an unprinted element");
            hits += 1;
        } else {
            misses += 1;
        }
    }
    assert!(
        hits > 20 && misses > 20,
        "both cases exercised: {hits} hits, {misses} misses"
    );
}

#[test]
fn stepped_checks_along_a_motion_give_the_plain_checks_answers() {
    // Consecutive configurations of extrusions (1 mm apart), among random
    // printed sets: one StepCache per motion must give exactly the contact
    // (and the set of bars touched) that the uncached checks give, at every step.
    let problem = default_problem();
    let c = checker(&problem, -0.002);
    let p = ExtrusionPlanner::new(&problem, c.clone(), ExtrusionSettings::default());
    let m = problem.elements.len();
    let empty = PrintedSet::empty(m);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut steps, mut hits, mut touched) = (0, 0, 0);
    for e in 0..m {
        let [a, b] = problem.elements[e].nodes;
        let Ok(t) = p.sample_extrusion_from(e, &[a, b], &empty, 1, e as u64).0 else {
            continue;
        };
        let mut printed = PrintedSet::empty(m);
        for x in 0..m {
            if x != e && rng.random_bool(0.7) {
                printed.insert(x);
            }
        }
        let (mut cache, mut touch_cache) = (StepCache::default(), StepCache::default());
        let (mut plain_touched, mut stepped_touched) = (Vec::new(), Vec::new());
        for q in t.configurations() {
            let plain = c.collision(q, &printed);
            assert_eq!(
                c.collision_stepped(q, &printed, &mut cache),
                plain,
                "{e} at {q:?}"
            );
            plain_touched.clear();
            stepped_touched.clear();
            c.touched_elements(q, &printed, &mut plain_touched);
            c.touched_elements_stepped(q, &printed, &mut stepped_touched, &mut touch_cache);
            plain_touched.sort_unstable();
            stepped_touched.sort_unstable();
            assert_eq!(stepped_touched, plain_touched, "{e} at {q:?}");
            steps += 1;
            hits += plain.is_some() as usize;
            touched += plain_touched.len();
        }
    }
    assert!(
        steps > 1000 && hits > 50 && hits < steps && touched > hits,
        "{hits} contacts ({touched} bars touched) in {steps} steps"
    );
}

#[test]
fn stepped_checks_through_self_collisions_give_the_plain_checks_answers() {
    // Small steps through configurations where the arm folds into itself:
    // with one StepCache for the motion, the stepped check must report
    // exactly the contacts the plain check does, entering and leaving each
    // self collision at the same step. Both robots.
    let problem = bars(&[([-600.0, 0.0, 0.0], [-600.0, 0.0, 100.0])]);
    let mesh = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/robots/kuka_kr6_r900/urdf/kuka_kr6_r900_extrusion.urdf");
    let mut robots = vec![Robot::default_robot().unwrap()];
    if mesh.exists() {
        robots.push(Robot::from_urdf_file(&mesh, None).unwrap());
    }
    let bodies = Arc::new(ElementBodies::new(&problem, ElementBodySettings::default()));
    let empty = PrintedSet::empty(1);
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for robot in robots {
        let c = CollisionChecker::new(
            Arc::new(robot),
            bodies.clone(),
            CollisionSettings {
                floor_z_m: -1.0,
                ..CollisionSettings::default()
            },
        )
        .unwrap();
        let robot = c.robot().clone();
        let (mut motions, mut changes, mut steps) = (0, 0, 0);
        for _ in 0..20_000 {
            let mid: Configuration = std::array::from_fn(|k| {
                let l = &robot.limits[k];
                rng.random_range(l.lower_rad..=l.upper_rad)
            });
            if !matches!(c.collision(&mid, &empty), Some(hit) if matches!(hit.obstacle, Obstacle::Link(_)))
            {
                continue;
            }
            let dir: Configuration = std::array::from_fn(|_| rng.random_range(-0.01..=0.01));
            let mut cache = StepCache::default();
            let mut last = None;
            for s in -150i32..=150 {
                let q: Configuration = std::array::from_fn(|k| mid[k] + dir[k] * s as f64);
                if !robot.within_limits(&q) {
                    continue;
                }
                let plain = c.collision(&q, &empty);
                assert_eq!(c.collision_stepped(&q, &empty, &mut cache), plain, "{q:?}");
                changes += (last.is_some() && last != Some(plain.is_some())) as usize;
                last = Some(plain.is_some());
                steps += 1;
            }
            motions += 1;
            if motions == 40 {
                break;
            }
        }
        assert!(
            motions == 40 && changes >= 8,
            "{motions} motions, {changes} changes in {steps} steps"
        );
    }
}

#[test]
fn floor_and_self_collisions_are_found() {
    let problem = default_problem();
    let c = checker(&problem, -0.002);
    let empty = PrintedSet::empty(problem.elements.len());
    let r = c.robot().clone();
    assert_eq!(c.collision(&r.initial_configuration, &empty), None);
    // Shoulder far forward and down: the arm goes through the floor.
    let q: Configuration = [0.0, 0.7, 1.2, 0.0, 0.0, 0.0];
    let contact = c.collision(&q, &empty).expect("below the floor");
    assert_eq!(contact.obstacle, Obstacle::Floor);
    // Forearm folded onto the upper arm.
    let q: Configuration = [0.0, -1.5, 2.7, 0.0, 0.0, 0.0];
    let contact = c.collision(&q, &empty).expect("folded");
    let Obstacle::Link(other) = contact.obstacle else {
        panic!("{contact:?}")
    };
    assert!(
        !r.is_disabled_pair(contact.link, other),
        "a disabled pair was reported"
    );
}

/// A vertical bar where the tool passes at a1 = 0, and two configurations
/// (a1 = ±0.6) on either side of it.
fn bar_across_the_sweep() -> (Problem, Configuration, Configuration) {
    let robot = Robot::default_robot().unwrap();
    let q0 = robot.initial_configuration;
    let tcp = robot.tcp_pose(&q0).translation.vector;
    let x_mm = tcp.x * 1e3;
    let problem = bars(&[([x_mm, 0.0, 0.0], [x_mm, 0.0, 1400.0])]);
    let (mut a, mut b) = (q0, q0);
    a[0] = -0.6;
    b[0] = 0.6;
    (problem, a, b)
}

#[test]
fn swept_segment_check_catches_an_obstacle_between_free_ends() {
    let (problem, a, b) = bar_across_the_sweep();
    let c = checker(&problem, -0.002);
    let printed = PrintedSet::full(1);
    assert_eq!(c.collision(&a, &printed), None);
    assert_eq!(c.collision(&b, &printed), None);
    let hit = c
        .segment_collision(&a, &b, &printed)
        .expect("the bar is in the way");
    assert_eq!(hit.obstacle, Obstacle::Element(0));
    assert_eq!(
        c.segment_collision(&a, &b, &PrintedSet::empty(1)),
        None,
        "unprinted bars are no obstacle"
    );
}

#[test]
fn plan_motion_goes_around_an_obstacle_and_is_deterministic() {
    let (problem, a, b) = bar_across_the_sweep();
    let c = checker(&problem, -0.002);
    let printed = PrintedSet::full(1);
    let settings = TransitSettings::default();
    let (r1, stats) = plan_motion(&c, &a, &b, &printed, 0, 9, &settings);
    let path = r1.expect("a way around the bar");
    assert!(stats.iterations > 0, "not the direct path");
    assert_eq!(path.first(), Some(&a));
    assert_eq!(path.last(), Some(&b));
    assert_eq!(c.path_collision(&path, &printed), None);
    assert!(path.iter().all(|q| c.robot().within_limits(q)));
    let (r2, _) = plan_motion(&c, &a, &b, &printed, 0, 9, &settings);
    assert_eq!(r2.unwrap(), path, "same seed, same path");
    // Without the bar the direct motion is returned.
    let (direct, _) = plan_motion(&c, &a, &b, &PrintedSet::empty(1), 0, 9, &settings);
    assert_eq!(direct.unwrap(), vec![a, b]);
}

#[test]
fn transits_between_extrusions_take_proven_detours_before_any_search() {
    // The default tower printed bar by bar: each transit from one
    // extrusion's retreat to the next one's approach. A detour is taken
    // only where the straight motion is blocked, without search, and every
    // path returned is proven clear among what is printed then.
    let problem = default_problem();
    let p = planner(&problem);
    let c = p.checker();
    let m = problem.elements.len();
    let settings = TransitSettings::default();
    let mut printed = PrintedSet::empty(m);
    let mut last: Option<Configuration> = None;
    let (mut direct, mut via, mut searched) = (0, 0, 0);
    for e in 0..m {
        let [a, b] = problem.elements[e].nodes;
        let Ok(t) = p.sample_extrusion_from(e, &[a, b], &printed, 2, e as u64).0 else {
            printed.insert(e);
            last = None;
            continue;
        };
        if let Some(s) = last {
            let g = *t.first();
            let (r, stats) = plan_motion(c, &s, &g, &printed, 0, e as u64, &settings);
            let path = r.expect("a transit between two extrusions");
            assert_eq!((path.first(), path.last()), (Some(&s), Some(&g)));
            assert!(path.iter().all(|q| c.robot().within_limits(q)));
            assert_eq!(c.path_collision(&path, &printed), None, "transit to {e}");
            if stats.direct {
                direct += 1;
                assert_eq!(path.len(), 2);
            } else if stats.via {
                via += 1;
                assert_eq!(stats.iterations, 0, "no search");
                assert!(
                    c.segment_collision(&s, &g, &printed).is_some(),
                    "straight was free"
                );
            } else {
                searched += 1;
            }
        }
        printed.insert(e);
        last = Some(*t.last());
    }
    assert!(
        via > 0 && direct + via > searched,
        "{direct} direct, {via} detours, {searched} searched"
    );
}

#[test]
fn plan_motion_refuses_a_goal_in_collision() {
    let (problem, a, _) = bar_across_the_sweep();
    let c = checker(&problem, -0.002);
    let goal = c.robot().initial_configuration; // tool inside the bar's sweep at a1 = 0
    let printed = PrintedSet::full(1);
    assert!(c.collision(&goal, &printed).is_some());
    let (r, _) = plan_motion(&c, &a, &goal, &printed, 0, 1, &TransitSettings::default());
    assert!(
        matches!(r, Err(TransitFailure::GoalInvalid(Some(_)))),
        "{r:?}"
    );
}

#[test]
fn extrusion_follows_the_element_with_constant_orientation() {
    let problem = default_problem();
    let p = planner(&problem);
    let m = problem.elements.len();
    let robot = p.checker().robot().clone();
    let settings = ExtrusionSettings::default();
    let mut printed = PrintedSet::empty(m);
    let mut found = 0;
    // Elements in index order: the tower's columns, rings and diagonals, level by level.
    for e in 0..m {
        let (res, _) = p.sample_extrusion(e, &printed, 2, 100 + e as u64);
        let Ok(t) = res else { continue };
        found += 1;
        assert_eq!(t.element, e);
        let [a, b] = problem.elements[e].nodes;
        assert!((t.from == a && t.to == b) || (t.from == b && t.to == a));
        assert!(
            p.node_is_printed(t.from, &printed),
            "starts at a printed or grounded node"
        );
        let p1 = Vector3::from(problem.nodes[t.from].position_m);
        let p2 = Vector3::from(problem.nodes[t.to].position_m);
        let z = t.tool_orientation * Vector3::z();
        assert!(
            (p2 - p1).dot(&z) <= 1e-12,
            "tool axis in the hemisphere opposite the print direction"
        );
        let back = -z * settings.retraction_m;
        let on_segment = |q: &Configuration, s: Vector3<f64>, f: Vector3<f64>| {
            let pose = robot.tcp_pose(q);
            assert!(
                pose.rotation.angle_to(&t.tool_orientation) < 1e-9,
                "orientation held"
            );
            let x = pose.translation.vector;
            let d = f - s;
            let u = ((x - s).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
            assert!((s + d * u - x).norm() < 1e-9, "TCP {x:?} off the segment");
        };
        t.approach.iter().for_each(|q| on_segment(q, p1 + back, p1));
        t.extrusion.iter().for_each(|q| on_segment(q, p1, p2));
        t.retreat.iter().for_each(|q| on_segment(q, p2, p2 + back));
        assert!((robot.tcp_pose(t.first()).translation.vector - (p1 + back)).norm() < 1e-9);
        assert!((robot.tcp_pose(t.last()).translation.vector - (p2 + back)).norm() < 1e-9);
        let len = (p2 - p1).norm();
        assert_eq!(
            t.extrusion.len(),
            (len / settings.waypoint_step_m).ceil() as usize + 1,
            "1 mm waypoints"
        );
        let all: Vec<Configuration> = t.configurations().copied().collect();
        for w in all.windows(2) {
            assert!(max_joint_gap_rad(&w[0], &w[1]) <= settings.max_joint_step_rad);
        }
        assert!(all.iter().all(|q| robot.within_limits(q)));
        assert_eq!(
            p.checker().path_collision(&all, &printed),
            None,
            "collision-free against P"
        );
        printed.insert(e);
    }
    assert!(found >= m / 2, "{found} of {m} elements extruded in order");
}

#[test]
fn extrusion_is_deterministic_for_a_seed() {
    let problem = default_problem();
    let p = planner(&problem);
    let printed = PrintedSet::empty(problem.elements.len());
    let (a, _) = p.sample_extrusion(0, &printed, 0, 42);
    let (b, _) = p.sample_extrusion(0, &printed, 0, 42);
    let (c, _) = p.sample_extrusion(0, &printed, 0, 43);
    let (a, b, c) = (a.unwrap(), b.unwrap(), c.unwrap());
    assert_eq!(a, b);
    assert_ne!(a.tool_orientation, c.tool_orientation);
}

#[test]
fn extrusion_needs_a_printed_or_grounded_end() {
    let problem = default_problem();
    let p = planner(&problem);
    let m = problem.elements.len();
    // The last element is at the top of the tower: nothing around it printed.
    let (r, stats) = p.sample_extrusion(m - 1, &PrintedSet::empty(m), 0, 1);
    assert_eq!(r.unwrap_err(), ExtrusionFailure::NoStartNode);
    assert_eq!(stats.orientations, 0);
}

#[test]
fn out_of_reach_element_fails_with_a_budget_growing_with_the_attempt() {
    // 3 m away from the robot.
    let problem = bars(&[([3000.0, 0.0, 0.0], [3000.0, 0.0, 50.0])]);
    let p = planner(&problem);
    for attempt in [0u32, 1, 4] {
        let (r, stats) = p.sample_extrusion(0, &PrintedSet::empty(1), attempt, 5);
        let Err(ExtrusionFailure::Exhausted { stats: s, .. }) = r else {
            panic!("{r:?}")
        };
        assert_eq!(s, stats);
        // No orientation can be realised, so none counts against the budget of
        // 20 (i + 1): the sampler redraws up to 10 × that many, then gives up.
        assert_eq!(stats.orientations, 10 * 20 * (attempt as usize + 1));
        assert_eq!(stats.no_ik, stats.orientations, "no IK solution anywhere");
    }
}

/// The reason the collision model works in millimetres (see geometry::convert).
#[test]
fn parry_gjk_is_exact_in_millimetres() {
    use parry3d::math::{Pose, Rotation, Vector};
    use parry3d::shape::Capsule;
    let gap = |scale: f32| {
        // Capsules of radii 8 and 0.8 (× scale), crossing at right angles, 1.7 apart.
        let a = Capsule::new_y(2.0 * scale, 8.0 * scale);
        let b = Capsule::new_y(10.0 * scale, 0.8 * scale);
        let pa = Pose::from_parts(
            Vector::new(600.0, 180.0, 50.0) * scale,
            Rotation::from_rotation_y(0.3),
        );
        let pb = pa
            * Pose::from_parts(
                Vector::new(10.5 * scale, 0.0, 0.0),
                Rotation::from_rotation_x(1.2),
            );
        let d = parry3d::query::distance(&pa, &a, &pb, &b).unwrap().distance;
        let hit = parry3d::query::intersection_test(&pa, &a, &pb, &b)
            .unwrap()
            .intersecting;
        (d / scale, hit)
    };
    let (mm, hit_mm) = gap(1.0);
    assert!(
        (mm - 1.7).abs() < 1e-3 && !hit_mm,
        "millimetres: {mm} {hit_mm}"
    );
    let (m, hit_m) = gap(1e-3);
    // When this starts failing, parry3d has fixed its tolerance and metres would do.
    assert!((m - 1.7).abs() > 0.1 || hit_m, "metres: {m} {hit_m}");
}

#[test]
fn segment_distance_is_exact_for_short_skew_segments() {
    use filament::geometry::segment_segment_distance_sq;
    use parry3d::math::Vector;
    // A 4 mm segment along x and a 20 mm one along z, 10.5 mm apart along y.
    let d = segment_segment_distance_sq(
        Vector::new(-2.0, 0.0, 0.0),
        Vector::new(2.0, 0.0, 0.0),
        Vector::new(1.0, 10.5, -10.0),
        Vector::new(1.0, 10.5, 10.0),
    );
    assert!((d.sqrt() - 10.5).abs() < 1e-5);
    // In metres the same answer (parry3d's own routine treats these as parallel).
    let d = segment_segment_distance_sq(
        Vector::new(-0.002, 0.0, 0.0),
        Vector::new(0.002, 0.0, 0.0),
        Vector::new(0.001, 0.0105, -0.01),
        Vector::new(0.001, 0.0105, 0.01),
    );
    assert!((d.sqrt() - 0.0105).abs() < 1e-8);
    // Parallel, overlapping: the offset between the lines.
    let d = segment_segment_distance_sq(
        Vector::new(0.0, 0.0, 0.0),
        Vector::new(10.0, 0.0, 0.0),
        Vector::new(5.0, 3.0, 4.0),
        Vector::new(15.0, 3.0, 4.0),
    );
    assert!((d - 25.0).abs() < 1e-4);
    // End to end.
    let d = segment_segment_distance_sq(
        Vector::new(0.0, 0.0, 0.0),
        Vector::new(1.0, 0.0, 0.0),
        Vector::new(3.0, 0.0, 0.0),
        Vector::new(3.0, 1.0, 0.0),
    );
    assert!((d - 4.0).abs() < 1e-6);
}

#[test]
fn swept_checks_move_no_point_more_than_the_step() {
    // The per-joint resolution is max_step over the joint's lever: verify
    // by FK that one step of any single joint moves the TCP (the farthest
    // point of the tool) by at most max_step, over random configurations.
    let problem = filament::problem::generate::lattice_tower(1, 60.0, 40.0);
    let c = checker(&problem, -0.002);
    let step = c.settings().max_step_m;
    let res = *c.resolution_rad();
    // Base joints turn the whole arm: finer steps than the wrist.
    assert!(res[0] < res[5], "{res:?}");
    let robot = c.robot().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let mut q: Configuration = [0.0; 6];
        for (v, l) in q.iter_mut().zip(&robot.limits) {
            *v = rng.random_range(l.lower_rad..=l.upper_rad);
        }
        let p0 = robot.tcp_pose(&q).translation.vector;
        for j in 0..6 {
            let mut q1 = q;
            q1[j] += res[j];
            let moved = (robot.tcp_pose(&q1).translation.vector - p0).norm();
            assert!(moved <= step * 1.0001, "joint {j}: {moved} m > {step} m");
        }
    }
}

/// A checker that checks motions only at the sampled joint steps of `max_step_m`.
fn sampled_checker(problem: &Problem, max_step_m: f64, floor_z_m: f64) -> CollisionChecker {
    let robot = Arc::new(Robot::default_robot().unwrap());
    let bodies = Arc::new(ElementBodies::new(problem, ElementBodySettings::default()));
    let settings = CollisionSettings {
        method: CheckMethod::Sampled,
        max_step_m,
        floor_z_m,
        ..CollisionSettings::default()
    };
    CollisionChecker::new(robot, bodies, settings).unwrap()
}

#[test]
fn body_levers_bound_how_far_any_body_moves() {
    // Conservative advancement rests on this: turning joint k by δ moves no
    // point of body β more than lever[β][k]·δ. Check the bounding-sphere
    // centres (and the sphere's far side) by FK over random configurations.
    let problem = filament::problem::generate::lattice_tower(1, 60.0, 40.0);
    let c = checker(&problem, -0.002);
    let robot = c.robot().clone();
    let levers = c.levers_mm();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let centre_of = |q: &Configuration, i: usize| {
        let b = &c.bodies().bodies[i];
        let pose = convert::pose(&(robot.link_poses(q)[b.link] * b.origin));
        b.bounding_sphere(&pose).0
    };
    for _ in 0..100 {
        let mut q: Configuration = [0.0; 6];
        for (v, l) in q.iter_mut().zip(&robot.limits) {
            *v = rng.random_range(l.lower_rad..=l.upper_rad);
        }
        for i in 0..c.bodies().bodies.len() {
            let p0 = centre_of(&q, i);
            for k in 0..6 {
                let delta = 0.01;
                let mut q1 = q;
                q1[k] += delta;
                let moved = (centre_of(&q1, i) - p0).length();
                let bound = levers[i][k] * delta as f32;
                assert!(
                    moved <= bound * 1.001 + 1e-3,
                    "body {i} joint {k}: {moved} mm > {bound} mm"
                );
            }
        }
    }
}

#[test]
fn rates_measured_at_a_segment_start_bound_every_body_point_along_it() {
    // Conservative advancement steps by these rates: no point of a body may
    // travel farther along the segment than its rate. Points of each body
    // (its bounding sphere's centre, and points of the balls whose union
    // holds it: a capsule's end balls, a hull's vertices; fixed in the
    // body) are followed by FK in fine steps along random segments, short
    // and long; the rates never exceed the configuration-free levers' and
    // are well below them on average.
    let problem = filament::problem::generate::lattice_tower(1, 60.0, 40.0);
    let c = checker(&problem, -0.002);
    let robot = c.robot().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut rates, mut sum_new, mut sum_old) = (Vec::new(), 0.0f64, 0.0f64);
    let mut nearest_bound = 0.0f64;
    let steps = 400;
    for trial in 0..60 {
        let span = if trial % 2 == 0 { 0.05 } else { 1.0 };
        let mut a: Configuration = [0.0; 6];
        let mut dq = [0.0; 6];
        for k in 0..6 {
            let l = &robot.limits[k];
            a[k] = rng.random_range(l.lower_rad..=l.upper_rad);
            dq[k] = rng.random_range(-span..=span);
        }
        c.body_rates_mm(&robot.link_poses(&a), &dq, &mut rates);
        let poses: Vec<_> = (0..=steps)
            .map(|s| {
                let t = s as f64 / steps as f64;
                let q: Configuration = std::array::from_fn(|k| a[k] + dq[k] * t);
                robot.link_poses(&q)
            })
            .collect();
        for (i, b) in c.bodies().bodies.iter().enumerate() {
            let old: f32 = (0..6)
                .map(|k| c.levers_mm()[i][k] * dq[k].abs() as f32)
                .sum();
            assert!(
                rates[i] <= old * 1.0001 + 1e-4,
                "body {i}: {} > {old}",
                rates[i]
            );
            sum_new += rates[i] as f64;
            sum_old += old as f64;
            // The centre, and points of up to 8 balls drawn at random (each
            // ball's point farthest along a random direction).
            let balls = b.points_mm();
            let mut points = vec![b.sphere_in_link_m().0];
            for _ in 0..8.min(balls.len()) {
                let (p, r_mm) = balls[rng.random_range(0..balls.len())];
                let dir = Vector3::new(
                    rng.random_range(-1.0..=1.0),
                    rng.random_range(-1.0..=1.0),
                    rng.random_range(-1.0..=1.0),
                )
                .normalize();
                let local = nalgebra::Point3::from(p.coords / 1e3 + dir * (r_mm / 1e3));
                points.push(b.origin * local);
            }
            for p in &points {
                let mut travelled_mm = 0.0;
                for w in poses.windows(2) {
                    travelled_mm += (w[1][b.link] * p - w[0][b.link] * p).norm() * 1e3;
                }
                assert!(
                    travelled_mm <= rates[i] as f64 * 1.001 + 1e-3,
                    "trial {trial} body {i}: {travelled_mm} mm > rate {}",
                    rates[i]
                );
                nearest_bound = nearest_bound.max(travelled_mm / (rates[i] as f64).max(1e-9));
            }
        }
    }
    eprintln!(
        "rates / lever rates: {:.3}; farthest travel / rate: {nearest_bound:.3}",
        sum_new / sum_old
    );
    // Tighter than the levers on average (these are exact next to each
    // body, so by little), and not vacuous: some point travels close to it.
    assert!(
        sum_new < 0.99 * sum_old,
        "tighter than the levers on average"
    );
    assert!(
        nearest_bound > 0.7,
        "farthest travel only {nearest_bound} of the rate"
    );
}

#[test]
fn a_bar_between_two_samples_is_caught() {
    // The arm sweeps past a bar; checking only the two ends (a step longer
    // than the sweep) misses it, conservative advancement does not.
    let (problem, a, b) = bar_across_the_sweep();
    let printed = PrintedSet::full(1);
    let coarse = sampled_checker(&problem, 5.0, -0.002);
    assert_eq!(coarse.steps(&a, &b), 1, "the whole sweep is one step");
    assert_eq!(
        coarse.segment_collision(&a, &b, &printed),
        None,
        "the gap hides the bar"
    );
    let certified = checker(&problem, -0.002);
    let (t, n) = certified
        .certified_segment(&a, &b, &printed)
        .expect_err("the bar is in the way");
    assert_eq!(n.contact.obstacle, Obstacle::Element(0));
    assert!(t > 0.0 && t < 1.0, "between the ends: t = {t}");
    // The bar away from the sweep: the motion is certified, with its clearance.
    let far = bars(&[([-600.0, 0.0, 0.0], [-600.0, 0.0, 300.0])]);
    let free = checker(&far, -0.002)
        .certified_segment(&a, &b, &PrintedSet::full(1))
        .expect("nothing in the way");
    assert!(free.steps >= 2, "{free:?}");
}

#[test]
fn a_self_collision_between_two_samples_is_caught() {
    // Build (deterministically) motions whose ends are free but whose middle
    // folds the arm into itself: from a configuration in self-collision,
    // move one joint each way until the arm is free again.
    let problem = bars(&[([-600.0, 0.0, 0.0], [-600.0, 0.0, 100.0])]);
    let c = checker(&problem, -1.0);
    let coarse = sampled_checker(&problem, 5.0, -1.0);
    let robot = c.robot().clone();
    let empty = PrintedSet::empty(1);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut found = 0;
    let free_along = |q: &Configuration, joint: usize, dir: f64| -> Option<Configuration> {
        let mut p = *q;
        for _ in 0..50 {
            p[joint] += dir * 0.02;
            if !robot.within_limits(&p) {
                return None;
            }
            if c.collision(&p, &empty).is_none() {
                return Some(p);
            }
        }
        None
    };
    for _ in 0..20_000 {
        let mut mid: Configuration = [0.0; 6];
        for (v, l) in mid.iter_mut().zip(&robot.limits) {
            *v = rng.random_range(l.lower_rad..=l.upper_rad);
        }
        let Some(hit) = c.collision(&mid, &empty) else {
            continue;
        };
        if !matches!(hit.obstacle, Obstacle::Link(_)) {
            continue;
        }
        let joint = rng.random_range(0..6);
        let (Some(a), Some(b)) = (free_along(&mid, joint, -1.0), free_along(&mid, joint, 1.0))
        else {
            continue;
        };
        assert_eq!(coarse.segment_collision(&a, &b, &empty), None, "ends only");
        let (_, n) = c
            .certified_segment(&a, &b, &empty)
            .expect_err("folds into itself");
        assert!(matches!(n.contact.obstacle, Obstacle::Link(_)), "{n:?}");
        found += 1;
        if found == 5 {
            break;
        }
    }
    assert_eq!(found, 5, "the search found too few folding motions");
}

#[test]
fn clearance_of_a_sphere_from_a_bar_and_the_floor_is_analytic() {
    // A robot whose only body is a 10 mm sphere at the TCP; a bar whose axis
    // passes 50 mm from it: clearance 50 − 10 − 0.79375 mm. The floor: TCP
    // height − 10 mm − floor height.
    let urdf = filament::robot::DEFAULT_URDF;
    let mut text = String::new();
    let mut skip = false;
    for line in urdf.lines() {
        if line.contains("<collision>") && line.contains("</collision>") {
            continue;
        }
        if line.trim_start().starts_with("<collision") {
            skip = true;
        }
        if !skip {
            text.push_str(line);
            text.push('\n');
        }
        if line.contains("</collision>") {
            skip = false;
        }
    }
    let text = text.replace(
        "<link name=\"eef_tcp_frame\"/>",
        "<link name=\"eef_tcp_frame\"><collision><origin xyz=\"0 0 0\" rpy=\"0 0 0\"/><geometry><sphere radius=\"0.01\"/></geometry></collision></link>",
    );
    let robot = Robot::from_urdf_str(
        &text,
        std::path::Path::new("test:sphere.urdf"),
        None,
        Some((
            filament::robot::DEFAULT_SRDF,
            std::path::Path::new("test:sphere.srdf"),
        )),
        "eef_tcp_frame",
    )
    .unwrap();
    let q0 = robot.initial_configuration;
    let tcp = robot.tcp_pose(&q0).translation.vector * 1e3;
    // A vertical bar 50 mm beside the TCP in y, tall enough that its
    // shortened body spans the TCP's height (the lowest node is at z = 0).
    let problem = bars(&[(
        [tcp.x, tcp.y + 50.0, 0.0],
        [tcp.x, tcp.y + 50.0, 2.0 * tcp.z],
    )]);
    let bodies = Arc::new(ElementBodies::new(&problem, ElementBodySettings::default()));
    let make = |clearance_m: f64| {
        CollisionChecker::new(
            Arc::new(robot.clone()),
            bodies.clone(),
            CollisionSettings {
                floor_z_m: -0.002,
                clearance_m,
                tip_zone_m: 0.0,
                ..CollisionSettings::default()
            },
        )
        .unwrap()
    };
    let c = make(0.0);
    let bar_radius_mm = 25.4 / 32.0;
    let n = c.nearest(&q0, &PrintedSet::full(1)).unwrap();
    assert_eq!(n.contact.obstacle, Obstacle::Element(0));
    let expected = 50.0 - 10.0 - bar_radius_mm;
    assert!(
        (n.distance_mm as f64 - expected).abs() < 1e-3,
        "{} vs {expected}",
        n.distance_mm
    );
    let n = c.nearest(&q0, &PrintedSet::empty(1)).unwrap();
    assert_eq!(n.contact.obstacle, Obstacle::Floor);
    let floor = tcp.z - 10.0 + 2.0;
    assert!(
        (n.distance_mm as f64 - floor.min(60.0)).abs() < 1e-2,
        "{} vs {floor}",
        n.distance_mm
    );
    // The clearance is a requirement: just under it passes, just over it fails.
    let printed = PrintedSet::full(1);
    assert_eq!(make((expected - 0.1) * 1e-3).collision(&q0, &printed), None);
    assert_eq!(
        make((expected + 0.1) * 1e-3)
            .collision(&q0, &printed)
            .map(|c| c.obstacle),
        Some(Obstacle::Element(0))
    );
}

/// The duck's floor node 84, where three bars lying on the floor and three
/// rising ones meet: whichever of them is printed last has to thread the
/// nozzle between the other five. 20 000 uniform draws find no free
/// orientation for bar 243 there; the plans that exist use one.
/// The ends of `e` that are printed or grounded in `printed`.
fn printed_ends(
    planner: &ExtrusionPlanner,
    problem: &Problem,
    e: usize,
    printed: &PrintedSet,
) -> Vec<usize> {
    problem.elements[e]
        .nodes
        .into_iter()
        .filter(|&n| planner.node_is_printed(n, printed))
        .collect()
}

fn duck_floor_star() -> Option<(Problem, PrintedSet, usize)> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/problems/extrusion/duck.json");
    if !path.exists() {
        eprintln!("skipping: {} not present", path.display());
        return None;
    }
    let problem = filament::problem::read_problem_file(&path).unwrap();
    let mut printed = PrintedSet::empty(problem.elements.len());
    for e in [201, 281, 203, 280, 282] {
        printed.insert(e);
    }
    Some((problem, printed, 243))
}

#[test]
fn refinement_finds_free_orientations_the_draws_miss_and_changes_no_draw() {
    let Some((problem, printed, e)) = duck_floor_star() else {
        return;
    };
    // The tool descent, which runs after the refinement, off in both.
    let drawn_only = ExtrusionPlanner::new(
        &problem,
        checker_for(fixed_kdop_robot(), &problem, -0.002),
        ExtrusionSettings {
            refine_steps_per_attempt: 0,
            descent_steps_per_attempt: 0,
            ..ExtrusionSettings::default()
        },
    );
    let refined = ExtrusionPlanner::new(
        &problem,
        checker_for(fixed_kdop_robot(), &problem, -0.002),
        ExtrusionSettings {
            descent_steps_per_attempt: 0,
            ..ExtrusionSettings::default()
        },
    );
    let starts = problem.elements[e].nodes;
    // Seeds 0..24 and four of the eight (of 1500) whose attempt-0 call the
    // refinement turns into a success (release build, measured once:
    // uniform draws alone pass none of the 1500; nine, 1006 among them,
    // when the contact test screened every waypoint).
    let mut by_refinement = 0;
    for seed in (0..24).chain([527, 801, 842, 999]) {
        let (d, _) = drawn_only.sample_extrusion_from(e, &starts, &printed, 0, seed);
        let (r, _) = refined.sample_extrusion_from(e, &starts, &printed, 0, seed);
        match (&d, &r) {
            // The refinement only runs after every draw failed.
            (Ok(a), Ok(b)) => assert_eq!(a, b),
            (Ok(_), Err(_)) => panic!("seed {seed}: a draw passed, the refined call failed"),
            (Err(_), Ok(t)) => {
                // What it found is collision-free, between waypoints too.
                assert_eq!(t.element, e);
                assert_eq!(refined.trajectory_collision(t, &printed), None);
                let path: Vec<_> = t.configurations().copied().collect();
                let to_end = &path[..t.approach.len() + t.extrusion.len() - 1];
                let c = refined.checker();
                assert!(c.certified_path(to_end, &printed).is_ok());
                assert!(c.certified_path(&t.retreat, &printed.with(e)).is_ok());
                by_refinement += 1;
            }
            (Err(_), Err(_)) => {}
        }
    }
    assert!(by_refinement >= 4, "refinement found {by_refinement}");
    // Deterministic for a seed.
    let again = refined
        .sample_extrusion_from(e, &starts, &printed, 0, 527)
        .0;
    assert_eq!(
        again.ok(),
        refined
            .sample_extrusion_from(e, &starts, &printed, 0, 527)
            .0
            .ok()
    );
}

/// The tool descent turns failed calls into extrusions at the duck's
/// six-bar floor node, where draws and refinement almost never find one,
/// and changes nothing where they do: it runs only after both failed.
/// What it finds is collision-free, proven between waypoints too.
#[test]
fn tool_descent_finds_free_orientations_that_draws_and_refinement_miss() {
    let Some((problem, printed, e)) = duck_floor_star() else {
        return;
    };
    let without = ExtrusionPlanner::new(
        &problem,
        checker_for(fixed_kdop_robot(), &problem, -0.002),
        ExtrusionSettings {
            descent_steps_per_attempt: 0,
            ..ExtrusionSettings::default()
        },
    );
    let with = ExtrusionPlanner::new(
        &problem,
        checker_for(fixed_kdop_robot(), &problem, -0.002),
        ExtrusionSettings::default(),
    );
    assert!(with.settings.descent_steps_per_attempt > 0);
    let starts = problem.elements[e].nodes;
    // Seeds 0..24 and four of the nine (of 600) whose attempt-0 call the
    // descent turns into a success (release build, measured once: without
    // it 1 of the 600 calls succeeds, with it 10).
    let mut by_descent = 0;
    for seed in (0..24).chain([13, 51, 186, 245]) {
        let (a, _) = without.sample_extrusion_from(e, &starts, &printed, 0, seed);
        let (b, _) = with.sample_extrusion_from(e, &starts, &printed, 0, seed);
        match (&a, &b) {
            (Ok(x), Ok(y)) => assert_eq!(x, y),
            (Ok(_), Err(_)) => panic!("seed {seed}: found without the descent, not with it"),
            (Err(_), Ok(t)) => {
                assert_eq!(t.element, e);
                assert_eq!(with.trajectory_collision(t, &printed), None);
                let path: Vec<_> = t.configurations().copied().collect();
                let to_end = &path[..t.approach.len() + t.extrusion.len() - 1];
                let c = with.checker();
                assert!(c.certified_path(to_end, &printed).is_ok());
                assert!(c.certified_path(&t.retreat, &printed.with(e)).is_ok());
                // The tool axis trails the print direction (SAMPLEORIENTATION's hemisphere).
                let (p1, p2) = (
                    problem.nodes[t.from].position_m,
                    problem.nodes[t.to].position_m,
                );
                let dir = nalgebra::Vector3::from(p2) - nalgebra::Vector3::from(p1);
                assert!((t.tool_orientation * nalgebra::Vector3::z()).dot(&dir) <= 0.0);
                by_descent += 1;
            }
            (Err(_), Err(_)) => {}
        }
    }
    assert!(by_descent >= 4, "the descent found {by_descent}");
    // Deterministic for a seed.
    let once = with.sample_extrusion_from(e, &starts, &printed, 0, 13).0;
    assert!(once.is_ok());
    assert_eq!(
        once.ok(),
        with.sample_extrusion_from(e, &starts, &printed, 0, 13)
            .0
            .ok()
    );
}

/// A failed SAMPLEEXTRUSION, tool descent included, fails the same way
/// with only the bars it reported printed: what a nogood assumes.
#[test]
fn a_failed_extrusion_fails_again_with_only_the_bars_it_reported() {
    let Some((problem, star, e)) = duck_floor_star() else {
        return;
    };
    // The star and a third of the rest of the duck.
    let mut printed = star.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for x in (0..problem.elements.len()).filter(|&x| x != e) {
        if rng.random_bool(0.33) {
            printed.insert(x);
        }
    }
    let planner = planner(&problem);
    let starts = problem.elements[e].nodes;
    let (mut failures, mut fewer) = (0, 0);
    for seed in 0..10 {
        let mut reported = Vec::new();
        let (r, stats) =
            planner.sample_extrusion_recording(e, &starts, &printed, 0, seed, &mut |x| {
                reported.push(x)
            });
        if r.is_ok() {
            continue;
        }
        failures += 1;
        let mut only = PrintedSet::empty(problem.elements.len());
        for &x in &reported {
            assert!(
                printed.contains(x),
                "seed {seed}: reported {x}, not printed"
            );
            only.insert(x);
        }
        let (again, again_stats) = planner.sample_extrusion_from(e, &starts, &only, 0, seed);
        assert!(again.is_err(), "seed {seed}: passes with only {reported:?}");
        assert_eq!(stats, again_stats, "seed {seed}");
        fewer += (only.len() < printed.len()) as usize;
    }
    assert!(
        failures >= 5 && fewer == failures,
        "{failures} failures, {fewer} with fewer bars"
    );
}

/// FORWARDCHECK's draws: each branch's hit set is exact at the waypoints
/// (printing any one element of it makes the branch collide), the answer
/// for a printed set does not depend on what was asked before, and the
/// conflict of a failure generalises: with only its elements printed the
/// element is still blocked, with none of the star's bars it is not.
#[test]
fn forward_check_draws_know_what_blocks_them_and_their_conflicts_generalise() {
    let Some((problem, printed, e)) = duck_floor_star() else {
        return;
    };
    let planner = planner(&problem);
    let starts = printed_ends(&planner, &problem, e, &printed);
    let window = DrawWindow {
        budget: 20,
        max_draws: 200,
    };
    let free = |s: &mut ObstructionStream, printed: &PrintedSet| {
        let (found, computed) = s.free_draw(&planner, printed, window, 0);
        (found.is_some(), computed)
    };
    let mut asked = ObstructionStream::new(e, starts.clone(), 11);
    let (any, computed) = free(&mut asked, &printed);
    assert!(!any, "the star's last bar has no free draw");
    assert!(computed >= window.budget);
    // Asked again: nothing to compute, the same answer.
    assert_eq!(free(&mut asked, &printed), (false, 0));
    let conflict = asked.conflict(&printed, window);
    assert!(!conflict.is_empty());
    assert!(conflict.windows(2).all(|w| w[0] < w[1]));
    assert!(conflict.iter().all(|&x| printed.contains(x as usize)));
    let mut only = PrintedSet::empty(problem.elements.len());
    for &x in &conflict {
        only.insert(x as usize);
    }
    let only_starts = printed_ends(&planner, &problem, e, &only);
    // A fresh stream, asked in another order, agrees with the first.
    let nothing = PrintedSet::empty(problem.elements.len());
    let mut fresh = ObstructionStream::new(e, starts.clone(), 11);
    assert!(
        free(&mut fresh, &nothing).0,
        "with none of the star printed the bar is free"
    );
    assert!(!free(&mut fresh, &printed).0);
    if only_starts == starts {
        assert!(!free(&mut fresh, &only).0);
    }
    // Hit sets are exact at the waypoints: each element of one, printed
    // alone, makes that branch collide.
    let mut checked = 0;
    let mut first = 0;
    while let (Some((k, draw)), _) = asked.free_draw(&planner, &nothing, window, first) {
        for (q0, hits) in &draw.branches {
            for &x in hits.iter().take(3) {
                let alone = PrintedSet::empty(problem.elements.len()).with(x as usize);
                let t = planner.extrusion_along(e, draw.from, &draw.orientation, q0, &alone);
                assert!(t.is_none(), "draw {k}: element {x} is in the hit set");
                checked += 1;
            }
        }
        first = k + 1;
    }
    assert!(checked > 0);
}

/// FORWARDCHECK's refinement: where every fixed draw of a bar meets a
/// printed bar, the walk from the branch that meets the fewest of them
/// finds a free orientation (a duck bar by the floor whose three
/// neighbours leave it a narrow cone: no free draw in the window, a free
/// walk for 9 of 20 seeds at 100 steps, measured), its extrusion is
/// collision-free between waypoints too, and it is the same for a seed.
#[test]
fn forward_check_refinement_finds_what_the_fixed_draws_miss() {
    let Some((problem, _, _)) = duck_floor_star() else {
        return;
    };
    let planner = planner(&problem);
    let e = 114;
    let mut printed = PrintedSet::empty(problem.elements.len());
    for x in [74, 174, 178] {
        printed.insert(x);
    }
    let starts = printed_ends(&planner, &problem, e, &printed);
    let window = DrawWindow {
        budget: 20,
        max_draws: 200,
    };
    let mut stream = ObstructionStream::new(e, starts, 11);
    assert!(stream.free_draw(&planner, &printed, window, 0).0.is_none());
    let met = |hits: &[u32]| {
        hits.iter()
            .filter(|&&x| printed.contains(x as usize))
            .count()
    };
    let (draw, q0) = stream.nearest_branch(&printed, window).expect("a branch");
    let (draw, q0) = (draw.clone(), *q0);
    let nearest = met(&draw.branches.iter().find(|(q, _)| *q == q0).unwrap().1);
    // It meets no more printed bars than any other branch of the window.
    let nothing = PrintedSet::empty(problem.elements.len());
    let mut first = 0;
    while let (Some((k, d)), _) = stream.free_draw(&planner, &nothing, window, first) {
        assert!(d.branches.iter().all(|(_, h)| met(h) >= nearest));
        first = k + 1;
    }
    assert!(first > 0 && nearest > 0);
    let c = planner.checker();
    let mut found = 0;
    for seed in 0..20 {
        let walk =
            |seed| planner.refine_from(e, draw.from, &draw.orientation, &q0, 100, &printed, seed);
        let t = walk(seed);
        assert_eq!(
            t,
            walk(seed),
            "seed {seed}: the walk is a function of its seed"
        );
        if let Some(t) = t {
            let to_end: Vec<Configuration> = t
                .approach
                .iter()
                .chain(t.extrusion.iter().skip(1))
                .copied()
                .collect();
            assert!(c.certified_path(&to_end, &printed).is_ok());
            assert!(c.certified_path(&t.retreat, &printed.with(e)).is_ok());
            found += 1;
        }
    }
    assert!(found >= 4, "refinement found {found} of 20");
}

/// Whether the tool alone, with `rotation`, meets the floor or a bar of
/// `printed` at one of `n + 1` TCP points along element `e`.
fn tool_touches_along(
    c: &CollisionChecker,
    problem: &Problem,
    e: usize,
    rotation: &nalgebra::UnitQuaternion<f64>,
    printed: &PrintedSet,
    n: usize,
) -> bool {
    let (a, b) = problem.element_points(e);
    let (a, b) = (Vector3::from(a), Vector3::from(b));
    let poses: Vec<_> = (0..=n)
        .map(|k| {
            nalgebra::Isometry3::from_parts((a + (b - a) * (k as f64 / n as f64)).into(), *rotation)
        })
        .collect();
    poses.iter().any(|t| c.tool_in_floor(t))
        || c.tool_contact_along(&poses, printed, printed, poses.len())
            .is_some()
}

/// The blocking proof finds the duck's narrow free cone instead of
/// claiming it blocked: bar 243 at its six-bar floor node has free
/// orientations (about 1 in 10⁵ of uniform draws), and the proof's cover
/// of SO(3) reaches one, whose tool the exact test finds clear along the
/// whole bar.
#[test]
fn a_blocking_proof_finds_the_free_cone_sampling_misses() {
    let Some((problem, printed, e)) = duck_floor_star() else {
        return;
    };
    let planner = planner(&problem);
    match planner.prove_tool_blocked(e, &printed) {
        ToolBlockProof::Free(rotation) => {
            let touches =
                tool_touches_along(planner.checker(), &problem, e, &rotation, &printed, 20);
            assert!(!touches, "bar {e}: the free orientation touches");
        }
        other => panic!("bar {e}: {other:?}"),
    }
}

/// bunny_full_tri's floor holds a blocking core (31 bars that each block
/// when the others stand, as sampled). For some of them the proof covers
/// every orientation, and 20 000 uniform draws agree: each meets the floor
/// or a core bar in the exact tool test.
#[test]
fn a_blocking_proof_covers_every_orientation_of_a_boxed_in_bar() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/problems/extrusion/bunny_full_tri.json");
    if !path.exists() {
        eprintln!("skipping: {} not present", path.display());
        return;
    }
    let problem = filament::problem::read_problem_file(&path).unwrap();
    let core = [
        241, 247, 261, 267, 268, 269, 271, 273, 274, 276, 277, 303, 304, 306, 307, 308, 309, 310,
        311, 312, 313, 314, 315, 316, 317, 318, 319, 320, 321, 322, 323,
    ];
    let mut standing = PrintedSet::empty(problem.elements.len());
    for e in core {
        standing.insert(e);
    }
    let planner = planner(&problem);
    let c = planner.checker();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for e in [303, 307, 310] {
        let printed = standing.without(e);
        match planner.prove_tool_blocked(e, &printed) {
            ToolBlockProof::Blocked { cells } => assert!(cells >= 256),
            other => panic!("bar {e}: {other:?}"),
        }
        for _ in 0..20_000 {
            // Uniform over rotations: a uniform point of the unit 4-ball, normalised.
            let rotation = loop {
                let v: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                let n2: f64 = v.iter().map(|x| x * x).sum();
                if n2 > 1e-6 && n2 <= 1.0 {
                    break nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
                        v[0], v[1], v[2], v[3],
                    ));
                }
            };
            let touches = tool_touches_along(c, &problem, e, &rotation, &printed, 10);
            assert!(
                touches,
                "bar {e}: a clear orientation in a proven-blocked cover"
            );
        }
    }
}

/// Settling a blocking core peels what the proof frees: the duck's six
/// bars at node 84 form a core at a small sampling budget (243's free cone
/// is about 1 in 10⁵ of orientations), and settling it finds 243 through
/// the cover and peels on. What is left is proven or names a bar.
#[test]
fn settling_a_core_peels_the_bar_whose_free_cone_sampling_missed() {
    let Some((problem, star, e)) = duck_floor_star() else {
        return;
    };
    let planner = planner(&problem);
    let set = star.with(e);
    let sampled = planner.peel_within(&set, 0, 0);
    assert!(sampled.core.contains(&e), "{:?}", sampled.core);
    let before = sampled.core.len();
    let (settled, proof) = planner.settle_core(sampled, 0, 0);
    assert!(!settled.core.contains(&e));
    assert!(settled.core.len() < before);
    assert!(settled.rounds.iter().flatten().any(|&x| x == e));
    match (&proof, settled.core.is_empty()) {
        (None, true) => {}
        (Some(CoreProof::Proven { .. }), false) => {}
        (Some(CoreProof::Unproven { element, .. }), false) => {
            assert!(settled.core.contains(element))
        }
        other => panic!("{other:?}"),
    }
    eprintln!("settled core {:?}: {proof:?}", settled.core);
}

/// The blocking check with a deadline: one already passed gives up
/// (`None`, nothing half-done is reported); none at all, or one far off,
/// gives exactly what the unbounded check gives.
#[test]
fn a_blocking_check_past_its_deadline_reports_nothing_and_otherwise_the_same() {
    let Some((problem, star, e)) = duck_floor_star() else {
        return;
    };
    let planner = planner(&problem);
    let set = star.with(e);
    let unbounded = planner.peel_within(&set, 0, 0);
    let past = std::time::Instant::now();
    assert_eq!(planner.peel_until(&set, 0, 0, Some(past)), None);
    let far = past + std::time::Duration::from_secs(3600);
    assert_eq!(
        planner.peel_until(&set, 0, 0, Some(far)).as_ref(),
        Some(&unbounded)
    );
    assert_eq!(
        planner.settle_core_until(unbounded.clone(), 0, 0, Some(past)),
        None
    );
    assert_eq!(
        planner.settle_core_until(unbounded.clone(), 0, 0, Some(far)),
        Some(planner.settle_core(unbounded, 0, 0))
    );
}
