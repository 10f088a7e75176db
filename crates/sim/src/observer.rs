//! Observers of a run: the simulator owns the loop and hands every step
//! record to its observers. Every method does nothing by default.

use crate::record::{StepRecord, Summary, mean, median};
use crate::simulation::Simulation;
#[cfg(feature = "progress")]
use indicatif::{ProgressBar, ProgressStyle};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Sees a run step by step.
pub trait Observer {
    /// Before the first step.
    fn on_start(&mut self, _sim: &Simulation) {}
    /// After each step.
    fn on_step(&mut self, _sim: &Simulation, _record: &StepRecord) {}
    /// After the last step.
    fn on_finish(&mut self, _summary: &Summary) {}
}

/// Runs `sim` to its last step, feeding `observers`, and returns the
/// summary.
pub fn run(sim: &mut Simulation, observers: &mut [&mut dyn Observer]) -> Summary {
    run_with(sim, observers, &mut Simulation::step)
}

/// [`run`] with each step taken by `step` (a multi-process fleet steps the
/// world with the plans its agents sent).
pub fn run_with(
    sim: &mut Simulation,
    observers: &mut [&mut dyn Observer],
    step: &mut dyn FnMut(&mut Simulation) -> StepRecord,
) -> Summary {
    let start = std::time::Instant::now();
    let mut acc = SummaryAccumulator::default();
    for o in observers.iter_mut() {
        o.on_start(sim);
    }
    while !sim.finished() {
        let record = step(sim);
        acc.add(&record);
        for o in observers.iter_mut() {
            o.on_step(sim, &record);
        }
    }
    let mut summary = acc.finish();
    summary.scenario = sim.scenario.name.clone();
    summary.seed = sim.scenario.seed;
    summary.agents = sim.agents.len();
    summary.targets = sim.targets.len();
    summary.area = sim.scenario.area;
    summary.algorithm = sim.scenario.algorithm.to_string();
    summary.formulation = sim.scenario.solver.formulation.to_string();
    summary.backend = sim.scenario.solver.backend.to_string();
    summary.wall_time_s = start.elapsed().as_secs_f64();
    if let Some(r) = &mut summary.recorded {
        r.w_max = sim.scenario.targets.w_max.value();
        r.start = sim.scenario.targets.start.unwrap_or(0.0);
    }
    for o in observers.iter_mut() {
        o.on_finish(&summary);
    }
    summary
}

/// Folds step records into a [`Summary`] without keeping them.
#[derive(Debug, Default, Clone)]
pub struct SummaryAccumulator {
    costs: Vec<f64>,
    tp_times: Vec<f64>,
    step_times: Vec<f64>,
    phase_times: Vec<crate::record::PhaseTimes>,
    first_energy: Option<f64>,
    last_energy: f64,
    per_target: Vec<f64>,
    present: Vec<usize>,
    summary: Summary,
}

impl SummaryAccumulator {
    /// Adds one step.
    pub fn add(&mut self, r: &StepRecord) {
        self.costs.push(r.cost);
        self.tp_times.push(r.tp_solve_time_s);
        self.step_times.push(r.step_time_s);
        self.phase_times.push(r.phase_times_s);
        self.first_energy.get_or_insert(r.energy);
        self.last_energy = r.energy;
        let s = &mut self.summary;
        s.coverage_violations_total += r.coverage_violations;
        s.softened_total += r.softened;
        s.failed_total += r.failed;
        s.messages_total += r.messages;
        s.bytes_total += r.bytes;
        s.exchanges_total += r.exchanges;
        if let Some(present) = r.targets_present {
            self.present.push(present);
            if present > 0 {
                self.per_target.push(r.cost_per_target.unwrap_or(0.0));
            }
            let rec = s.recorded.get_or_insert_with(Default::default);
            let over = r.targets_over_w_max.unwrap_or(0);
            rec.targets_over_w_max_total += over;
            if over > 0 {
                rec.steps_with_breach += 1;
                rec.coverage_violations_with_breach += r.coverage_violations;
            } else {
                rec.coverage_violations_without_breach += r.coverage_violations;
            }
        }
    }

