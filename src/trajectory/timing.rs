//! TIME PARAMETERISATION of a plan: when the robot reaches each
//! configuration, within every joint's velocity and acceleration limit.
//!
//! - Each motion starts and ends at rest (a transit's waypoints too): the
//!   validator proved straight joint segments between waypoints, and a
//!   robot that blends corners would leave them.
//! - Transit segments get the time-optimal rest-to-rest trapezoid along the
//!   straight joint segment (every joint scaled to finish together),
//!   sampled every `transit_sample_s`.
//! - Approach, extrusion and retreat move the TCP along a line at a
//!   constant speed (`print_speed_m_s` while extruding, `approach_speed_m_s`
//!   else), reached and left with `tcp_accel_m_s2`, no faster than any joint
//!   allows; samples are the plan's waypoints.
//!
//! Limits hold in the discrete sense a controller sees: a segment's
//! velocity is Δq/Δt; the acceleration at a sample is the change between
//! the velocities of the segments beside it over the time between their
//! midpoints (at a motion's ends, from or to rest over half the segment).
//! A motion whose samples break a limit is slowed uniformly by the factor
//! that brings the worst ratio to 1 (velocities scale by 1/k,
//! accelerations by 1/k²), so the limits hold by construction.

use std::ops::Range;

use crate::motion::MotionKind;
use crate::robot::{Configuration, Robot, DOF};

/// PLA bars drawn in mid-air must cool while they are drawn; spatial
/// extrusion setups report 2–10 mm/s.
pub const DEFAULT_PRINT_SPEED_MM_S: f64 = 5.0;
/// Approach and retreat: 1 cm along the tool axis, extruder off.
pub const DEFAULT_APPROACH_SPEED_MM_S: f64 = 20.0;
/// How fast the TCP reaches its speed on a line.
pub const DEFAULT_TCP_ACCEL_MM_S2: f64 = 200.0;
/// URDF gives no acceleration limits: each joint's is taken as its velocity
/// limit reached in this time.
pub const DEFAULT_ACCEL_TIME_S: f64 = 0.5;
/// Share of every joint limit used unless told otherwise.
pub const DEFAULT_SPEED_SCALE: f64 = 0.5;
/// The spacing of a transit's samples.
pub const TRANSIT_SAMPLE_S: f64 = 0.02;

/// Per-joint limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    pub velocity_rad_s: [f64; DOF],
    pub acceleration_rad_s2: [f64; DOF],
}

impl JointLimits {
    /// The robot's velocity limits, accelerations from `accel_time_s`.
    /// `None` when a joint has no (positive) velocity limit.
    pub fn from_robot(robot: &Robot, accel_time_s: f64) -> Option<JointLimits> {
        let v: [f64; DOF] = std::array::from_fn(|k| robot.limits[k].velocity_rad_s);
        if v.iter().any(|v| !(*v > 0.0 && v.is_finite())) || !(accel_time_s > 0.0) {
            return None;
        }
        Some(JointLimits {
            velocity_rad_s: v,
            acceleration_rad_s2: v.map(|v| v / accel_time_s),
        })
    }

    /// Both limits multiplied by `s`.
    pub fn scaled(&self, s: f64) -> JointLimits {
        JointLimits {
            velocity_rad_s: self.velocity_rad_s.map(|v| v * s),
            acceleration_rad_s2: self.acceleration_rad_s2.map(|a| a * s),
        }
    }
}

/// How fast a plan is run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimingSettings {
    /// The limits the timing keeps (already scaled by any speed scale).
    pub limits: JointLimits,
    pub print_speed_m_s: f64,
    pub approach_speed_m_s: f64,
    pub tcp_accel_m_s2: f64,
    pub transit_sample_s: f64,
}

/// One configuration and when it is reached.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedSample {
    pub time_s: f64,
    pub q: Configuration,
    /// Index of the plan's motion it belongs to.
    pub motion: usize,
    /// The plan waypoint it is, `None` for a transit's in-between samples.
    pub waypoint: Option<usize>,
}

