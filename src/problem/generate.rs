//! Parametric structures, so the project has its own default and test
//! problems without shipping catalogue files. All in millimetres, PLA rod,
//! placed 600 mm in front of the robot base like the catalogue.

use super::{Element, Material, Problem};

/// Where generated structures sit relative to the robot base (mm).
pub const DEFAULT_BASE_ORIGIN_MM: [f64; 3] = [600.0, 0.0, 25.0];

const ALL_FIXED: [bool; 6] = [true; 6];
const FREE: [bool; 6] = [false; 6];

/// The embedded default problem: a 6-level lattice tower (72 elements).
pub fn default_problem() -> Problem {
    lattice_tower(6, 60.0, 40.0)
}

/// A square lattice tower: 4 columns, a ring of 4 bars at every level and
/// one diagonal per face per storey (alternating), fixed at the 4 base nodes.
/// `levels` storeys of `storey_mm` height; base `width_mm` square.
pub fn lattice_tower(levels: usize, width_mm: f64, storey_mm: f64) -> Problem {
    let levels = levels.max(1);
    let h = width_mm / 2.0;
    let corners = [[-h, -h], [h, -h], [h, h], [-h, h]];
    let mut points = Vec::new();
    for l in 0..=levels {
        for c in corners {
            let ground = l == 0;
            points.push((
                [c[0], c[1], l as f64 * storey_mm],
                ground,
                if ground { ALL_FIXED } else { FREE },
            ));
        }
    }
    let id = |l: usize, c: usize| l * 4 + c % 4;
    let mut elements = Vec::new();
    for l in 1..=levels {
        let layer = Some(l as i64 - 1);
        for c in 0..4 {
            elements.push(Element {
                nodes: [id(l - 1, c), id(l, c)],
                layer_id: layer,
            });
        }
        for c in 0..4 {
            let (a, b) = if l % 2 == 0 {
                (id(l - 1, c), id(l, c + 1))
            } else {
                (id(l - 1, c + 1), id(l, c))
            };
            elements.push(Element {
                nodes: [a, b],
                layer_id: layer,
            });
        }
        for c in 0..4 {
            elements.push(Element {
                nodes: [id(l, c), id(l, c + 1)],
                layer_id: layer,
            });
        }
    }
    Problem::from_parts(
        format!("tower_{levels}x{width_mm}x{storey_mm}"),
        points,
        elements,
        Material::pla_rod(),
        DEFAULT_BASE_ORIGIN_MM,
    )
}

/// A triangulated dome (spherical cap): `rings` rings of `segments` nodes
/// above a grounded base ring, closed by an apex node. Meridians, ring bars
/// and one diagonal per quad. `radius_mm` is the sphere radius; the cap
/// spans polar angles from 80° (base) to the apex.
pub fn dome(rings: usize, segments: usize, radius_mm: f64) -> Problem {
    let rings = rings.max(1);
    let segments = segments.max(3);
    let base_polar = 80f64.to_radians();
    let polar = |j: usize| base_polar * (1.0 - j as f64 / (rings + 1) as f64);
    let mut points = Vec::new();
    for j in 0..=rings {
        let t = polar(j);
        for s in 0..segments {
            let phi = std::f64::consts::TAU * (s as f64 + 0.5 * (j % 2) as f64) / segments as f64;
            let ground = j == 0;
            points.push((
                [
                    radius_mm * t.sin() * phi.cos(),
                    radius_mm * t.sin() * phi.sin(),
                    radius_mm * (t.cos() - base_polar.cos()),
                ],
                ground,
                if ground { ALL_FIXED } else { FREE },
            ));
        }
    }
    let apex = points.len();
    points.push((
        [0.0, 0.0, radius_mm * (1.0 - base_polar.cos())],
        false,
        FREE,
    ));
    let id = |j: usize, s: usize| j * segments + s % segments;
    let mut elements = Vec::new();
    for j in 1..=rings {
        let layer = Some(j as i64 - 1);
        for s in 0..segments {
            elements.push(Element {
                nodes: [id(j - 1, s), id(j, s)],
                layer_id: layer,
            });
            // The odd rings are rotated by half a segment: the second bar of the triangle.
            let other = if j % 2 == 1 {
                id(j - 1, s + 1)
            } else {
                id(j - 1, s + segments - 1)
            };
            elements.push(Element {
                nodes: [other, id(j, s)],
                layer_id: layer,
            });
        }
        for s in 0..segments {
            elements.push(Element {
                nodes: [id(j, s), id(j, s + 1)],
                layer_id: layer,
            });
        }
    }
    for s in 0..segments {
        elements.push(Element {
            nodes: [id(rings, s), apex],
            layer_id: Some(rings as i64),
        });
    }
    Problem::from_parts(
        format!("dome_{rings}x{segments}x{radius_mm}"),
        points,
        elements,
        Material::pla_rod(),
        DEFAULT_BASE_ORIGIN_MM,
    )
}

/// A straight horizontal cantilever of `segments` elements, `length_mm`
/// long, fixed at x = 0 (a closed-form test case: tip deflection w·L⁴/(8EI)).
pub fn cantilever(segments: usize, length_mm: f64) -> Problem {
    let segments = segments.max(1);
    let points = (0..=segments)
        .map(|i| {
            let ground = i == 0;
            (
                [length_mm * i as f64 / segments as f64, 0.0, 0.0],
                ground,
                if ground { ALL_FIXED } else { FREE },
            )
        })
        .collect();
    let elements = (0..segments)
        .map(|i| Element {
            nodes: [i, i + 1],
            layer_id: None,
        })
        .collect();
    Problem::from_parts(
        format!("cantilever_{segments}x{length_mm}"),
        points,
        elements,
        Material::pla_rod(),
        [0.0; 3],
    )
}
