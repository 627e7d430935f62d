//! Pictures of structures and plans (SVG; the binary rasterises to PNG) and
//! benchmark plots. Nothing here plans: it draws what the problem, a
//! sequence or a plan says.

pub mod camera;
pub mod colormap;
pub mod plot;
pub mod structure;

pub use camera::{Camera, View};
pub use structure::{Colouring, Deformation, Drawing, Group};