/// A motion's place on the timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct TimedMotion {
    pub kind: MotionKind,
    pub element: Option<usize>,
    pub start_s: f64,
    pub duration_s: f64,
    /// Its samples in [`TimedPlan::samples`].
    pub samples: Range<usize>,
    /// The uniform slow-down applied to meet the limits (1: none).
    pub slowed_by: f64,
}

/// The whole plan on one timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct TimedPlan {
    pub samples: Vec<TimedSample>,
    pub motions: Vec<TimedMotion>,
}

/// Where a plan's time goes, seconds.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PrintTime {
    pub total_s: f64,
    pub extruding_s: f64,
    pub transit_s: f64,
    pub approach_retreat_s: f64,
    /// The longest transit: its motion index and duration.
    pub longest_transit: Option<(usize, f64)>,
}

impl TimingSettings {
    /// The documented defaults (print 5 mm/s, approach 20 mm/s, TCP 200
    /// mm/s², half of every joint limit, accelerations in 0.5 s); `None`
    /// when a joint has no velocity limit.
    pub fn defaults(robot: &Robot) -> Option<TimingSettings> {
        Some(TimingSettings {
            limits: JointLimits::from_robot(robot, DEFAULT_ACCEL_TIME_S)?
                .scaled(DEFAULT_SPEED_SCALE),
            print_speed_m_s: DEFAULT_PRINT_SPEED_MM_S * 1e-3,
            approach_speed_m_s: DEFAULT_APPROACH_SPEED_MM_S * 1e-3,
            tcp_accel_m_s2: DEFAULT_TCP_ACCEL_MM_S2 * 1e-3,
            transit_sample_s: TRANSIT_SAMPLE_S,
        })
    }
}

/// A motion the timing cannot handle.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TimingError {
    #[error("motion {motion} waypoint {waypoint}: not a finite configuration")]
    NotFinite { motion: usize, waypoint: usize },
    #[error("motion {motion} starts at another configuration than motion {} ends", motion - 1)]
    Discontinuous { motion: usize },
}

/// A motion as the timing needs it.
pub struct MotionPath<'a> {
    pub kind: MotionKind,
    pub element: Option<usize>,
    pub path: &'a [Configuration],
}

/// A plan file's motions with their configurations (`paths[i]` is motion
/// i's path, from [`crate::plan::MotionEntry::configurations`]).
pub fn motion_paths<'a>(
    plan: &'a crate::plan::PlanFile,
    paths: &'a [Vec<Configuration>],
) -> Vec<MotionPath<'a>> {
    plan.motions
        .iter()
        .zip(paths)
        .map(|(m, p)| MotionPath {
            kind: m.kind,
            element: m.element,
            path: p,
        })
        .collect()
}

/// Times every motion of a plan, one after the other from t = 0.
pub fn time_plan(
    motions: &[MotionPath],
    robot: &Robot,
    settings: &TimingSettings,
) -> Result<TimedPlan, TimingError> {
    let mut out = TimedPlan {
        samples: Vec::new(),
        motions: Vec::with_capacity(motions.len()),
    };
    let mut t = 0.0;
    for (m, motion) in motions.iter().enumerate() {
        for (w, q) in motion.path.iter().enumerate() {
            if !q.iter().all(|v| v.is_finite()) {
                return Err(TimingError::NotFinite {
                    motion: m,
                    waypoint: w,
                });
            }
        }
        if m > 0 {
            let (prev, first) = (motions[m - 1].path.last(), motion.path.first());
            if let (Some(a), Some(b)) = (prev, first) {
                if crate::motion::max_joint_gap_rad(a, b) > 1e-9 {
                    return Err(TimingError::Discontinuous { motion: m });
                }
            }
        }
        let (mut times, points) = match motion.kind {
            MotionKind::Transit => transit_samples(motion.path, settings),
            _ => {
                let speed = if motion.kind == MotionKind::Extrusion {
                    settings.print_speed_m_s
                } else {
                    settings.approach_speed_m_s
                };
                line_samples(motion.path, robot, speed, settings)
            }
        };
        let k = slow_down_needed(&times, &points, &settings.limits);
        if k > 1.0 {
            let k = k * (1.0 + 1e-9);
            times.iter_mut().for_each(|x| *x *= k);
        }
        let first = out.samples.len();
        for (time, (q, waypoint)) in times.iter().zip(&points) {
            out.samples.push(TimedSample {
                time_s: t + time,
                q: *q,
                motion: m,
                waypoint: *waypoint,
            });
        }
        let duration = times.last().copied().unwrap_or(0.0);
        out.motions.push(TimedMotion {
            kind: motion.kind,
            element: motion.element,
            start_s: t,
            duration_s: duration,
            samples: first..out.samples.len(),
            slowed_by: k.max(1.0),
        });
        t += duration;
    }
    Ok(out)
}

