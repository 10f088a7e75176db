//! # swarmtrack-studies
//!
//! `swarmtrack experiment NAME`: the thesis's tables and figures, and the
//! studies beyond it, each reproduced by one study that writes a markdown
//! table and SVGs ([`ExperimentKind`], [`run_all`]). Every study runs the
//! simulator's public API (`swarmtrack-sim`) on the built-in scenario files
//! ([`swarmtrack_sim::library`]); nothing here is part of the closed loop.
#![deny(missing_docs)]

mod assignment_convergence;
mod centralised_scaling;
mod chapter_4;
mod chapter_9;
mod emergency;
mod estimation;
mod noise;
mod recorded;
pub mod scaling;
pub mod scp_grid;
mod solver_comparison;
mod table_7_1;
mod table_9_1;
mod worst_case;

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use swarmtrack_sim::observer::{RecordCollector, run};
use swarmtrack_sim::record::{StepRecord, Summary};
use swarmtrack_sim::replay::{read_trace, write_replay};
use swarmtrack_sim::runner::{RunError, run_to_dir};
use swarmtrack_sim::scenario::Scenario;

/// Options every study understands (each uses what applies to it).
#[derive(Debug, Clone, Default)]
pub struct ExperimentOptions {
    /// Closed-loop steps, where the study runs a closed loop.
    pub steps: Option<usize>,
    /// Number of seeds, where the study repeats over seeds.
    pub seeds: Option<usize>,
    /// Where the studies' progress bars go when several run together
    /// (`experiment all`); each study draws its own bar otherwise.
    pub multi: Option<indicatif::MultiProgress>,
}

/// One file a study wrote, with what it shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Artifact {
    /// Path of the file.
    pub path: PathBuf,
    /// What it shows.
    pub caption: String,
    /// The thesis table or figure it reproduces, if any.
    pub reproduces: Option<String>,
}

/// What a study wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ExperimentReport {
    /// The study.
    pub name: String,
    /// The markdown table and figures.
    pub artifacts: Vec<Artifact>,
    /// One-paragraph summary of the outcome.
    pub summary: String,
}

/// The studies, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExperimentKind {
    /// Every formulation x back-end pair on the quadrotor TP for m = 10,
    /// 100, 1000.
    SolverComparison,
    /// Section 6.5.2: synchronous against gossip assignment with static
    /// targets.
    AssignmentConvergence,
    /// Time per step and peak memory for n in {10, 100, 1000}, m in {100,
    /// 10^4, 10^5}.
    Scaling,
    /// Table 9.1's quadrotor runs: three target speeds x Lloyd, synchronous
    /// and gossip assignment (Figures 9.1-9.20, quadrotor panels).
    #[serde(rename = "table-9-1")]
    Table91,
    /// Table 7.3: SCP settings for one fixed-wing, trust region and line
    /// search, beside the non-convex reference.
    ScpGrid,
    /// Table 7.1: one quadrotor's local tracking problem, SDP and SOCP
    /// (Figures 7.3, 7.4).
    #[serde(rename = "table-7-1")]
    Table71,
    /// Chapter 9: centralised, synchronous and gossip, two models, three
    /// target speeds.
    #[serde(rename = "chapter-9")]
    Chapter9,
    /// Chapter 4: the centralised baseline on Table 4.1 (two quadrotors,
    /// two groups of static targets) and Table 4.2 (ten quadrotors or
    /// fixed-wings, fast targets).
    #[serde(rename = "chapter-4")]
    Chapter4,
    /// Figure 4.8: the centralised solver's time per step against n.
    CentralisedScaling,
    /// Figure 9.22: sensing noise `xi` on Table 9.3's setting.
    SensingNoise,
    /// Figure 9.23: actuator noise `mu` on Table 9.3's setting.
    ActuatorNoise,
    /// Figure 9.24: two fixed-wings cross; collision avoidance (Algorithm 6).
    Collision,
    /// Figure 9.25: one of three quadrotors departs and returns
    /// (Algorithms 7 and 8).
    Refuelling,
    /// Beyond the thesis: raw measurements against Kalman tracks and
    /// prediction, over sensing noise, slow and fast targets.
    Estimation,
    /// Beyond the thesis: the endurance model's refuelling rotation against
    /// a team that never refuels.
    Endurance,
    /// Beyond the thesis: the coverage constraint's worst case one step
    /// ahead ((7.8)) against two, over many seeds of Table 9.1's runs.
    WorstCase,
    /// Beyond the thesis: windows of a recorded football match against
    /// their synthetic twins; estimation on real motion.
    Recorded,
}

