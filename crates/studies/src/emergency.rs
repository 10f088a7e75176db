//! Section 9's emergency manoeuvres (Table 9.4: gossip, slow targets,
//! R = 120, 100 steps): collision avoidance between two fixed-wings forced
//! to cross (Figure 9.24) and the refuelling of one of three quadrotors
//! (Figure 9.25). Seed 1 of each is also run into its own directory
//! (summary, trace, paths, `replay.html`).

use super::{Artifact, ExperimentOptions, ExperimentReport, push_checks, seed_run, study_scenario, write};
use std::path::Path;
use swarmtrack_assign::{Partition, Region};
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, cost_chart, line_chart};
use swarmtrack_sim::record::{StepRecord, mean};
use swarmtrack_sim::runner::RunError;

const COLLISION: &str = swarmtrack_sim::library::EMERGENCY_COLLISION_FIXEDWING_GOSSIP;
const REFUELLING: &str = swarmtrack_sim::library::EMERGENCY_REFUELLING_QUADROTOR_GOSSIP;

fn ground_distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// What one collision run showed.
struct Crossing {
    seed: u64,
    start: Option<usize>,
    separated: Option<usize>,
    climber: Option<usize>,
    min_after_start: f64,
    min_ground: f64,
    min_without: f64,
    peak: f64,
    back: Option<usize>,
    violations: usize,
}

fn crossing(seed: u64, with: &[StepRecord], without: &[StepRecord], h_bar: f64) -> Crossing {
    let start = with.iter().position(|r| !r.avoiding.is_empty());
    let climber = start.map(|k| with[k].avoiding[0][0]);
    let separated = start.and_then(|k0| with[k0..].iter().position(|r| r.avoiding.is_empty()).map(|d| k0 + d));
    let sep = |rs: &[StepRecord]| rs.iter().filter_map(|r| r.min_separation).fold(f64::INFINITY, f64::min);
    let min_after_start = start.map_or(f64::INFINITY, |k| sep(&with[k..]));
    let min_ground = with.iter().map(|r| ground_distance(&r.agents[0], &r.agents[1])).fold(f64::INFINITY, f64::min);
    let peak = climber.map_or(h_bar, |c| with.iter().map(|r| r.agents[c][2]).fold(f64::NEG_INFINITY, f64::max));
    let back = match (separated, climber) {
        (Some(k0), Some(c)) => with[k0..].iter().position(|r| (r.agents[c][2] - h_bar).abs() <= 1e-9 * h_bar.max(1.0)),
        _ => None,
    };
    Crossing {
        seed,
        start,
        separated,
        climber,
        min_after_start,
        min_ground,
        min_without: sep(without),
        peak,
        back,
        violations: with.iter().map(|r| r.coverage_violations).sum(),
    }
}

fn opt(v: Option<usize>) -> String {
    v.map_or("-".into(), |k| k.to_string())
}