/// The rest-to-rest profile s(t) ∈ [0, 1] over a segment whose normalised
/// speed and acceleration are capped by `v` and `a`: (duration, s at time).
fn trapezoid(v: f64, a: f64) -> (f64, impl Fn(f64) -> f64) {
    // Triangle when full speed is never reached.
    let (t_ramp, v_peak) = if v * v / a >= 1.0 {
        ((1.0 / a).sqrt(), (a).sqrt())
    } else {
        (v / a, v)
    };
    let d_ramp = 0.5 * a * t_ramp * t_ramp;
    let t_cruise = ((1.0 - 2.0 * d_ramp) / v_peak).max(0.0);
    let total = 2.0 * t_ramp + t_cruise;
    let s = move |t: f64| {
        if t <= t_ramp {
            0.5 * a * t * t
        } else if t <= t_ramp + t_cruise {
            d_ramp + v_peak * (t - t_ramp)
        } else {
            let r = (total - t).max(0.0);
            1.0 - 0.5 * a * r * r
        }
    };
    (total, s)
}

type Points = Vec<(Configuration, Option<usize>)>;

/// Waypoints without repeats (a zero-length segment has no speed).
fn distinct(path: &[Configuration]) -> Vec<(usize, Configuration)> {
    let mut out: Vec<(usize, Configuration)> = Vec::with_capacity(path.len());
    for (w, q) in path.iter().enumerate() {
        if out
            .last()
            .is_none_or(|(_, p)| crate::motion::max_joint_gap_rad(p, q) > 0.0)
        {
            out.push((w, *q));
        }
    }
    out
}

/// The time of the rest-to-rest move `a → b` along the straight joint
/// segment within `limits` (what a transit segment is given).
pub fn segment_duration_s(a: &Configuration, b: &Configuration, limits: &JointLimits) -> f64 {
    let (mut v, mut acc) = (f64::INFINITY, f64::INFINITY);
    for k in 0..DOF {
        let d = (b[k] - a[k]).abs();
        if d > 0.0 {
            v = v.min(limits.velocity_rad_s[k] / d);
            acc = acc.min(limits.acceleration_rad_s2[k] / d);
        }
    }
    if v.is_infinite() {
        return 0.0;
    }
    trapezoid(v, acc).0
}

fn transit_samples(path: &[Configuration], s: &TimingSettings) -> (Vec<f64>, Points) {
    let pts = distinct(path);
    let mut times = vec![0.0];
    let mut points: Points = vec![(pts[0].1, Some(pts[0].0))];
    let mut t = 0.0;
    for w in pts.windows(2) {
        let (a, b) = (w[0].1, w[1].1);
        let (mut v, mut acc) = (f64::INFINITY, f64::INFINITY);
        for k in 0..DOF {
            let d = (b[k] - a[k]).abs();
            if d > 0.0 {
                v = v.min(s.limits.velocity_rad_s[k] / d);
                acc = acc.min(s.limits.acceleration_rad_s2[k] / d);
            }
        }
        let (duration, profile) = trapezoid(v, acc);
        let n = ((duration / s.transit_sample_s).ceil() as usize).max(4);
        for i in 1..=n {
            let ti = duration * i as f64 / n as f64;
            // The segment ends exactly at the waypoint, not at a + (b − a)·1.
            let q: Configuration = if i == n {
                b
            } else {
                let f = profile(ti);
                std::array::from_fn(|k| a[k] + (b[k] - a[k]) * f)
            };
            times.push(t + ti);
            points.push((q, (i == n).then_some(w[1].0)));
        }
        t += duration;
    }
    (times, points)
}

