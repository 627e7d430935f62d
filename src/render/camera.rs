//! ORTHOGRAPHIC CAMERA: the four standard views of a structure and a fit of
//! its bounding box into a picture. World frame: z up, metres.

use nalgebra::Vector3;

/// Where the structure is seen from.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, strum::EnumString, strum::IntoStaticStr, strum::VariantNames,
)]
#[strum(serialize_all = "lowercase")]
pub enum View {
    /// From (+x, −y, +z), at the isometric elevation (35.26°).
    Iso,
    /// From −y, looking along +y.
    Front,
    /// From +x, looking along −x.
    Side,
    /// From above, looking down −z (+y up in the picture).
    Top,
}

impl View {
    /// The unit direction the camera looks along (into the scene).
    pub fn forward(self) -> Vector3<f64> {
        match self {
            View::Iso => Vector3::new(-1.0, 1.0, -1.0).normalize(),
            View::Front => Vector3::y(),
            View::Side => -Vector3::x(),
            View::Top => -Vector3::z(),
        }
    }
}

/// An orthographic projection onto a picture: picture x right, y down, in
/// pixels; `depth` grows away from the camera (metres).
#[derive(Clone, Debug)]
pub struct Camera {
    right: Vector3<f64>,
    up: Vector3<f64>,
    forward: Vector3<f64>,
    /// Pixels per metre.
    scale: f64,
    /// Picture position of the world origin.
    offset: [f64; 2],
}

impl Camera {
    /// The camera of `view` that fits every point of `points_m` into the
    /// rectangle `area_px` = [x, y, width, height]. `None` when there are
    /// no points or the rectangle is empty.
    pub fn fit(view: View, points_m: &[[f64; 3]], area_px: [f64; 4]) -> Option<Camera> {
        let [ax, ay, aw, ah] = area_px;
        if points_m.is_empty() || aw <= 0.0 || ah <= 0.0 {
            return None;
        }
        let forward = view.forward();
        let world_up = if forward.z.abs() > 0.99 {
            Vector3::y()
        } else {
            Vector3::z()
        };
        let right = forward.cross(&world_up).normalize();
        let up = right.cross(&forward);
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in points_m {
            let p = Vector3::from(*p);
            let s = [p.dot(&right), p.dot(&up)];
            for k in 0..2 {
                lo[k] = lo[k].min(s[k]);
                hi[k] = hi[k].max(s[k]);
            }
        }
        let span = [(hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9)];
        let scale = (aw / span[0]).min(ah / span[1]);
        // Centre the box in the area; picture y points down.
        let cx = ax + aw / 2.0 - scale * (lo[0] + hi[0]) / 2.0;
        let cy = ay + ah / 2.0 + scale * (lo[1] + hi[1]) / 2.0;
        Some(Camera {
            right,
            up,
            forward,
            scale,
            offset: [cx, cy],
        })
    }

    /// Picture position (pixels) and depth (metres) of a world point.
    pub fn project(&self, p_m: [f64; 3]) -> ([f64; 2], f64) {
        let p = Vector3::from(p_m);
        (
            [
                self.offset[0] + self.scale * p.dot(&self.right),
                self.offset[1] - self.scale * p.dot(&self.up),
            ],
            p.dot(&self.forward),
        )
    }

    /// Pixels per metre.
    pub fn pixels_per_m(&self) -> f64 {
        self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_view_maps_x_right_and_z_up_and_fits_the_box() {
        let pts = [[0.0, 0.0, 0.0], [2.0, 5.0, 1.0]];
        let c = Camera::fit(View::Front, &pts, [10.0, 20.0, 200.0, 200.0]).unwrap();
        let (a, da) = c.project(pts[0]);
        let (b, db) = c.project(pts[1]);
        assert!((c.pixels_per_m() - 100.0).abs() < 1e-9);
        assert!((a[0] - 10.0).abs() < 1e-9 && (b[0] - 210.0).abs() < 1e-9);
        assert!(b[1] < a[1], "higher z is higher in the picture");
        assert!((a[1] - b[1] - 100.0).abs() < 1e-9);
        assert!(db > da, "+y is away from a front camera");
    }

    #[test]
    fn top_view_has_y_up_and_degenerate_input_gives_none() {
        let c = Camera::fit(
            View::Top,
            &[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [0.0, 0.0, 10.0, 10.0],
        )
        .unwrap();
        assert!(c.project([0.0, 1.0, 0.0]).0[1] < c.project([0.0, 0.0, 0.0]).0[1]);
        assert!(c.project([0.0, 0.0, 1.0]).1 < c.project([0.0, 0.0, 0.0]).1);
        assert!(Camera::fit(View::Iso, &[], [0.0, 0.0, 10.0, 10.0]).is_none());
        assert!(Camera::fit(View::Iso, &[[0.0; 3]], [0.0, 0.0, 0.0, 10.0]).is_none());
    }
}