    /// The summary of the steps added so far (names and wall time unset).
    pub fn finish(&self) -> Summary {
        Summary {
            steps: self.costs.len(),
            mean_cost: mean(&self.costs),
            stationary_cost: mean(&self.costs[self.costs.len() / 2..]),
            final_cost: self.costs.last().copied().unwrap_or(f64::NAN),
            initial_energy: self.first_energy.unwrap_or(f64::NAN),
            final_energy: self.last_energy,
            tp_solve_time_median_s: median(&self.tp_times),
            step_time_median_s: median(&self.step_times),
            phase_time_medians_s: crate::record::PhaseTimes::medians(&self.phase_times),
            recorded: self.summary.recorded.clone().map(|r| crate::record::RecordedSummary {
                mean_targets_present: self.present.iter().sum::<usize>() as f64 / self.present.len().max(1) as f64,
                min_targets_present: self.present.iter().copied().min().unwrap_or(0),
                max_targets_present: self.present.iter().copied().max().unwrap_or(0),
                mean_cost_per_target: mean(&self.per_target),
                ..r
            }),
            ..self.summary.clone()
        }
    }
}

impl Summary {
    /// Folds a run's step records.
    pub fn from_records(records: &[StepRecord]) -> Summary {
        let mut acc = SummaryAccumulator::default();
        records.iter().for_each(|r| acc.add(r));
        acc.finish()
    }
}

/// Writes one JSON object per step to `trace.jsonl`.
pub struct TraceWriter {
    out: BufWriter<File>,
    error: Option<std::io::Error>,
}

impl TraceWriter {
    /// Creates (truncates) the file.
    ///
    /// # Errors
    /// The I/O error of creating it.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(Self { out: BufWriter::new(File::create(path)?), error: None })
    }

    /// Flushes and reports the first write error, if any.
    ///
    /// # Errors
    /// The first I/O error met while writing.
    pub fn close(mut self) -> std::io::Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.out.flush()
    }
}

impl Observer for TraceWriter {
    fn on_step(&mut self, _sim: &Simulation, record: &StepRecord) {
        if self.error.is_some() {
            return;
        }
        let r = serde_json::to_writer(&mut self.out, record)
            .map_err(std::io::Error::other)
            .and_then(|_| self.out.write_all(b"\n"));
        if let Err(e) = r {
            self.error = Some(e);
        }
    }
}

/// Keeps every record in memory (for plots and tests).
#[derive(Debug, Default, Clone)]
pub struct RecordCollector {
    /// The records so far.
    pub records: Vec<StepRecord>,
}

impl Observer for RecordCollector {
    fn on_step(&mut self, _sim: &Simulation, record: &StepRecord) {
        self.records.push(record.clone());
    }
}

/// A progress bar on standard error, drawn only on a terminal (feature
/// `progress`).
#[cfg(feature = "progress")]
pub struct Progress {
    bar: ProgressBar,
    keep: bool,
}

#[cfg(feature = "progress")]
impl Progress {
    /// A bar for `steps` steps labelled `label`; hidden when standard error
    /// is not a terminal.
    pub fn new(label: &str, steps: u64) -> Self {
        let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            ProgressBar::new(steps)
        } else {
            ProgressBar::hidden()
        };
        if let Ok(style) = ProgressStyle::with_template("{prefix:>28} [{bar:30}] {pos}/{len} {elapsed} {msg}") {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(label.to_string());
        Self { bar, keep: false }
    }

    /// A bar for `len` items: inside `multi` (where it stays when finished,
    /// one line per bar: the studies of `experiment all`) or on its own.
    pub fn in_multi(multi: Option<&indicatif::MultiProgress>, label: &str, len: u64) -> Self {
        let p = Self::new(label, len);
        if let Some(multi) = multi
            && std::io::IsTerminal::is_terminal(&std::io::stderr())
        {
            let bar = multi.add(p.bar.clone());
            return Self { bar, keep: true };
        }
        p
    }

    /// The underlying bar.
    pub fn bar(&self) -> &ProgressBar {
        &self.bar
    }

    /// Ends the bar: left drawn inside a multi-bar display, cleared
    /// otherwise.
    pub fn finish(&self) {
        if self.keep { self.bar.finish() } else { self.bar.finish_and_clear() }
    }
}

#[cfg(feature = "progress")]
impl Observer for Progress {
    fn on_step(&mut self, _sim: &Simulation, record: &StepRecord) {
        self.bar.inc(1);
        self.bar.set_message(format!("cost {:.4e}", record.cost));
    }

    fn on_finish(&mut self, _summary: &Summary) {
        self.bar.finish_and_clear();
    }
}
