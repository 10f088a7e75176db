//! Beyond the thesis: the coverage constraint's worst case looking one step
//! ahead ((7.8) as printed) against two (every point a target reaches by
//! `k + 2`, where the constraint acts; `tracking.worst_case`), over many
//! seeds of Table 9.1's runs, since the difference is a rare event.

use super::{ExperimentOptions, ExperimentReport, push_checks, run_records, study_scenario, write};
use std::path::Path;
use swarmtrack_core::WorstCase;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::record::{StepRecord, mean};
use swarmtrack_sim::runner::RunError;

const SCENARIOS: [(&str, &str); 5] = [
    ("slow quadrotor gossip", swarmtrack_sim::library::TABLE_9_1_SLOW_QUADROTOR_GOSSIP),
    ("fast quadrotor gossip", swarmtrack_sim::library::TABLE_9_1_FAST_QUADROTOR_GOSSIP),
    ("fast quadrotor sync", swarmtrack_sim::library::TABLE_9_1_FAST_QUADROTOR_SYNC),
    ("slow fixed-wing gossip", swarmtrack_sim::library::TABLE_9_1_SLOW_FIXEDWING_GOSSIP),
    ("fast fixed-wing sync", swarmtrack_sim::library::TABLE_9_1_FAST_FIXEDWING_SYNC),
];

/// What the runs of one scenario and one worst case showed, summed over
/// the seeds.
#[derive(Default)]
struct Tally {
    softened: usize,
    violations: usize,
    /// Runs with at least one violation.
    runs_lost: usize,
    /// Steps with a violation while every tracking problem of that step and
    /// the two before was solved: what the constraint itself let through.
    unexplained: usize,
    stationary: Vec<f64>,
}

impl Tally {
    fn add(&mut self, stationary: f64, records: &[StepRecord]) {
        let violations: usize = records.iter().map(|r| r.coverage_violations).sum();
        self.violations += violations;
        self.runs_lost += usize::from(violations > 0);
        self.softened += records.iter().map(|r| r.softened).sum::<usize>();
        self.unexplained += (0..records.len())
            .filter(|&k| {
                records[k].coverage_violations > 0
                    && records[k.saturating_sub(2)..=k].iter().all(|r| r.softened == 0 && r.failed == 0)
            })
            .count();
        self.stationary.push(stationary);
    }
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let seeds = options.seeds.unwrap_or(30).max(1);
    let cases = [WorstCase::OneStep, WorstCase::TwoSteps];
    let progress =
        Progress::in_multi(options.multi.as_ref(), "worst-case", (SCENARIOS.len() * cases.len() * seeds) as u64);
    let mut rows = Vec::new();
    for (label, text) in SCENARIOS {
        // the study's own seed count (30 by default), not study_scenario's
        let (_, base) = study_scenario(text, options)?;
        let mut tallies = Vec::new();
        for &case in &cases {
            let mut tally = Tally::default();
            for seed in 1..=seeds as u64 {
                let mut s = base.clone();
                s.seed = seed;
                s.tracking.worst_case = case;
                s.validate()?;
                let (summary, records) = run_records(&s)?;
                tally.add(summary.stationary_cost, &records);
                progress.bar().inc(1);
            }
            tallies.push(tally);
        }
        rows.push((label, tallies));
    }
    progress.finish();
    let steps = options.steps.map_or_else(|| "the files' steps".to_string(), |k| format!("{k} steps"));
    let mut md = format!(
        "# worst-case: the coverage constraint's look-ahead, {seeds} seeds per cell\n\n\
         Table 9.1's runs (`scenarios/table-9-1-*.toml`, {steps}), seeds 1-{seeds}, with `tracking.worst_case = \
         \"one-step\"` ((7.8) as printed, the default) and `\"two-steps\"` (each target moved `2 W_max dt` away: \
         every point it reaches by `k + 2`, where the constraint acts on `x_(k+2)`). Random starts keep \
         `R - steps W_max dt`, so the two columns' runs start apart. Unexplained: steps with a coverage violation \
         while every tracking problem of that step and the two before was solved (docs/DECISIONS.md, \"The worst \
         case's look-ahead\").\n\n\
         | scenario | worst case | softened TPs | coverage violations | runs with one | unexplained | mean stationary \
         cost |\n| --- | --- | ---: | ---: | ---: | ---: | ---: |\n"
    );
    for (label, tallies) in &rows {
        for (case, t) in cases.iter().zip(tallies) {
            md.push_str(&format!(
                "| {label} | {} | {} | {} | {} | {} | {:.4e} |\n",
                case.as_str(),
                t.softened,
                t.violations,
                t.runs_lost,
                t.unexplained,
                mean(&t.stationary)
            ));
        }
    }
    let sum = |i: usize, f: fn(&Tally) -> usize| rows.iter().map(|(_, t)| f(&t[i])).sum::<usize>();
    let runs = SCENARIOS.len() * seeds;
    let checks = vec![
        format!(
            "one-step: {} coverage violations in {} of {runs} runs, {} of them unexplained; {} softened TPs",
            sum(0, |t| t.violations),
            sum(0, |t| t.runs_lost),
            sum(0, |t| t.unexplained),
            sum(0, |t| t.softened)
        ),
        format!(
            "two-steps: no unexplained violation: {} ({} coverage violations in {} of {runs} runs); {} softened TPs",
            if sum(1, |t| t.unexplained) == 0 { "yes" } else { "no" },
            sum(1, |t| t.violations),
            sum(1, |t| t.runs_lost),
            sum(1, |t| t.softened)
        ),
    ];
    push_checks(&mut md, "Outcome", &checks);
    let table = dir.join("worst_case.md");
    write(&table, &md)?;
    Ok(ExperimentReport {
        name: "worst-case".into(),
        artifacts: vec![super::Artifact {
            path: table,
            caption: "softened problems, coverage violations and cost, one-step against two-step worst case".into(),
            reproduces: None,
        }],
        summary: checks.join("; "),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(violations: usize, softened: usize) -> StepRecord {
        StepRecord { coverage_violations: violations, softened, ..StepRecord::default() }
    }

    #[test]
    fn a_violation_is_unexplained_only_when_its_step_and_the_two_before_solved() {
        let mut t = Tally::default();
        let run = [step(0, 1), step(1, 0), step(0, 0), step(2, 0), step(1, 1), step(1, 0)];
        t.add(5.0, &run);
        assert_eq!(t.violations, 5);
        assert_eq!(t.runs_lost, 1);
        assert_eq!(t.softened, 2);
        // k = 3 only: k = 1 has k = 0's softened problem in its window, k = 4
        // and k = 5 have k = 4's
        assert_eq!(t.unexplained, 1);
        t.add(7.0, &[step(0, 0), step(0, 0)]);
        assert_eq!(t.runs_lost, 1);
        assert_eq!(mean(&t.stationary), 6.0);
    }
}