impl ExperimentKind {
    /// Every study.
    pub const ALL: &'static [ExperimentKind] = &[
        ExperimentKind::Table91,
        ExperimentKind::SolverComparison,
        ExperimentKind::AssignmentConvergence,
        ExperimentKind::Table71,
        ExperimentKind::ScpGrid,
        ExperimentKind::Chapter9,
        ExperimentKind::Chapter4,
        ExperimentKind::CentralisedScaling,
        ExperimentKind::SensingNoise,
        ExperimentKind::ActuatorNoise,
        ExperimentKind::Collision,
        ExperimentKind::Refuelling,
        ExperimentKind::Endurance,
        ExperimentKind::Estimation,
        ExperimentKind::WorstCase,
        ExperimentKind::Recorded,
        ExperimentKind::Scaling,
    ];

    /// The name on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            ExperimentKind::SolverComparison => "solver-comparison",
            ExperimentKind::AssignmentConvergence => "assignment-convergence",
            ExperimentKind::Scaling => "scaling",
            ExperimentKind::Table91 => "table-9-1",
            ExperimentKind::ScpGrid => "scp-grid",
            ExperimentKind::Table71 => "table-7-1",
            ExperimentKind::Chapter9 => "chapter-9",
            ExperimentKind::Chapter4 => "chapter-4",
            ExperimentKind::CentralisedScaling => "centralised-scaling",
            ExperimentKind::SensingNoise => "sensing-noise",
            ExperimentKind::ActuatorNoise => "actuator-noise",
            ExperimentKind::Collision => "collision",
            ExperimentKind::Refuelling => "refuelling",
            ExperimentKind::Estimation => "estimation",
            ExperimentKind::Endurance => "endurance",
            ExperimentKind::WorstCase => "worst-case",
            ExperimentKind::Recorded => "recorded",
        }
    }

    /// Parses a name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|k| k.as_str() == name)
    }

    /// Every name, for messages.
    pub fn names() -> String {
        Self::ALL.iter().map(|k| k.as_str()).collect::<Vec<_>>().join(", ")
    }

    /// Runs the study, writing into `dir`.
    ///
    /// # Errors
    /// [`RunError`] when a file cannot be written or a scenario is invalid.
    pub fn run(&self, dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| RunError::Io { path: dir.display().to_string(), message: e.to_string() })?;
        match self {
            ExperimentKind::SolverComparison => solver_comparison::run(dir, options),
            ExperimentKind::AssignmentConvergence => assignment_convergence::run(dir, options),
            ExperimentKind::Scaling => scaling::run(dir, options),
            ExperimentKind::Table91 => table_9_1::run_study(dir, options),
            ExperimentKind::ScpGrid => scp_grid::run_study(dir, options),
            ExperimentKind::Table71 => table_7_1::run_study(dir, options),
            ExperimentKind::Chapter9 => chapter_9::run_study(dir, options),
            ExperimentKind::Chapter4 => chapter_4::run_study(dir, options),
            ExperimentKind::CentralisedScaling => centralised_scaling::run_study(dir, options),
            ExperimentKind::SensingNoise => noise::run_study(dir, options, noise::Noise::Sensing),
            ExperimentKind::ActuatorNoise => noise::run_study(dir, options, noise::Noise::Actuator),
            ExperimentKind::Collision => emergency::run_collision(dir, options),
            ExperimentKind::Refuelling => emergency::run_refuelling(dir, options),
            ExperimentKind::Estimation => estimation::run_study(dir, options),
            ExperimentKind::Endurance => emergency::run_endurance(dir, options),
            ExperimentKind::WorstCase => worst_case::run_study(dir, options),
            ExperimentKind::Recorded => recorded::run_study(dir, options),
        }
    }
}