fn line_samples(
    path: &[Configuration],
    robot: &Robot,
    speed_m_s: f64,
    s: &TimingSettings,
) -> (Vec<f64>, Points) {
    let pts = distinct(path);
    let tcp: Vec<_> = pts
        .iter()
        .map(|(_, q)| robot.tcp_pose(q).translation.vector)
        .collect();
    let n = pts.len();
    // Per segment: length and the fastest TCP speed its joints allow.
    let mut len = Vec::with_capacity(n.saturating_sub(1));
    let mut joint_time = Vec::with_capacity(n.saturating_sub(1));
    for i in 0..n.saturating_sub(1) {
        len.push((tcp[i + 1] - tcp[i]).norm());
        joint_time.push(
            (0..DOF)
                .map(|k| (pts[i + 1].1[k] - pts[i].1[k]).abs() / s.limits.velocity_rad_s[k])
                .fold(0.0, f64::max),
        );
    }
    let cap: Vec<f64> = (0..len.len())
        .map(|i| {
            if joint_time[i] > 0.0 {
                speed_m_s.min(len[i] / joint_time[i])
            } else {
                speed_m_s
            }
        })
        .collect();
    // Speeds at waypoints: at rest at both ends, within the caps of the
    // segments beside them, reachable with the TCP acceleration both ways.
    let mut u = vec![0.0; n];
    for i in 1..n.saturating_sub(1) {
        u[i] = cap[i - 1].min(cap[i]);
    }
    let a = s.tcp_accel_m_s2;
    for i in 1..n {
        u[i] = u[i].min((u[i - 1] * u[i - 1] + 2.0 * a * len[i - 1]).sqrt());
    }
    for i in (0..n.saturating_sub(1)).rev() {
        u[i] = u[i].min((u[i + 1] * u[i + 1] + 2.0 * a * len[i]).sqrt());
    }
    let mut times = vec![0.0];
    let mut t = 0.0;
    for i in 0..len.len() {
        let sum = u[i] + u[i + 1];
        let by_speed = if sum > 1e-12 {
            2.0 * len[i] / sum
        } else {
            2.0 * (len[i] / a).sqrt()
        };
        t += by_speed.max(joint_time[i]).max(1e-6);
        times.push(t);
    }
    (times, pts.into_iter().map(|(w, q)| (q, Some(w))).collect())
}

/// The uniform time scale (≥ 1 means slower) that brings the samples of one
/// rest-to-rest motion within the limits.
fn slow_down_needed(times: &[f64], points: &Points, limits: &JointLimits) -> f64 {
    let q: Vec<Configuration> = points.iter().map(|p| p.0).collect();
    let (rv, ra) = limit_ratios(times, &q, limits);
    rv.max(ra.sqrt())
}

/// The largest |velocity| / limit and |acceleration| / limit over a
/// rest-to-rest motion's samples, in the discrete sense of the module doc.
pub fn limit_ratios(times: &[f64], q: &[Configuration], limits: &JointLimits) -> (f64, f64) {
    let n = q.len();
    if n < 2 {
        return (0.0, 0.0);
    }
    let mut rv: f64 = 0.0;
    let mut ra: f64 = 0.0;
    let seg_v = |i: usize| -> Configuration {
        let dt = times[i + 1] - times[i];
        std::array::from_fn(|k| (q[i + 1][k] - q[i][k]) / dt)
    };
    let mut prev = [0.0; DOF];
    let mut prev_dt = 0.0;
    for i in 0..n - 1 {
        let v = seg_v(i);
        let dt = times[i + 1] - times[i];
        let gap = (prev_dt + dt) / 2.0;
        for k in 0..DOF {
            rv = rv.max(v[k].abs() / limits.velocity_rad_s[k]);
            ra = ra.max(((v[k] - prev[k]) / gap).abs() / limits.acceleration_rad_s2[k]);
        }
        prev = v;
        prev_dt = dt;
    }
    for k in 0..DOF {
        ra = ra.max((prev[k] / (prev_dt / 2.0)).abs() / limits.acceleration_rad_s2[k]);
    }
    (rv, ra)
}

