//! STRUCTURE PICTURE: a frame structure as SVG, bars coloured by print
//! order, by layer, or by the deflection of the printed set under its own
//! weight; ground nodes marked; a legend and a title.

use std::fmt::Write;

use super::camera::{Camera, View};
use super::colormap::{hex, viridis};
use crate::problem::Problem;

/// How bars are coloured.
#[derive(Clone, Debug)]
pub enum Colouring {
    /// `order` lists elements in print order; the first `printed` are drawn
    /// in colour by their print index, the rest as light grey ghosts.
    PrintOrder { order: Vec<usize>, printed: usize },
    /// No order known: by the file's `layer_id` where every element has
    /// one and there are several, else in one colour.
    Plain,
    /// The printed elements coloured by the mean translation of their two
    /// nodes (the rest ghosted).
    Deformation(Deformation),
    /// Named groups of elements in fixed colours (later groups drawn over
    /// earlier ones), the rest ghosted: what blocked a failed search.
    Groups(Vec<Group>),
}

/// Elements drawn in one colour, named in the legend.
#[derive(Clone, Debug)]
pub struct Group {
    pub label: String,
    pub colour: [u8; 3],
    pub elements: Vec<usize>,
}

/// The displacement of a printed set under self-weight.
#[derive(Clone, Debug)]
pub struct Deformation {
    pub printed: Vec<usize>,
    /// Per node (u_x, u_y, u_z), metres; zero for nodes not printed.
    pub node_translation_m: Vec<[f64; 3]>,
    /// The node that moves most and by how much (metres).
    pub worst_node: usize,
    pub worst_m: f64,
    pub tolerance_m: f64,
    /// Drawn shape = position + exaggeration × translation (0: undeformed).
    pub exaggeration: f64,
}

/// One picture of a structure.
#[derive(Clone, Debug)]
pub struct Drawing {
    pub view: View,
    pub width_px: u32,
    pub height_px: u32,
    pub title: String,
    pub subtitle: String,
    pub colouring: Colouring,
    /// Stroke width of a bar, pixels.
    pub bar_width_px: f64,
}

const TITLE_PX: f64 = 22.0;
const SUBTITLE_PX: f64 = 15.0;
const MARGIN_PX: f64 = 24.0;
const LEGEND_PX: f64 = 150.0;
const GHOST: &str = "#d4d4d4";
const PLAIN: &str = "#3a3a3a";