pub(super) fn run_collision(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let (seeds, scenario) = study_scenario(COLLISION, options)?;
    let mut off = scenario.clone();
    off.collision.enabled = false;
    let (r_ca, h_bar) = (scenario.collision.range, scenario.fixed_wing.altitude);
    let swap = scenario.events.first().map_or(0, |e| e.step);
    let progress = Progress::in_multi(options.multi.as_ref(), "collision", 2 * seeds as u64);
    let mut rows = Vec::new();
    let mut first: Option<(Vec<StepRecord>, Vec<StepRecord>)> = None;
    for seed in 1..=seeds as u64 {
        let (_, with) = seed_run(&dir.join(&scenario.name), &scenario, seed)?;
        progress.bar().inc(1);
        let (_, without) = seed_run(&dir.join(format!("{}-off", scenario.name)), &off, seed)?;
        progress.bar().inc(1);
        rows.push(crossing(seed, &with, &without, h_bar));
        if seed == 1 {
            first = Some((with, without));
        }
    }
    progress.finish();
    let mut md = format!(
        "# collision: Figure 9.24, {seeds} seeds\n\n\
         Two fixed-wings (V_M = 2, u_max = 0.8, h-bar = {h_bar}), 100 slow targets (W_max = 1), R = 120, N = 3, gossip \
         (Algorithm 5), `scenarios/emergency-collision-fixedwing-gossip.toml`: they start at (25, 50) and (75, 50), \
         their regions are swapped at k = {swap}, and they cross. Collision avoidance (Algorithm 6) with R_CA = \
         {r_ca} m, climb rate {} m/s, alert radius {:.1} m (crates/sim/src/events.rs says why the manoeuvre starts \
         before R_CA). 'without' is the same run with the manoeuvre off.\n\n\
         | seed | manoeuvre from k | separated at k | climber | min 3-D separation after start (m) | min ground \
         separation (m) | min 3-D separation without (m) | climber's peak h (m) | back at h-bar after (steps) | \
         coverage violations |\n| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        scenario.collision.climb_rate,
        scenario.collision.alert_radius(
            scenario.fixed_wing.speed,
            scenario.fixed_wing.speed,
            scenario.collision.climb_rate,
            scenario.tracking.dt
        ),
    );
    for c in &rows {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.1} | {} | {} |\n",
            c.seed,
            opt(c.start),
            opt(c.separated),
            opt(c.climber),
            c.min_after_start,
            c.min_ground,
            c.min_without,
            c.peak,
            opt(c.back),
            c.violations
        ));
    }
    let started = rows.iter().all(|c| c.start.is_some());
    let kept = rows.iter().all(|c| c.min_after_start >= r_ca);
    let worst = rows.iter().map(|c| c.min_after_start).fold(f64::INFINITY, f64::min);
    let back = rows.iter().all(|c| c.back.is_some_and(|b| b <= 20));
    let slowest = rows.iter().filter_map(|c| c.back).max();
    let needed = rows.iter().filter(|c| c.min_without < r_ca).count();
    let checks = [
        format!(
            "the manoeuvre started in every run: {}; without it the agents came within R_CA in {needed} of {seeds}",
            if started { "yes" } else { "no" }
        ),
        format!(
            "minimum 3-D separation after the manoeuvre starts never below R_CA = {r_ca} m: {} (worst {worst:.2} m)",
            if kept && started { "yes" } else { "no" }
        ),
        format!(
            "the climber is back at h-bar within 20 steps of separation: {} (slowest {} steps)",
            if back { "yes" } else { "no" },
            opt(slowest)
        ),
    ];
    push_checks(&mut md, "Against the thesis", &checks);
    let table = dir.join("collision.md");
    write(&table, &md)?;

    let (with, without) = first.unwrap_or_default();
    let series_of = |rs: &[StepRecord], f: &dyn Fn(&StepRecord) -> f64| -> Vec<(f64, f64)> {
        rs.iter().map(|r| (r.k as f64, f(r))).collect()
    };
    let alt0 = series_of(&with, &|r| r.agents[0][2]);
    let alt1 = series_of(&with, &|r| r.agents[1][2]);
    let altitude = dir.join("collision_altitude.svg");
    line_chart(
        &altitude,
        "collision (seed 1): altitude against k",
        "time step k",
        "altitude h (m)",
        &[Series { label: "agent 0", points: &alt0 }, Series { label: "agent 1", points: &alt1 }],
        Scale::Linear,
    )?;
    let sep3 = series_of(&with, &|r| r.min_separation.unwrap_or(f64::NAN));
    let ground = series_of(&with, &|r| ground_distance(&r.agents[0], &r.agents[1]));
    let off3 = series_of(&without, &|r| r.min_separation.unwrap_or(f64::NAN));
    let line: Vec<(f64, f64)> = with.iter().map(|r| (r.k as f64, r_ca)).collect();
    let separation = dir.join("collision_separation.svg");
    line_chart(
        &separation,
        "collision (seed 1): separation of the two fixed-wings against k",
        "time step k",
        "distance (m)",
        &[
            Series { label: "3-D, with Algorithm 6", points: &sep3 },
            Series { label: "ground, with Algorithm 6", points: &ground },
            Series { label: "3-D, without", points: &off3 },
            Series { label: "R_CA", points: &line },
        ],
        Scale::Linear,
    )?;
    let paths = dir.join(&scenario.name).join("paths.svg");
    Ok(ExperimentReport {
        name: "collision".into(),
        artifacts: vec![
            Artifact {
                path: table,
                caption: "manoeuvre, separations and altitude per seed".into(),
                reproduces: Some("Figure 9.24".into()),
            },
            Artifact {
                path: altitude,
                caption: "altitude profile of both fixed-wings".into(),
                reproduces: Some("Figure 9.24".into()),
            },
            Artifact {
                path: separation,
                caption: "3-D and ground separation, with and without the manoeuvre".into(),
                reproduces: None,
            },
            Artifact { path: paths, caption: "paths over the final regions (seed 1)".into(), reproduces: None },
        ],
        summary: checks.join("; "),
    })
}

