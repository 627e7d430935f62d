//! filament — planning the robotic spatial extrusion of frame structures.
//!
//! The library holds everything that is true of one process: the frame
//! model and its reader ([`problem`]), the self-weight stiffness check
//! STIFF(G, P) ([`stiffness`]) and the search core with its heuristics
//! ([`search`]). Executors drive the search; the search itself does no IO.
//! The algorithms follow Garrett et al., RSS 2020 (see the paper in
//! `../shared/paper`).

pub mod geometry;
pub mod motion;
pub mod plan;
pub mod problem;
pub mod protocol;
pub mod render;
pub mod robot;
pub mod search;
pub mod sequence_file;
pub mod stiffness;
pub mod trajectory;
pub mod view;

pub use problem::{Problem, ProblemError};

/// The enums a user names on the command line and that files record
/// (algorithm, heuristic, transit mode, direction, motion kind): `name()`
/// is the canonical name, `parse()` accepts it (and aliases, any case),
/// `VARIANTS` lists the canonical names.
pub trait Named: Copy + Into<&'static str> + strum::VariantNames {
    fn name(self) -> &'static str {
        self.into()
    }
}

impl<T: Copy + Into<&'static str> + strum::VariantNames> Named for T {}

#[cfg(test)]
mod tests {
    use super::Named;
    use crate::search::{Algorithm, HeuristicKind, TransitMode};

    #[test]
    fn canonical_names_round_trip_and_aliases_parse() {
        for (h, name) in [
            (HeuristicKind::Random, "random"),
            (HeuristicKind::EuclideanDist, "euclidean"),
            (HeuristicKind::GraphDist, "graph"),
            (HeuristicKind::StiffPlan, "stiffplan"),
        ] {
            assert_eq!(h.name(), name);
            assert_eq!(name.parse::<HeuristicKind>().unwrap(), h);
        }
        assert_eq!(
            "EuclideanDist".parse::<HeuristicKind>().unwrap(),
            HeuristicKind::EuclideanDist
        );
        assert_eq!(Algorithm::ForwardCheck.name(), "forwardcheck");
        assert_eq!(
            "forward-check".parse::<Algorithm>().unwrap(),
            Algorithm::ForwardCheck
        );
        assert_eq!(TransitMode::Eager.name(), "eager");
        assert!("sideways".parse::<Algorithm>().is_err());
    }
}
