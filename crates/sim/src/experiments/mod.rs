//! `swarmtrack experiment NAME`: the thesis's tables and figures, each
//! reproduced by one study that writes a markdown table and SVGs.

mod assignment_convergence;
pub mod scaling;
mod solver_comparison;

use crate::runner::RunError;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// Options every study understands (each uses what applies to it).
#[derive(Debug, Clone, Default)]
pub struct ExperimentOptions {
    /// Closed-loop steps, where the study runs a closed loop.
    pub steps: Option<usize>,
    /// Number of seeds, where the study repeats over seeds.
    pub seeds: Option<usize>,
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
}

impl ExperimentKind {
    /// Every study.
    pub const ALL: &'static [ExperimentKind] =
        &[ExperimentKind::SolverComparison, ExperimentKind::AssignmentConvergence, ExperimentKind::Scaling];

    /// The name on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            ExperimentKind::SolverComparison => "solver-comparison",
            ExperimentKind::AssignmentConvergence => "assignment-convergence",
            ExperimentKind::Scaling => "scaling",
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
        }
    }
}

impl fmt::Display for ExperimentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Writes `text` to `path`.
pub(crate) fn write(path: &Path, text: &str) -> Result<(), RunError> {
    std::fs::write(path, text).map_err(|e| RunError::Io { path: path.display().to_string(), message: e.to_string() })
}
