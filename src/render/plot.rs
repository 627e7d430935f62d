//! BENCHMARK PLOTS as SVG: lines, steps or points on linear or logarithmic
//! axes with ticks, a legend and a title (the paper's Fig. 7 and 8, and
//! worker scaling).

use std::fmt::Write;

use super::structure::escape_text;

/// One named series of (x, y) points.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// How the points of a series are joined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Straight lines with a marker at each point.
    Lines,
    /// A step function (each value holds until the next x): success rates.
    Steps,
    /// Markers only: scatter plots.
    Points,
}

/// A plot of several series.
#[derive(Clone, Debug)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub log_y: bool,
    /// Fixed y range; `None`: from the data.
    pub y_range: Option<(f64, f64)>,
    pub style: Style,
    /// Tick values on x (e.g. the worker counts); `None`: round numbers.
    pub x_ticks: Option<Vec<f64>>,
    pub series: Vec<Series>,
    pub width_px: u32,
    pub height_px: u32,
}

/// Colour-blind-safe qualitative colours (Okabe–Ito), then repeated.
const PALETTE: [&str; 8] = [
    "#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000", "#f0e442",
];

/// Round tick values covering [lo, hi]: 1, 2 or 5 × 10^k apart.
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

fn format_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
}

impl Axis {
    fn new(values: impl Iterator<Item = f64>, log: bool, fixed: Option<(f64, f64)>) -> Axis {
        if let Some((lo, hi)) = fixed {
            return Axis { lo, hi, log };
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() {
            (lo, hi) = if log { (1.0, 10.0) } else { (0.0, 1.0) };
        }
        if log {
            lo = 10f64.powf(lo.log10().floor());
            hi = 10f64.powf(hi.log10().ceil());
            if hi <= lo {
                hi = lo * 10.0;
            }
        } else {
            if lo > 0.0 && lo < hi * 0.5 {
                lo = 0.0;
            }
            if hi <= lo {
                hi = lo + 1.0;
            }
            let pad = (hi - lo) * 0.05;
            hi += pad;
            if lo != 0.0 {
                lo -= pad;
            }
        }
        Axis { lo, hi, log }
    }

    /// Fraction along the axis, 0 at `lo`.
    fn frac(&self, v: f64) -> f64 {
        if self.log {
            (v.max(self.lo * 1e-3).log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    fn ticks(&self) -> Vec<f64> {
        if self.log {
            let (a, b) = (
                self.lo.log10().round() as i32,
                self.hi.log10().round() as i32,
            );
            (a..=b).map(|k| 10f64.powi(k)).collect()
        } else {
            linear_ticks(self.lo, self.hi, 6)
        }
    }
}

impl Plot {
    /// The SVG document.
    pub fn to_svg(&self) -> String {
        let (w, h) = (self.width_px as f64, self.height_px as f64);
        let (left, right, top, bottom) = (70.0, w - 190.0, 50.0, h - 55.0);
        let xs = Axis::new(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0)),
            self.log_x,
            None,
        );
        let ys = Axis::new(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1)),
            self.log_y,
            self.y_range,
        );
        let px = |x: f64| left + (right - left) * xs.frac(x).clamp(-0.02, 1.02);
        let py = |y: f64| bottom - (bottom - top) * ys.frac(y).clamp(-0.02, 1.02);
        let mut s = String::new();
        let _ = write!(
            s,
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Verdana, sans-serif"><rect width="{w}" height="{h}" fill="#fff"/><text id="title" x="{left}" y="30" font-size="17" font-weight="bold" fill="#111">{}</text>"##,
            escape_text(&self.title)
        );
        s.push_str(r##"<g id="grid" stroke="#e6e6e6" stroke-width="1">"##);
        let x_ticks = self.x_ticks.clone().unwrap_or_else(|| xs.ticks());
        for &t in &x_ticks {
            let x = px(t);
            let _ = write!(
                s,
                r#"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{bottom}"/>"#
            );
        }
        for t in ys.ticks() {
            let y = py(t);
            let _ = write!(
                s,
                r#"<line x1="{left}" y1="{y:.1}" x2="{right}" y2="{y:.1}"/>"#
            );
        }
        s.push_str("</g>");
        let _ = write!(
            s,
            r##"<g id="axes" stroke="#333" stroke-width="1.2"><line x1="{left}" y1="{bottom}" x2="{right}" y2="{bottom}"/><line x1="{left}" y1="{top}" x2="{left}" y2="{bottom}"/></g><g font-size="12" fill="#333">"##
        );
        for t in xs.ticks() {
            let _ = write!(
                s,
                r#"<text class="x-tick" x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                px(t),
                bottom + 17.0,
                format_tick(t)
            );
        }
        for t in ys.ticks() {
            let _ = write!(
                s,
                r#"<text class="y-tick" x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
                left - 6.0,
                py(t) + 4.0,
                format_tick(t)
            );
        }
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="13">{}</text><text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle" font-size="13">{}</text></g>"#,
            (left + right) / 2.0,
            h - 15.0,
            escape_text(&self.x_label),
            (top + bottom) / 2.0,
            escape_text(&self.y_label)
        );
        for (k, series) in self.series.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let pts: Vec<(f64, f64)> = series
                .points
                .iter()
                .filter(|(x, y)| {
                    x.is_finite()
                        && y.is_finite()
                        && (!self.log_x || *x > 0.0)
                        && (!self.log_y || *y > 0.0)
                })
                .map(|&(x, y)| (px(x), py(y)))
                .collect();
            let _ = write!(
                s,
                r#"<g class="series" data-label="{}">"#,
                escape_text(&series.label)
            );
            if self.style != Style::Points && pts.len() > 1 {
                let mut d = format!("M{:.1} {:.1}", pts[0].0, pts[0].1);
                for w in pts.windows(2) {
                    match self.style {
                        Style::Steps => {
                            let _ = write!(d, " H{:.1} V{:.1}", w[1].0, w[1].1);
                        }
                        _ => {
                            let _ = write!(d, " L{:.1} {:.1}", w[1].0, w[1].1);
                        }
                    }
                }
                let _ = write!(
                    s,
                    r#"<path d="{d}" fill="none" stroke="{colour}" stroke-width="2"/>"#
                );
            }
            if self.style != Style::Steps {
                for (x, y) in &pts {
                    let _ = write!(
                        s,
                        r#"<circle cx="{x:.1}" cy="{y:.1}" r="3.5" fill="{colour}"/>"#
                    );
                }
            }
            let ly = top + 10.0 + 20.0 * k as f64;
            let _ = write!(
                s,
                r##"<line x1="{:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{colour}" stroke-width="3"/><text x="{:.1}" y="{:.1}" font-size="12" fill="#222">{}</text></g>"##,
                right + 15.0,
                right + 40.0,
                right + 46.0,
                ly + 4.0,
                escape_text(&series.label)
            );
        }
        s.push_str("</svg>\n");
        s
    }
}