impl TimedPlan {
    /// Where the time goes.
    pub fn print_time(&self) -> PrintTime {
        let mut p = PrintTime {
            total_s: self
                .motions
                .last()
                .map_or(0.0, |m| m.start_s + m.duration_s),
            extruding_s: 0.0,
            transit_s: 0.0,
            approach_retreat_s: 0.0,
            longest_transit: None,
        };
        for (i, m) in self.motions.iter().enumerate() {
            match m.kind {
                MotionKind::Extrusion => p.extruding_s += m.duration_s,
                MotionKind::Transit => {
                    p.transit_s += m.duration_s;
                    if p.longest_transit.is_none_or(|(_, d)| m.duration_s > d) {
                        p.longest_transit = Some((i, m.duration_s));
                    }
                }
                _ => p.approach_retreat_s += m.duration_s,
            }
        }
        p
    }

    /// When each waypoint of motion `m` (of `waypoints` waypoints) is
    /// reached; a repeated waypoint when its first copy was.
    pub fn waypoint_times(&self, m: usize, waypoints: usize) -> Vec<f64> {
        let tm = &self.motions[m];
        let samples = &self.samples[tm.samples.clone()];
        let mut at = tm.start_s;
        let mut next = 0;
        (0..waypoints)
            .map(|w| {
                while next < samples.len() && samples[next].waypoint.is_none_or(|sw| sw <= w) {
                    if samples[next].waypoint == Some(w) {
                        at = samples[next].time_s;
                    }
                    next += 1;
                }
                at
            })
            .collect()
    }

    /// Joint velocity at each sample (rad/s): the mean of the velocities of
    /// the segments beside it; zero where a motion starts or ends.
    pub fn velocities(&self) -> Vec<Configuration> {
        let mut out = vec![[0.0; DOF]; self.samples.len()];
        for m in &self.motions {
            let r = m.samples.clone();
            for i in r.start + 1..r.end.saturating_sub(1) {
                let (a, b, c) = (&self.samples[i - 1], &self.samples[i], &self.samples[i + 1]);
                out[i] = std::array::from_fn(|k| {
                    0.5 * ((b.q[k] - a.q[k]) / (b.time_s - a.time_s)
                        + (c.q[k] - b.q[k]) / (c.time_s - b.time_s))
                });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trapezoid_covers_the_segment_in_the_analytic_time() {
        // Cruise: v = 1, a = 4 → ramps of 0.25 s covering 0.125 each, cruise 0.75 s.
        let (t, s) = trapezoid(1.0, 4.0);
        assert!((t - 1.25).abs() < 1e-12);
        assert!((s(0.25) - 0.125).abs() < 1e-12 && (s(t) - 1.0).abs() < 1e-12 && s(0.0) == 0.0);
        // Triangle: v = 10, a = 4 → 2 × sqrt(1/4) = 1 s.
        let (t, s) = trapezoid(10.0, 4.0);
        assert!((t - 1.0).abs() < 1e-12 && (s(0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn ratios_of_a_constant_acceleration_motion_are_its_own() {
        // q = t² on [0, 1] sampled at 0.1 s: accelerations 2 inside, velocity ≤ 2.
        let times: Vec<f64> = (0..=10).map(|i| i as f64 / 10.0).collect();
        let q: Vec<Configuration> = times
            .iter()
            .map(|t| [t * t, 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect();
        let limits = JointLimits {
            velocity_rad_s: [2.0; DOF],
            acceleration_rad_s2: [2.0; DOF],
        };
        let (rv, ra) = limit_ratios(&times, &q, &limits);
        assert!((rv - 0.95).abs() < 1e-9, "{rv}");
        // The stop at the end from 1.9 rad/s within 0.05 s dominates: 38 rad/s².
        assert!((ra - 19.0).abs() < 1e-9, "{ra}");
    }
}