/// How a changing team kept its partition and its targets over runs.
#[derive(Default)]
struct TeamHealth {
    /// Steps whose regions partition `Q`, departed agents holding nothing.
    valid_steps: usize,
    steps: usize,
    worst_area: f64,
    worst_overlap: f64,
    /// Targets in no region, summed over the steps.
    unassigned: usize,
    violations: usize,
}

impl TeamHealth {
    fn count(&mut self, rs: &[StepRecord], area: &swarmtrack_core::Area) {
        for r in rs {
            let (ok, a, o) = partition_valid(r, area);
            self.valid_steps += usize::from(ok);
            self.worst_area = self.worst_area.max(a);
            self.worst_overlap = self.worst_overlap.max(o);
            self.unassigned += r.targets_unassigned;
            self.violations += r.coverage_violations;
        }
        self.steps += rs.len();
    }

    /// Every step valid and no target in no region.
    fn valid(&self) -> bool {
        self.valid_steps == self.steps && self.unassigned == 0
    }
}

/// Whether the regions of `r` form a partition of `Q` with an empty region
/// exactly for each agent out of the team: `(valid, area error, overlap)`.
fn partition_valid(r: &StepRecord, area: &swarmtrack_core::Area) -> (bool, f64, f64) {
    let regions: Vec<Region> = r.regions.iter().map(|rings| Region::from_rings(rings)).collect();
    let absent = (0..regions.len()).filter(|&i| !r.is_active(i)).count();
    let empty_absent = (0..regions.len()).all(|i| r.is_active(i) || regions[i].is_empty());
    let p = Partition { area: *area, regions };
    let c = p.check();
    let tol = 1e-9;
    (
        c.area_error <= tol && c.max_overlap <= tol && c.empty_regions == absent && empty_absent,
        c.area_error,
        c.max_overlap,
    )
}

/// What one refuelling run showed.
struct Refuel {
    seed: u64,
    before: f64,
    peak: f64,
    just_before_return: f64,
    recovered: Option<usize>,
    stays: bool,
    health: TeamHealth,
    curve: Vec<(f64, f64)>,
}

pub(super) fn run_refuelling(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let (seeds, scenario) = study_scenario(REFUELLING, options)?;
    let depart =
        scenario.events.iter().find(|e| e.kind == swarmtrack_sim::events::EventKind::Depart).map_or(40, |e| e.step);
    let ret =
        scenario.events.iter().find(|e| e.kind == swarmtrack_sim::events::EventKind::Arrive).map_or(70, |e| e.step);
    let progress = Progress::in_multi(options.multi.as_ref(), "refuelling", seeds as u64);
    let mut rows = Vec::new();
    for seed in 1..=seeds as u64 {
        let (_, rs) = seed_run(&dir.join(&scenario.name), &scenario, seed)?;
        progress.bar().inc(1);
        let cost_in =
            |a: usize, b: usize| mean(&rs[a.min(rs.len())..b.min(rs.len())].iter().map(|r| r.cost).collect::<Vec<_>>());
        let before = cost_in(depart.saturating_sub(20), depart);
        let within = |r: &StepRecord| (r.cost / before - 1.0).abs() <= 0.10;
        let recovered = rs.iter().position(|r| r.k >= ret && within(r)).map(|k| rs[k].k);
        let stays = recovered.is_some_and(|k0| rs.iter().filter(|r| r.k >= k0).all(within));
        let mut health = TeamHealth::default();
        health.count(&rs, &scenario.area);
        rows.push(Refuel {
            seed,
            before,
            peak: rs.iter().filter(|r| r.k >= depart && r.k < ret).map(|r| r.cost).fold(f64::NAN, f64::max),
            just_before_return: cost_in(ret.saturating_sub(5), ret),
            recovered,
            stays,
            health,
            curve: rs.iter().map(|r| (r.k as f64, r.cost)).collect(),
        });
    }
    progress.finish();
    let mut md = format!(
        "# refuelling: Figure 9.25, {seeds} seeds\n\n\
         Three quadrotors, 100 slow targets (W_max = 1), R = 120, N = 3, gossip (Algorithm 5), collision avoidance \
         on, `scenarios/emergency-refuelling-quadrotor-gossip.toml`: agent 2 departs at k = {depart} (Algorithm 7) \
         and returns at k = {ret} where it left (Algorithm 8). 'before' is the mean cost J-bar over the 20 steps \
         before the departure; 'recovered at' is the first step from the return on with the cost within 10 % of it.\n\n\
         | seed | before | peak while away | last 5 steps away | recovered at k | steps after return | stays within \
         10 % | valid partition (steps) | worst area error | worst overlap | targets in no region | coverage \
         violations |\n| ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: |\n"
    );
    for r in &rows {
        md.push_str(&format!(
            "| {} | {:.4e} | {:.4e} | {:.4e} | {} | {} | {} | {}/{} | {:.1e} | {:.1e} | {} | {} |\n",
            r.seed,
            r.before,
            r.peak,
            r.just_before_return,
            opt(r.recovered),
            opt(r.recovered.map(|k| k - ret)),
            if r.stays { "yes" } else { "no" },
            r.health.valid_steps,
            r.health.steps,
            r.health.worst_area,
            r.health.worst_overlap,
            r.health.unassigned,
            r.health.violations
        ));
    }
    let valid = rows.iter().all(|r| r.health.valid());
    let recovered = rows.iter().all(|r| r.recovered.is_some_and(|k| k - ret <= 30));
    let slowest = rows.iter().filter_map(|r| r.recovered.map(|k| k - ret)).max();
    let checks = [
        format!(
            "at every step the partition is valid (departed agents hold nothing) and every target is in some region: {}",
            if valid { "yes" } else { "no" }
        ),
        format!(
            "the cost recovers to within 10 % of its pre-departure level within 30 steps of the return: {} (slowest \
             {} steps; the thesis: back by k = 90-100)",
            if recovered { "yes" } else { "no" },
            opt(slowest)
        ),
    ];
    push_checks(&mut md, "Against the thesis", &checks);
    let table = dir.join("refuelling.md");
    write(&table, &md)?;
    let labels: Vec<String> = rows.iter().map(|r| format!("seed {}", r.seed)).collect();
    let series: Vec<Series<'_>> =
        rows.iter().zip(&labels).map(|(r, l)| Series { label: l, points: &r.curve }).collect();
    let figure = dir.join("refuelling.svg");
    cost_chart(
        &figure,
        &format!("refuelling: cost J-bar against k (agent 2 away from k = {depart} to {ret})"),
        &series,
    )?;
    Ok(ExperimentReport {
        name: "refuelling".into(),
        artifacts: vec![
            Artifact {
                path: table,
                caption: "cost before, during and after the refuelling; partition validity".into(),
                reproduces: Some("Figure 9.25".into()),
            },
            Artifact {
                path: figure,
                caption: "cost against k per seed".into(),
                reproduces: Some("Figure 9.25".into()),
            },
            Artifact {
                path: dir.join(&scenario.name).join("paths.svg"),
                caption: "paths over the final regions (seed 1)".into(),
                reproduces: None,
            },
        ],
        summary: checks.join("; "),
    })
}