impl fmt::Display for ExperimentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Runs every study into `dir/<study>/` and writes `dir/README.md`, which
/// links every table and figure (only files that exist), each beside the
/// thesis table or figure it reproduces, with the study's one-paragraph
/// outcome (what differs from the thesis). One progress bar per study on
/// a terminal.
///
/// # Errors
/// [`RunError`] from the first study that fails, or when the report cannot
/// be written.
pub fn run_all(dir: &Path, options: &ExperimentOptions) -> Result<Vec<ExperimentReport>, RunError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| RunError::Io { path: dir.display().to_string(), message: e.to_string() })?;
    let mut options = options.clone();
    if options.multi.is_none() {
        options.multi = Some(indicatif::MultiProgress::new());
    }
    let mut reports = Vec::new();
    let mut timings = Vec::new();
    for kind in ExperimentKind::ALL {
        let start = std::time::Instant::now();
        let report = kind.run(&dir.join(kind.as_str()), &options)?;
        timings.push(start.elapsed().as_secs_f64());
        reports.push(report);
    }
    let mut md = String::from(
        "# swarmtrack report\n\nEvery study of `swarmtrack experiment`, run by `swarmtrack experiment all` on this \
         machine. Each entry links the files the study wrote, with the thesis table or figure it reproduces; the \
         paragraph under a study's heading is its outcome, and says where it differs from the thesis.\n\n\
         | study | run time (s) |\n| --- | ---: |\n",
    );
    for (r, t) in reports.iter().zip(&timings) {
        md.push_str(&format!("| [{}](#{}) | {t:.1} |\n", r.name, r.name));
    }
    for r in &reports {
        md.push_str(&format!("\n## {}\n\n{}\n\n", r.name, r.summary));
        for a in &r.artifacts {
            if !a.path.is_file() {
                continue;
            }
            let rel = a.path.strip_prefix(dir).unwrap_or(&a.path);
            let link = rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/");
            let thesis = a.reproduces.as_deref().map(|t| format!(" (thesis: {t})")).unwrap_or_default();
            md.push_str(&format!("* [{link}]({link}): {}{thesis}\n", a.caption));
        }
    }
    write(&dir.join("README.md"), &md)?;
    Ok(reports)
}

/// Appends a `## heading` section listing `checks`, one bullet each.
pub(crate) fn push_checks(md: &mut String, heading: &str, checks: &[String]) {
    md.push_str(&format!("\n## {heading}\n\n"));
    for c in checks {
        md.push_str(&format!("- {c}\n"));
    }
}

/// Writes `text` to `path`.
pub(crate) fn write(path: &Path, text: &str) -> Result<(), RunError> {
    std::fs::write(path, text).map_err(|e| RunError::Io { path: path.display().to_string(), message: e.to_string() })
}

/// A study's scenario from its file, with the options' steps, and the
/// number of seeds (default 5).
pub(crate) fn study_scenario(text: &str, options: &ExperimentOptions) -> Result<(usize, Scenario), RunError> {
    let mut scenario = Scenario::from_toml(text)?;
    if let Some(k) = options.steps {
        scenario.steps = k;
    }
    Ok((options.seeds.unwrap_or(5).max(1), scenario))
}

/// `scenario` at `seed`: the run's summary and records. Seed 1 is run into
/// `dir` (summary, trace, figures, `replay.html`), so that a study's first
/// seed can be looked at; the others run in memory.
pub(crate) fn seed_run(dir: &Path, scenario: &Scenario, seed: u64) -> Result<(Summary, Vec<StepRecord>), RunError> {
    let mut s = scenario.clone();
    s.seed = seed;
    s.validate()?;
    if seed == 1 {
        let (summary, files) = run_to_dir(&s, dir)?;
        write_replay(dir)?;
        return Ok((summary, read_trace(&files.trace)?));
    }
    run_records(&s)
}

/// `scenario` run to its end in memory: its summary and every step's
/// record.
pub(crate) fn run_records(scenario: &Scenario) -> Result<(Summary, Vec<StepRecord>), RunError> {
    let mut sim = swarmtrack_sim::simulation::Simulation::new(scenario)?;
    let mut records = RecordCollector::default();
    let summary = run(&mut sim, &mut [&mut records]);
    Ok((summary, records.records))
}