pub(crate) fn escape_text(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

struct Bar {
    element: usize,
    a: [f64; 2],
    b: [f64; 2],
    depth: f64,
    colour: String,
    /// Print index for coloured bars; `None` for ghosts.
    print_index: Option<usize>,
}

impl Drawing {
    /// The SVG document. `None` if the problem has no nodes or the picture
    /// is too small to hold the structure.
    pub fn to_svg(&self, problem: &Problem) -> Option<String> {
        let (w, h) = (self.width_px as f64, self.height_px as f64);
        let top = MARGIN_PX + TITLE_PX + SUBTITLE_PX + 16.0;
        let area = [
            MARGIN_PX,
            top,
            w - 2.0 * MARGIN_PX - LEGEND_PX,
            h - top - MARGIN_PX,
        ];
        let positions = self.drawn_positions(problem);
        let camera = Camera::fit(self.view, &positions, area)?;
        let m = problem.elements.len();
        // Colour and print index per element; ghosts have no index.
        let mut style: Vec<(String, Option<usize>)> = vec![(GHOST.to_string(), None); m];
        let mut legend: Option<(String, String, String, Option<f64>)> = None;
        match &self.colouring {
            Colouring::PrintOrder { order, printed } => {
                let n = order.len().max(1);
                for (i, &e) in order.iter().enumerate().take(*printed) {
                    style[e] = (hex(viridis(i as f64 / (n - 1).max(1) as f64)), Some(i));
                }
                legend = Some((
                    "print order".into(),
                    "bar 1".into(),
                    format!("bar {n}"),
                    None,
                ));
            }
            Colouring::Plain => {
                let layers: Option<Vec<i64>> =
                    problem.elements.iter().map(|e| e.layer_id).collect();
                // One layer (or none) says nothing: one colour then.
                match layers.filter(|l| l.iter().min() < l.iter().max()) {
                    Some(l) => {
                        let (lo, hi) = (*l.iter().min().unwrap(), *l.iter().max().unwrap());
                        for (e, layer) in l.iter().enumerate() {
                            let t = (layer - lo) as f64 / (hi - lo).max(1) as f64;
                            style[e] = (hex(viridis(t)), None);
                        }
                        legend = Some(("layer".into(), lo.to_string(), hi.to_string(), None));
                    }
                    _ => style.iter_mut().for_each(|s| s.0 = PLAIN.into()),
                }
            }
            Colouring::Groups(_) => {}
            Colouring::Deformation(d) => {
                let max = d.worst_m.max(1e-15);
                for (i, &e) in d.printed.iter().enumerate() {
                    let [a, b] = problem.elements[e].nodes;
                    let u = (norm(d.node_translation_m[a]) + norm(d.node_translation_m[b])) / 2.0;
                    style[e] = (hex(viridis(u / max)), Some(i));
                }
                // The tolerance is ticked where it lies on the scale; a stiff
                // set stays below it, and the worst node's label gives both.
                legend = Some((
                    "deflection".into(),
                    "0 mm".into(),
                    format_mm(d.worst_m),
                    (d.tolerance_m <= d.worst_m).then_some(d.tolerance_m / max),
                ));
            }
        }
        let mut key: Vec<(String, [u8; 3], usize)> = Vec::new();
        if let Colouring::Groups(groups) = &self.colouring {
            for group in groups {
                for &e in &group.elements {
                    style[e] = (hex(group.colour), None);
                }
                key.push((group.label.clone(), group.colour, group.elements.len()));
            }
        }
        let mut bars: Vec<Bar> = problem
            .elements
            .iter()
            .enumerate()
            .map(|(e, el)| {
                let (a, da) = camera.project(positions[el.nodes[0]]);
                let (b, db) = camera.project(positions[el.nodes[1]]);
                Bar {
                    element: e,
                    a,
                    b,
                    depth: (da + db) / 2.0,
                    colour: style[e].0.clone(),
                    print_index: style[e].1,
                }
            })
            .collect();
        let coloured = |b: &Bar| b.print_index.is_some() || b.colour != GHOST;
        // Ghosts behind everything, then far to near (painter's order).
        bars.sort_by(|x, y| {
            coloured(x)
                .cmp(&coloured(y))
                .then(y.depth.total_cmp(&x.depth))
        });

        let mut s = String::new();
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Verdana, sans-serif">"#
        );
        let _ = write!(s, r##"<rect width="{w}" height="{h}" fill="#ffffff"/>"##);
        let _ = write!(
            s,
            r##"<text id="title" x="{MARGIN_PX}" y="{:.1}" font-size="{TITLE_PX}" font-weight="bold" fill="#111">{}</text>"##,
            MARGIN_PX + TITLE_PX,
            escape_text(&self.title)
        );
        let _ = write!(
            s,
            r##"<text id="subtitle" x="{MARGIN_PX}" y="{:.1}" font-size="{SUBTITLE_PX}" fill="#444">{}</text>"##,
            MARGIN_PX + TITLE_PX + SUBTITLE_PX + 8.0,
            escape_text(&self.subtitle)
        );
        let _ = write!(s, r#"<g id="bars" stroke-linecap="round">"#);
        for b in &bars {
            let ghost = !coloured(b);
            let _ = write!(
                s,
                r#"<line class="{}" data-element="{}"{} x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{}" stroke-width="{:.2}"/>"#,
                if ghost { "bar unprinted" } else { "bar" },
                b.element,
                b.print_index
                    .map(|i| format!(r#" data-print-index="{i}""#))
                    .unwrap_or_default(),
                b.a[0],
                b.a[1],
                b.b[0],
                b.b[1],
                b.colour,
                if ghost {
                    self.bar_width_px * 0.6
                } else {
                    self.bar_width_px
                }
            );
        }
        s.push_str("</g>");
        // Ground nodes: a small dark triangle under each support.
        let _ = write!(s, r##"<g id="ground" fill="#222">"##);
        let t = (self.bar_width_px * 3.5).max(6.0);
        for (n, node) in problem.nodes.iter().enumerate() {
            if node.is_grounded {
                let ([x, y], _) = camera.project(positions[n]);
                let _ = write!(
                    s,
                    r#"<path class="ground-node" data-node="{n}" d="M{x:.2} {y:.2} l{:.2} {:.2} h{:.2} z"/>"#,
                    -t / 2.0,
                    t,
                    t
                );
            }
        }
        s.push_str("</g>");
        if let Colouring::Deformation(d) = &self.colouring {
            let ([x, y], _) = camera.project(positions[d.worst_node]);
            // The label goes on the side of the node with more room.
            let right_half = x > area[0] + area[2] / 2.0;
            let (tx, anchor) = if right_half {
                (x - t * 2.6, "end")
            } else {
                (x + t * 2.6, "start")
            };
            let _ = write!(
                s,
                r##"<g id="worst-node" data-node="{}" data-translation-m="{:e}"><circle cx="{x:.2}" cy="{y:.2}" r="{:.1}" fill="none" stroke="#d62728" stroke-width="2.5"/><text x="{:.1}" y="{:.1}" text-anchor="{anchor}" font-size="14" font-weight="bold" fill="#d62728" stroke="#ffffff" stroke-width="3" paint-order="stroke">node {}: {} (tolerance {})</text></g>"##,
                d.worst_node,
                d.worst_m,
                t * 2.2,
                tx,
                y - t * 1.2,
                d.worst_node,
                format_mm(d.worst_m),
                format_mm(d.tolerance_m)
            );
        }
        for (k, (label, colour, n)) in key.iter().enumerate() {
            let (x, y) = (w - MARGIN_PX - LEGEND_PX - 60.0, top + 18.0 * k as f64);
            let _ = write!(
                s,
                r##"<g class="key"><rect x="{x:.1}" y="{:.1}" width="14" height="6" fill="{}"/><text x="{:.1}" y="{:.1}" font-size="12" fill="#333">{} ({n})</text></g>"##,
                y + 4.0,
                hex(*colour),
                x + 20.0,
                y + 11.0,
                escape_text(label)
            );
        }
        if let Some((label, lo, hi, tick)) = legend {
            write_legend(
                &mut s,
                w - MARGIN_PX - LEGEND_PX + 30.0,
                top,
                (h - top - MARGIN_PX).min(360.0),
                &label,
                &lo,
                &hi,
                tick,
            );
        }
        s.push_str("</svg>\n");
        Some(s)
    }

    /// Node positions as drawn: deformed by the exaggerated translation.
    fn drawn_positions(&self, problem: &Problem) -> Vec<[f64; 3]> {
        problem
            .nodes
            .iter()
            .enumerate()
            .map(|(n, node)| match &self.colouring {
                Colouring::Deformation(d) if d.exaggeration > 0.0 => {
                    let u = d.node_translation_m[n];
                    std::array::from_fn(|k| node.position_m[k] + d.exaggeration * u[k])
                }
                _ => node.position_m,
            })
            .collect()
    }
}

/// A length given in metres, in millimetres to three significant digits.
pub fn format_mm(m: f64) -> String {
    let mm = m * 1e3;
    if mm == 0.0 || !mm.is_finite() {
        return format!("{mm} mm");
    }
    let digits = (2 - mm.abs().log10().floor() as i32).clamp(0, 9) as usize;
    format!("{mm:.digits$} mm")
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A vertical colour bar: `lo` at the bottom, `hi` at the top, and a tick
/// at the fraction `tick` (the tolerance) when it lies on the bar.
#[allow(clippy::too_many_arguments)]
fn write_legend(
    s: &mut String,
    x: f64,
    y: f64,
    height: f64,
    label: &str,
    lo: &str,
    hi: &str,
    tick: Option<f64>,
) {
    let bar_h = (height - 40.0).max(40.0);
    let _ = write!(
        s,
        r#"<g id="legend"><defs><linearGradient id="colour-map" x1="0" y1="1" x2="0" y2="0">"#
    );
    for k in 0..=8 {
        let t = k as f64 / 8.0;
        let _ = write!(
            s,
            r#"<stop offset="{t:.3}" stop-color="{}"/>"#,
            hex(viridis(t))
        );
    }
    s.push_str("</linearGradient></defs>");
    let _ = write!(
        s,
        r##"<text x="{x:.1}" y="{:.1}" font-size="13" fill="#333">{}</text><rect x="{x:.1}" y="{:.1}" width="18" height="{bar_h:.1}" fill="url(#colour-map)" stroke="#888" stroke-width="0.5"/>"##,
        y + 12.0,
        escape_text(label),
        y + 22.0
    );
    let _ = write!(
        s,
        r##"<text x="{:.1}" y="{:.1}" font-size="12" fill="#333">{}</text><text x="{:.1}" y="{:.1}" font-size="12" fill="#333">{}</text>"##,
        x + 24.0,
        y + 22.0 + 10.0,
        escape_text(hi),
        x + 24.0,
        y + 22.0 + bar_h,
        escape_text(lo)
    );
    if let Some(t) = tick {
        let ty = y + 22.0 + bar_h * (1.0 - t);
        let _ = write!(
            s,
            r##"<line x1="{:.1}" y1="{ty:.1}" x2="{:.1}" y2="{ty:.1}" stroke="#d62728" stroke-width="2"/><text x="{:.1}" y="{:.1}" font-size="11" fill="#d62728">tolerance</text>"##,
            x - 4.0,
            x + 22.0,
            x + 24.0,
            ty + 4.0
        );
    }
    s.push_str("</g>");
}