const ENDURANCE: &str = swarmtrack_sim::library::EMERGENCY_ENDURANCE_QUADROTOR_GOSSIP;

/// One endurance variant over the seeds.
struct Rotation {
    label: &'static str,
    /// Per seed: mean cost J-bar over the run.
    mean_cost: Vec<f64>,
    peak: f64,
    team_mean: f64,
    team_min: usize,
    departures: usize,
    overdue: usize,
    health: TeamHealth,
    /// Seed 1: cost against k.
    curve: Vec<(f64, f64)>,
}

/// Beyond the thesis: what the endurance model's refuelling rotation costs.
/// The endurance scenario without refuelling, with staggered charges and
/// with the whole team starting full.
pub(super) fn run_endurance(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let (seeds, base) = study_scenario(ENDURANCE, options)?;
    let e = base.endurance;
    // label, output folder, endurance on, staggered start, max_away
    let variants: [(&'static str, &str, bool, bool, Option<usize>); 4] = [
        ("no refuelling", "none", false, true, None),
        ("staggered", "staggered", true, true, None),
        ("all at once", "together", true, false, None),
        ("all at once, one away at a time", "one-away", true, false, Some(1)),
    ];
    let progress = Progress::in_multi(options.multi.as_ref(), "endurance", (variants.len() * seeds) as u64);
    let mut rows = Vec::new();
    for (label, slug, enabled, stagger, max_away) in variants {
        let mut scenario = base.clone();
        scenario.name = format!("{}-{slug}", base.name);
        scenario.endurance.enabled = enabled;
        scenario.endurance.stagger = stagger;
        scenario.endurance.max_away = max_away;
        let mut row = Rotation {
            label,
            mean_cost: Vec::new(),
            peak: f64::NAN,
            team_mean: 0.0,
            team_min: usize::MAX,
            departures: 0,
            overdue: 0,
            health: TeamHealth::default(),
            curve: Vec::new(),
        };
        let mut team_sum = 0usize;
        for seed in 1..=seeds as u64 {
            let (_, rs) = seed_run(&dir.join(&scenario.name), &scenario, seed)?;
            progress.bar().inc(1);
            row.mean_cost.push(mean(&rs.iter().map(|r| r.cost).collect::<Vec<_>>()));
            row.peak = rs.iter().map(|r| r.cost).fold(row.peak, f64::max);
            for (k, r) in rs.iter().enumerate() {
                let team = (0..r.agents.len()).filter(|&i| r.is_active(i)).count();
                team_sum += team;
                row.team_min = row.team_min.min(team);
                // from the trace itself: a departure is an agent in the team at
                // k - 1 and not at k; an overdue step, one in the team at both
                // that ended step k - 1 with no charge left (every start charge
                // is at least 1, so step 0 has neither)
                if let Some(prev) = k.checked_sub(1).map(|p| &rs[p]) {
                    for i in 0..r.agents.len() {
                        let stayed = prev.is_active(i) && r.is_active(i);
                        row.departures += usize::from(prev.is_active(i) && !r.is_active(i));
                        row.overdue += usize::from(stayed && prev.charge.get(i) == Some(&0));
                    }
                }
            }
            row.health.count(&rs, &scenario.area);
            if seed == 1 {
                row.curve = rs.iter().map(|r| (r.k as f64, r.cost)).collect();
            }
        }
        row.team_mean = team_sum as f64 / row.health.steps.max(1) as f64;
        rows.push(row);
    }
    progress.finish();
    let reference = mean(&rows[0].mean_cost);
    let n = base.agents.count();
    let mut md = format!(
        "# endurance: the cost of a refuelling rotation (beyond the thesis), {seeds} seeds\n\n\
         `scenarios/emergency-endurance-quadrotor-gossip.toml`: {n} quadrotors, {m} slow targets (W_max = 1), \
         R = {r}, gossip (Algorithm 5), collision avoidance on, {steps} steps. With `[endurance]` each agent flies \
         {flight} steps on a charge, departs when it runs out (Algorithm 7) and is back where it left {turn} steps \
         later (Algorithm 8); 'staggered' starts agent i with ceil({flight} (i + 1) / {n}) steps of charge, 'all at \
         once' starts the whole team full (so it runs out together and the last agent in the team stays on), \
         'one away at a time' as well but with `max_away = 1` (the others out of charge wait their turn); \
         'overdue' counts the steps an agent out of charge stays on. Mean cost: J-bar over the whole run, averaged over the seeds.\n\n\
         | variant | mean cost | against no refuelling | peak cost | mean team | smallest team | departures | \
         overdue steps | valid partition (steps) | targets in no region | coverage violations |\n\
         | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        m = base.targets.count(),
        r = base.sensing.range,
        steps = base.steps,
        flight = e.flight_steps,
        turn = e.turnaround_steps,
    );
    for row in &rows {
        let c = mean(&row.mean_cost);
        md.push_str(&format!(
            "| {} | {:.4e} | {:+.1} % | {:.4e} | {:.2} | {} | {} | {} | {}/{} | {} | {} |\n",
            row.label,
            c,
            100.0 * (c / reference - 1.0),
            row.peak,
            row.team_mean,
            row.team_min,
            row.departures,
            row.overdue,
            row.health.valid_steps,
            row.health.steps,
            row.health.unassigned,
            row.health.violations
        ));
    }
    let valid = rows.iter().all(|r| r.health.valid());
    let violations: usize = rows.iter().map(|r| r.health.violations).sum();
    let checks = [
        format!(
            "at every step of every run the partition is valid (departed agents hold nothing) and every target is in \
             some region: {}",
            if valid { "yes" } else { "no" }
        ),
        format!("the team never empties: smallest team {}", rows.iter().map(|r| r.team_min).min().unwrap_or(0)),
        format!("coverage violations over all runs: {violations}"),
    ];
    push_checks(&mut md, "Checks", &checks);
    let table = dir.join("endurance.md");
    write(&table, &md)?;
    let series: Vec<Series<'_>> = rows.iter().map(|r| Series { label: r.label, points: &r.curve }).collect();
    let figure = dir.join("endurance.svg");
    cost_chart(&figure, "endurance: cost J-bar against k (seed 1)", &series)?;
    Ok(ExperimentReport {
        name: "endurance".into(),
        artifacts: vec![
            Artifact {
                path: table,
                caption: "cost, team size and partition validity per variant".into(),
                reproduces: None,
            },
            Artifact { path: figure, caption: "cost against k, seed 1, per variant".into(), reproduces: None },
        ],
        summary: checks.join("; "),
    })
}