/// The success-rate curve of one cell (Fig. 7): for each solved run's time,
/// the share of all `runs` solved by then: from 0 at the first solved time
/// up to the solved share, held to the timeout.
pub fn success_curve(mut solved_seconds: Vec<f64>, runs: usize, timeout_s: f64) -> Vec<(f64, f64)> {
    solved_seconds.retain(|t| t.is_finite());
    solved_seconds.sort_by(f64::total_cmp);
    let mut pts = Vec::with_capacity(solved_seconds.len() + 2);
    let runs = runs.max(1) as f64;
    if let Some(first) = solved_seconds.first() {
        pts.push((first.max(1e-3), 0.0));
    }
    for (k, t) in solved_seconds.iter().enumerate() {
        pts.push((t.max(1e-3), (k + 1) as f64 / runs));
    }
    let last = pts.last().map(|p| p.1).unwrap_or(0.0);
    if pts.is_empty() {
        pts.push((1e-3, 0.0));
    }
    pts.push((timeout_s.max(pts.last().unwrap().0), last));
    pts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(
            linear_ticks(0.0, 1.0, 5),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        let t = linear_ticks(3.0, 97.0, 6);
        assert_eq!((t[0], *t.last().unwrap()), (20.0, 80.0));
        assert!(t.windows(2).all(|w| (w[1] - w[0] - 20.0).abs() < 1e-9));
    }

    #[test]
    fn the_success_curve_rises_to_the_solved_share_and_holds_to_the_timeout() {
        let c = success_curve(vec![5.0, 1.0, f64::NAN], 4, 60.0);
        assert_eq!(c, vec![(1.0, 0.0), (1.0, 0.25), (5.0, 0.5), (60.0, 0.5)]);
        assert_eq!(
            success_curve(vec![], 3, 10.0),
            vec![(1e-3, 0.0), (10.0, 0.0)]
        );
    }

    #[test]
    fn a_plot_has_one_group_per_series_and_its_labels() {
        let p = Plot {
            title: "t < 1".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_x: true,
            log_y: false,
            y_range: Some((0.0, 1.0)),
            style: Style::Steps,
            x_ticks: None,
            series: vec![
                Series {
                    label: "a".into(),
                    points: vec![(0.1, 0.2), (10.0, 0.9)],
                },
                Series {
                    label: "b".into(),
                    points: vec![(1.0, 0.5)],
                },
            ],
            width_px: 640,
            height_px: 400,
        };
        let svg = p.to_svg();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let groups: Vec<_> = doc
            .descendants()
            .filter(|n| n.attribute("class") == Some("series"))
            .collect();
        assert_eq!(groups.len(), 2);
        assert_eq!(groups[0].attribute("data-label"), Some("a"));
        assert!(svg.contains("t &lt; 1"));
        let xt: Vec<_> = doc
            .descendants()
            .filter(|n| n.attribute("class") == Some("x-tick"))
            .map(|n| n.text().unwrap().to_string())
            .collect();
        assert_eq!(xt, vec!["0.1", "1", "10"]);
    }
}
