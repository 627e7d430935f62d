//! `filament render`, `filament view` and the viewer in a real browser
//! (headless Chromium: `.ci/run` installs Debian's `chromium`). A plan of a
//! generated 36-bar tower is made once; the duck's viewer is an `#[ignore]`d
//! stress test (`cargo test --release --workspace --test render -- --ignored`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use filament::render::colormap::luminance;
use serde_json::Value;

mod common;
use common::{filament, stderr};

/// The planned 36-bar tower, made once for all tests here.
fn tower_plan() -> &'static (PathBuf, PathBuf) {
    static PLAN: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    PLAN.get_or_init(|| common::planned_tower("render-tower"))
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn hex_rgb(s: &str) -> [u8; 3] {
    let v = u32::from_str_radix(s.trim_start_matches('#'), 16).unwrap();
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

/// The `<line class="bar…">` elements: (element, print index, colour, ghost).
fn bars(svg: &str) -> Vec<(usize, Option<usize>, [u8; 3], bool)> {
    let doc = roxmltree::Document::parse(svg).expect("the SVG parses as XML");
    doc.descendants()
        .filter(|n| {
            n.has_tag_name("line") && n.attribute("class").is_some_and(|c| c.starts_with("bar"))
        })
        .map(|n| {
            (
                n.attribute("data-element").unwrap().parse().unwrap(),
                n.attribute("data-print-index").map(|i| i.parse().unwrap()),
                hex_rgb(n.attribute("stroke").unwrap()),
                n.attribute("class") == Some("bar unprinted"),
            )
        })
        .collect()
}

#[test]
fn a_plan_renders_one_bar_per_element_coloured_in_print_order() {
    let (problem, plan) = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let svg_path = dir.path().join("t.svg");
    let o = filament(&[
        "render",
        plan.to_str().unwrap(),
        "-o",
        svg_path.to_str().unwrap(),
        "--view",
        "front",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    let found = bars(&svg);
    let p = read_json(problem);
    let m = p["element_list"].as_array().unwrap().len();
    assert_eq!(found.len(), m, "one bar per element");
    let mut elements: Vec<usize> = found.iter().map(|b| b.0).collect();
    elements.sort_unstable();
    assert_eq!(elements, (0..m).collect::<Vec<_>>());
    // Print index i is the plan's i-th element, and lightness rises with it.
    let seq: Vec<usize> = read_json(plan)["sequence"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["element"].as_u64().unwrap() as usize)
        .collect();
    let mut by_index: Vec<(usize, f64)> = found
        .iter()
        .map(|b| {
            let i = b.1.expect("every bar of a complete plan is printed");
            assert_eq!(seq[i], b.0, "print index {i}");
            (i, luminance(b.2))
        })
        .collect();
    by_index.sort_by_key(|b| b.0);
    assert!(
        by_index.windows(2).all(|w| w[1].1 >= w[0].1 - 1e-9),
        "colours follow print order"
    );
    assert!(
        by_index.last().unwrap().1 > by_index[0].1 + 0.5,
        "first and last bars differ clearly"
    );
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let grounded = p["node_list"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|n| {
            n["is_grounded"].as_u64() == Some(1) || n["is_grounded"].as_bool() == Some(true)
        })
        .count();
    let marks = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("ground-node"))
        .count();
    assert!(grounded > 0);
    assert_eq!(marks, grounded, "every ground node is marked");
    let title = doc
        .descendants()
        .find(|n| n.attribute("id") == Some("title"))
        .unwrap()
        .text()
        .unwrap()
        .to_string();
    assert!(
        title.contains("36 bars") && title.contains("regression"),
        "{title}"
    );
}

#[test]
fn a_step_draws_the_first_k_bars_and_ghosts_the_rest() {
    let (_, plan) = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let svg_path = dir.path().join("t.svg");
    let o = filament(&[
        "render",
        plan.to_str().unwrap(),
        "--step",
        "10",
        "-o",
        svg_path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let found = bars(&std::fs::read_to_string(&svg_path).unwrap());
    let printed: Vec<_> = found.iter().filter(|b| !b.3).collect();
    assert_eq!(printed.len(), 10);
    assert!(printed.iter().all(|b| b.1.unwrap() < 10));
    assert_eq!(found.len() - printed.len(), 26);
    let o = filament(&[
        "render",
        plan.to_str().unwrap(),
        "--step",
        "37",
        "-o",
        svg_path.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--step 37: the order has only 36 bars"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_deformation_view_marks_the_node_filament_stiffness_reports() {
    let (problem, plan) = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let seq: Vec<String> = read_json(plan)["sequence"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["element"].to_string())
        .collect();
    for k in [12usize, 36] {
        let svg_path = dir.path().join(format!("d{k}.svg"));
        let o = filament(&[
            "render",
            plan.to_str().unwrap(),
            "--deformation",
            "--step",
            &k.to_string(),
            "--exaggerate",
            "50",
            "-o",
            svg_path.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let svg = std::fs::read_to_string(&svg_path).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let mark = doc
            .descendants()
            .find(|n| n.attribute("id") == Some("worst-node"))
            .expect("the worst node is marked");
        let o = filament(&[
            "stiffness",
            problem.to_str().unwrap(),
            "--elements",
            &seq[..k].join(","),
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let s: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(
            mark.attribute("data-node").unwrap(),
            s["max_translation_node"].to_string(),
            "step {k}"
        );
        let u: f64 = mark
            .attribute("data-translation-m")
            .unwrap()
            .parse()
            .unwrap();
        assert!((u - s["max_translation_m"].as_f64().unwrap()).abs() <= 1e-12 + 1e-9 * u);
        assert!(mark
            .descendants()
            .any(|n| n.text().is_some_and(|t| t.contains("tolerance"))));
        assert_eq!(bars(&svg).iter().filter(|b| !b.3).count(), k);
    }
}

fn png_pixels(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    // resvg writes RGBA, Chromium's screenshots RGB.
    let rgba = match info.color_type {
        png::ColorType::Rgba => buf,
        png::ColorType::Rgb => buf
            .chunks(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect(),
        other => panic!("{}: unexpected PNG colour type {other:?}", path.display()),
    };
    (info.width, info.height, rgba)
}

#[test]
fn a_png_has_the_asked_size_and_is_not_blank() {
    let (_, plan) = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let png_path = dir.path().join("t.png");
    let o = filament(&[
        "render",
        plan.to_str().unwrap(),
        "-o",
        png_path.to_str().unwrap(),
        "--width",
        "640",
        "--height",
        "480",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (w, h, px) = png_pixels(&png_path);
    assert_eq!((w, h), (640, 480));
    let pixels: Vec<&[u8]> = px.chunks(4).collect();
    let inked = pixels
        .iter()
        .filter(|p| p[0] < 200 || p[1] < 200 || p[2] < 200)
        .count();
    assert!(
        inked > 2000,
        "only {inked} of {} pixels drawn",
        pixels.len()
    );
    // The colour map shows: dark purple (first bars) and yellow (last).
    assert!(
        pixels.iter().any(|p| p[2] > 60 && p[0] < 90 && p[1] < 60),
        "no early (purple) bar"
    );
    assert!(
        pixels
            .iter()
            .any(|p| p[0] > 180 && p[1] > 180 && p[2] < 120),
        "no late (yellow) bar"
    );
    // Text is set (the title): dark pixels in the top band.
    let title_ink = (0..40u32)
        .flat_map(|y| (0..320u32).map(move |x| (x, y)))
        .filter(|&(x, y)| pixels[(y * w + x) as usize][0] < 80)
        .count();
    assert!(
        title_ink > 100,
        "the title is not drawn ({title_ink} dark pixels)"
    );
}

#[test]
fn render_refuses_bad_input_with_the_file_and_the_reason() {
    let (problem, plan) = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.gif");
    let o = filament(&[
        "render",
        plan.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("must end in .svg or .png"),
        "{}",
        stderr(&o)
    );
    let o = filament(&[
        "render",
        problem.to_str().unwrap(),
        "--step",
        "3",
        "-o",
        dir.path().join("a.svg").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--step needs a print order"),
        "{}",
        stderr(&o)
    );
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"format": "filament-sequence/1", "sequence": []}"#).unwrap();
    let o = filament(&["render", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("bad.json") && stderr(&o).contains("--problem"),
        "{}",
        stderr(&o)
    );
    let o = filament(&["render", plan.to_str().unwrap(), "--view", "diagonal"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not a view"), "{}", stderr(&o));
    // A problem alone renders (no order: bars in one colour or by layer).
    let svg = dir.path().join("p.svg");
    let o = filament(&[
        "render",
        problem.to_str().unwrap(),
        "-o",
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(bars(&std::fs::read_to_string(&svg).unwrap()).len(), 36);
}

#[test]
fn a_sequence_file_renders_with_its_problem() {
    let (problem, _) = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("t.seq.json");
    let o = filament(&[
        "sequence",
        problem.to_str().unwrap(),
        "--algorithm",
        "progression",
        "--heuristic",
        "euclidean",
        "-o",
        seq.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = dir.path().join("s.svg");
    let o = filament(&[
        "render",
        seq.to_str().unwrap(),
        "--problem",
        problem.to_str().unwrap(),
        "-o",
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let found = bars(&std::fs::read_to_string(&svg).unwrap());
    assert!(found.iter().all(|b| b.1.is_some()));
    assert_eq!(found.len(), 36);
}

// ---- the viewer ----

/// Debian's Chromium, when installed. CI installs it, so there a missing
/// browser fails instead of skipping.
fn chromium() -> Option<PathBuf> {
    for c in [
        "/usr/bin/chromium",
        "/usr/bin/chromium-browser",
        "/usr/bin/google-chrome",
    ] {
        if Path::new(c).exists() {
            return Some(PathBuf::from(c));
        }
    }
    assert!(
        std::env::var("CI").is_err(),
        "CI must install chromium (.ci/run)"
    );
    eprintln!("skipping: no chromium installed (apt-get install -y chromium)");
    None
}

fn headless(browser: &Path, url: &str, extra: &[&str]) -> std::process::Output {
    let profile = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(browser);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--no-first-run",
        "--disable-extensions",
        "--window-size=1000,700",
        "--virtual-time-budget=4000",
    ]);
    cmd.arg(format!("--user-data-dir={}", profile.path().display()));
    cmd.args(extra).arg(url);
    cmd.output().expect("run chromium")
}

/// The page's `<html data-…>` attributes after it loaded.
fn page_state(browser: &Path, url: &str) -> std::collections::HashMap<String, String> {
    let o = headless(browser, url, &["--dump-dom"]);
    let dom = String::from_utf8_lossy(&o.stdout).into_owned();
    let start = dom
        .find("<html")
        .unwrap_or_else(|| panic!("no page dumped: {}", stderr(&o)));
    let tag = &dom[start..start + dom[start..].find('>').unwrap()];
    let mut out = std::collections::HashMap::new();
    for part in tag.split(" data-").skip(1) {
        if let Some((k, v)) = part.split_once("=\"") {
            out.insert(k.to_string(), v.trim_end_matches('"').to_string());
        }
    }
    out
}

/// Checks the viewer of `plan` in Chromium at two moments (after bars `k1`
/// and `k2`): loaded without errors, something drawn, the two pictures
/// differ. Returns the load time the page measured (ms) and the file size.
fn check_viewer(plan: &Path, k1: usize, k2: usize) -> Option<(u64, usize)> {
    let browser = chromium()?;
    let dir = tempfile::tempdir().unwrap();
    let html = dir.path().join("plan.html");
    let o = filament(&["view", plan.to_str().unwrap(), "-o", html.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&html).unwrap();
    assert!(
        !text.contains("http://") && !text.contains("https://"),
        "the page fetches nothing"
    );
    let url = format!("file://{}", html.display());
    let mut shots = Vec::new();
    let mut load_ms = 0;
    for k in [k1, k2] {
        let state = page_state(&browser, &format!("{url}#step={k}"));
        assert_eq!(
            state.get("ready").map(String::as_str),
            Some("1"),
            "viewer not ready at step {k}: {state:?}"
        );
        assert!(
            !state.contains_key("errors"),
            "console errors at step {k}: {state:?}"
        );
        assert_eq!(
            state["step"],
            k.to_string(),
            "#step={k} opens after bar {k}"
        );
        let drawn: usize = state["drawn-pixels"].parse().unwrap();
        assert!(
            drawn > 20_000,
            "canvas nearly blank at step {k}: {drawn} pixels drawn"
        );
        load_ms = load_ms.max(state["load-ms"].parse::<u64>().unwrap());
        let shot = dir.path().join(format!("step{k}.png"));
        let o = headless(
            &browser,
            &format!("{url}#step={k}"),
            &[&format!("--screenshot={}", shot.display())],
        );
        assert!(shot.exists(), "no screenshot: {}", stderr(&o));
        shots.push(png_pixels(&shot));
    }
    let (w, h, a) = &shots[0];
    let (w2, h2, b) = &shots[1];
    assert_eq!((w, h), (w2, h2));
    let differ = a
        .chunks(4)
        .zip(b.chunks(4))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 16))
        .count();
    assert!(
        differ > 2000,
        "the screenshots after bars {k1} and {k2} differ in only {differ} pixels"
    );
    Some((load_ms, text.len()))
}

#[test]
fn the_viewer_loads_in_chromium_and_moves_between_steps() {
    let (_, plan) = tower_plan();
    if let Some((ms, bytes)) = check_viewer(plan, 4, 30) {
        eprintln!("tower viewer: {bytes} bytes, first frame after {ms} ms");
    }
}

#[test]
fn view_refuses_a_plan_whose_problem_differs() {
    let (_, plan) = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let other = dir.path().join("other.json");
    let o = filament(&[
        "generate",
        "tower",
        "--levels",
        "2",
        "-o",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let o = filament(&[
        "view",
        plan.to_str().unwrap(),
        "--problem",
        other.to_str().unwrap(),
        "-o",
        dir.path().join("v.html").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("problem.sha256"), "{}", stderr(&o));
}

/// The duck (909 bars) planned with the default robot, viewed in Chromium.
#[test]
#[ignore = "stress: plans the duck (about 80 s in release)"]
fn the_duck_viewer_loads_in_chromium() {
    let duck = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/problems/extrusion/duck.json");
    if !duck.exists() {
        eprintln!("skipping: {} not present", duck.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("duck.plan.json");
    let o = filament(&[
        "plan",
        duck.to_str().unwrap(),
        "-q",
        "-o",
        plan.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    if let Some((ms, bytes)) = check_viewer(&plan, 300, 600) {
        eprintln!("duck viewer: {bytes} bytes, first frame after {ms} ms");
        assert!(bytes < 2_000_000, "the duck's viewer is {bytes} bytes");
    }
}
