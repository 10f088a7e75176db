//! `swarmtrack run`: one scenario to a directory of results.

use crate::observer::{Observer, TraceWriter, run_with};
#[cfg(feature = "plots")]
use crate::plot::{PartitionFigure, Series, cost_chart, partition_figure};
use crate::record::{StepRecord, Summary};
use crate::scenario::Scenario;
use crate::simulation::Simulation;
use std::path::{Path, PathBuf};
use swarmtrack_core::error::ConfigError;

/// Why a run could not finish.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario is invalid.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// Writing results failed.
    #[error("{path}: {message}")]
    Io {
        /// File or directory.
        path: String,
        /// The I/O error.
        message: String,
    },
    /// Drawing a figure failed.
    #[cfg(feature = "plots")]
    #[error("{0}")]
    Plot(#[from] crate::plot::PlotError),
}

fn io(path: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::Io { path: path.display().to_string(), message: e.to_string() }
}

/// Files a run writes.
#[derive(Debug, Clone)]
pub struct RunFiles {
    /// `summary.json`.
    pub summary: PathBuf,
    /// `trace.jsonl`.
    pub trace: PathBuf,
    /// `cost.svg`: cost against k.
    pub cost_plot: PathBuf,
    /// `paths.svg`: agent paths over the final partition.
    pub paths_plot: PathBuf,
    /// `cost.png`: the same as `cost.svg`.
    pub cost_png: PathBuf,
    /// `paths.png`: the same as `paths.svg`.
    pub paths_png: PathBuf,
}

impl RunFiles {
    /// The files under `dir`.
    pub fn in_dir(dir: &Path) -> Self {
        Self {
            summary: dir.join("summary.json"),
            trace: dir.join("trace.jsonl"),
            cost_plot: dir.join("cost.svg"),
            paths_plot: dir.join("paths.svg"),
            cost_png: dir.join("cost.png"),
            paths_png: dir.join("paths.png"),
        }
    }
}

/// Keeps what the two figures need.
#[cfg(feature = "plots")]
#[derive(Default)]
struct FigureData {
    cost: Vec<(f64, f64)>,
    paths: Vec<Vec<[f64; 3]>>,
    last: Option<StepRecord>,
}

#[cfg(feature = "plots")]
impl Observer for FigureData {
    fn on_step(&mut self, _sim: &Simulation, r: &StepRecord) {
        self.cost.push((r.k as f64, r.cost));
        if self.paths.len() < r.agents.len() {
            self.paths.resize(r.agents.len(), Vec::new());
        }
        for (p, a) in self.paths.iter_mut().zip(&r.agents) {
            p.push(*a);
        }
        self.last = Some(r.clone());
    }
}

/// Runs `scenario` and writes `summary.json`, `trace.jsonl`, `cost.svg`,
/// `paths.svg` and their PNG twins into `dir` (created if needed). A progress bar is drawn on
/// standard error when it is a terminal.
///
/// # Errors
/// [`RunError`] for an invalid scenario or a file that cannot be written.
pub fn run_to_dir(scenario: &Scenario, dir: &Path) -> Result<(Summary, RunFiles), RunError> {
    let mut sim = Simulation::new(scenario)?;
    run_sim_to_dir(&mut sim, dir, &mut Simulation::step)
}

/// [`run_to_dir`] for a world already set up, each step taken by `step`
/// (the fleet's world process).
///
/// # Errors
/// [`RunError`] for a file that cannot be written.
pub fn run_sim_to_dir(
    sim: &mut Simulation,
    dir: &Path,
    step: &mut dyn FnMut(&mut Simulation) -> StepRecord,
) -> Result<(Summary, RunFiles), RunError> {
    #[cfg(any(feature = "plots", feature = "progress"))]
    let scenario = &sim.scenario.clone();
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let files = RunFiles::in_dir(dir);
    let mut trace = TraceWriter::create(&files.trace).map_err(|e| io(&files.trace, e))?;
    let mut observers: Vec<&mut dyn Observer> = vec![&mut trace];
    #[cfg(feature = "plots")]
    let mut figures = FigureData::default();
    #[cfg(feature = "plots")]
    observers.push(&mut figures);
    #[cfg(feature = "progress")]
    let mut progress = crate::observer::Progress::new(&scenario.name, scenario.steps as u64);
    #[cfg(feature = "progress")]
    observers.push(&mut progress);
    let summary = run_with(sim, &mut observers, step);
    drop(observers);
    trace.close().map_err(|e| io(&files.trace, e))?;
    let json = serde_json::to_string_pretty(&summary).map_err(|e| io(&files.summary, e))?;
    std::fs::write(&files.summary, json + "\n").map_err(|e| io(&files.summary, e))?;
    #[cfg(feature = "plots")]
    draw_figures(sim, scenario, &files, figures)?;
    Ok((summary, files))
}

/// `cost.svg`, `paths.svg` and their PNG twins from what `figures` kept.
#[cfg(feature = "plots")]
fn draw_figures(sim: &Simulation, scenario: &Scenario, files: &RunFiles, figures: FigureData) -> Result<(), RunError> {
    let title = format!("{}: cost J-bar (2.8) against k", scenario.name);
    let series = [Series { label: scenario.algorithm.as_str(), points: &figures.cost }];
    for path in [&files.cost_plot, &files.cost_png] {
        cost_chart(path, &title, &series)?;
    }
    // the partition after the last step's assignment, and every path up to
    // the final state (the last record holds the state before the last
    // inputs; add where the agents ended)
    let mut paths = figures.paths;
    for (p, a) in paths.iter_mut().zip(&sim.agents) {
        let x = a.state.position();
        p.push([x.x, x.y, x.z]);
    }
    let last = figures.last.unwrap_or_default();
    let away: Vec<bool> = last.active.iter().map(|on| !on).collect();
    // a controller that does not follow the partition (the centralised
    // baseline): no regions, each target in the colour of its closest
    // agent (the min in (2.8))
    let centralised = !sim.controller().follows_partition();
    let closest: Vec<Option<usize>>;
    let (title, regions, assignment) = if centralised {
        closest = last.targets.iter().map(|t| last.closest_agent(t)).collect();
        (format!("{}: agent paths, targets by closest agent (k = {})", scenario.name, last.k), &[][..], &closest)
    } else {
        (
            format!("{}: agent paths over the final partition (k = {})", scenario.name, last.k),
            &last.regions[..],
            &last.assignment,
        )
    };
    let figure = PartitionFigure {
        title: &title,
        area: scenario.area,
        regions,
        paths: &paths,
        targets: &last.targets,
        assignment: Some(assignment),
        away: &away,
    };
    for path in [&files.paths_plot, &files.paths_png] {
        partition_figure(path, &figure)?;
    }
    Ok(())
}
