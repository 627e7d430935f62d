//! The shared catalogue (../shared/problems/extrusion): every file reads and
//! its complete structure gets a STIFF verdict; the duck stress test is
//! `#[ignore]`d (run: cargo test --release --test catalogue -- --ignored).

use std::path::{Path, PathBuf};

use filament::problem::read_problem_file;
use filament::search::{plan_stiffness, Direction, HeuristicKind, SequenceRequest};
use filament::sequence_file::{check_sequence, SequenceEntry};
use filament::stiffness::checker_for;

fn catalogue() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/problems/extrusion");
    d.exists().then_some(d)
}

#[test]
fn every_catalogue_structure_gets_a_stiffness_verdict() {
    let Some(dir) = catalogue() else {
        eprintln!("skipping: ../shared not present");
        return;
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 42);
    let mut not_stiff = Vec::new();
    for f in &files {
        let p = read_problem_file(f).unwrap_or_else(|e| panic!("{e}"));
        let all: Vec<usize> = (0..p.elements.len()).collect();
        let r = checker_for(&p, 1.5e-3).check(&all);
        let t = r
            .max_translation_m
            .unwrap_or_else(|| panic!("{}: {}", f.display(), r.reason()));
        assert!(t.is_finite() && t > 0.0);
        if !r.stiff {
            not_stiff.push((f.file_stem().unwrap().to_string_lossy().to_string(), t));
        }
    }
    // klein_bottle_trail deflects 3.5 mm when complete (DESIGN.md's reference figure).
    assert_eq!(not_stiff.len(), 1, "{not_stiff:?}");
    assert_eq!(not_stiff[0].0, "klein_bottle_trail");
    assert!(
        (not_stiff[0].1 - 3.5e-3).abs() < 0.05e-3,
        "{}",
        not_stiff[0].1
    );
}

#[test]
#[ignore = "stress: the 909-element duck, run with --release"]
fn duck_sequences_in_both_directions_pass_check_sequence() {
    let Some(dir) = catalogue() else { return };
    let p = read_problem_file(&dir.join("duck.json")).unwrap();
    for d in [Direction::Progression, Direction::Regression] {
        let req = SequenceRequest {
            direction: d,
            heuristic: HeuristicKind::EuclideanDist,
            seed: 0,
            timeout: Some(std::time::Duration::from_secs(300)),
            tolerance_m: 1.5e-3,
            max_evaluations: None,
        };
        let r = plan_stiffness(&p, &req).unwrap();
        assert!(r.complete, "{d:?}");
        let seq: Vec<SequenceEntry> = r.sequence.iter().map(|&x| x.into()).collect();
        assert!(check_sequence(&p, &mut checker_for(&p, 1.5e-3), &seq).is_empty());
    }
}
