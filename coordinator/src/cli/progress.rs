//! The progress display of `plan` (indicatif): a bar of placed elements
//! and the search's counters, on a terminal only, never with `--quiet`.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use filament::search::PlanProgress;
use filament_coordinator::EngineProgress;

pub struct Progress {
    bar: Option<ProgressBar>,
}

impl Progress {
    /// A display for `elements` elements, shown when `show` and stderr is a terminal.
    pub fn new(elements: usize, show: bool) -> Self {
        let bar = (show && std::io::stderr().is_terminal()).then(|| {
            let bar = ProgressBar::with_draw_target(
                Some(elements as u64),
                ProgressDrawTarget::stderr_with_hz(10),
            );
            bar.set_style(
                ProgressStyle::with_template("[{elapsed_precise}] {bar:24} {pos}/{len} {msg}")
                    .expect("a valid template"),
            );
            bar
        });
        Progress { bar }
    }

    /// Shows where the search stands (and the workers, when there are any).
    pub fn update(&self, p: &PlanProgress, engine: Option<&EngineProgress>) {
        let Some(bar) = &self.bar else {
            return;
        };
        let rate = p.evaluated as f64 / p.seconds.max(1e-9);
        let mut msg = match p.transits {
            Some((done, all)) => format!(
                "sequence found · transits {done}/{all} · {} evaluated · {} backtracks",
                p.evaluated, p.backtracks
            ),
            None => format!(
                "placed · {} evaluated ({rate:.0}/s) · {} backtracks",
                p.evaluated, p.backtracks
            ),
        };
        if let Some(e) = engine {
            let w = &e.work;
            msg += &format!(
                " · workers {} · in flight {} · {:.0} jobs/s · hit {:.2} · s: stiff {:.1} extr {:.1} transit {:.1} fc {:.1}",
                e.alive,
                e.in_flight,
                e.jobs_per_s,
                e.hit_rate,
                w.stiffness_seconds,
                w.extrusion_seconds,
                w.transit_seconds,
                w.forward_check_seconds
            );
        }
        bar.set_position(p.best_depth as u64);
        bar.set_message(msg);
    }

    /// Removes the display (before the run's summary is printed).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
