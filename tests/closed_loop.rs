//! The Table 9.1 closed loops: with nearly static and slow targets there is
//! no coverage violation at any step, and the energy H at the last step is
//! below H at step 0; the run is reproducible bit for bit from its seed.

use std::path::Path;
use swarmtrack::sim::{RecordCollector, Scenario, Simulation, run};

/// Every step's record of `scenario` run to its end.
fn records_of(scenario: &Scenario) -> Vec<swarmtrack::sim::StepRecord> {
    let mut sim = Simulation::new(scenario).expect("world sets up");
    let mut records = RecordCollector::default();
    run(&mut sim, &mut [&mut records]);
    records.records
}

fn run_file(name: &str) -> (Scenario, Vec<swarmtrack::sim::StepRecord>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(name);
    let scenario = Scenario::from_file(&path).expect("scenario loads");
    let records = records_of(&scenario);
    (scenario, records)
}

fn check_table_9_1(name: &str) {
    let (scenario, records) = run_file(name);
    assert_eq!(records.len(), scenario.steps);
    for r in &records {
        assert_eq!(r.coverage_violations, 0, "{name}: violation at k = {}", r.k);
        assert_eq!(r.covered_fraction, 1.0);
        assert_eq!(r.failed, 0, "{name}: no plan at k = {}", r.k);
        assert!(r.assignment.iter().all(|a| a.is_some()), "{name}: a target without region at k = {}", r.k);
        assert!(r.cost.is_finite() && r.cost > 0.0);
    }
    let (h0, h_last) = (records[0].energy, records.last().unwrap().energy);
    assert!(h_last < h0, "{name}: H went from {h0} to {h_last}");
    // the cost settles: the second half is cheaper than the first step
    let late: f64 = records[records.len() / 2..].iter().map(|r| r.cost).sum::<f64>() / (records.len() / 2) as f64;
    assert!(late < records[0].cost, "{name}: cost did not come down");
}

#[test]
fn static_sync_keeps_coverage_and_lowers_energy() {
    check_table_9_1("table-9-1-static-quadrotor-sync.toml");
}

#[test]
fn slow_sync_keeps_coverage_and_lowers_energy() {
    check_table_9_1("table-9-1-slow-quadrotor-sync.toml");
}

#[test]
fn static_lloyd_keeps_coverage_and_lowers_energy() {
    check_table_9_1("table-9-1-static-quadrotor-lloyd.toml");
}

#[test]
fn slow_lloyd_keeps_coverage_and_lowers_energy() {
    check_table_9_1("table-9-1-slow-quadrotor-lloyd.toml");
}

#[test]
fn same_seed_same_trace() {
    let scenario = Scenario::from_toml("steps = 8\n[targets]\nw_max = 3.0\n[sensing]\nnoise = 0.2").unwrap();
    let trace = |s: &Scenario| {
        let mut sim = Simulation::new(s).unwrap();
        let mut c = RecordCollector::default();
        run(&mut sim, &mut [&mut c]);
        c.records
            .into_iter()
            .map(|r| swarmtrack::sim::StepRecord {
                step_time_s: 0.0,
                tp_solve_time_s: 0.0,
                tp_solve_time_total_s: 0.0,
                phase_times_s: Default::default(),
                ..r
            })
            .map(|r| serde_json::to_string(&r).unwrap())
            .collect::<Vec<_>>()
    };
    assert_eq!(trace(&scenario), trace(&scenario));
    let other = Scenario { seed: 2, ..scenario.clone() };
    assert_ne!(trace(&scenario), trace(&other));
}

#[test]
fn long_runs_keep_a_compact_valid_partition() {
    // moving targets cut the regions a little differently every step; the
    // regions must neither fragment nor drift from a partition
    let mut scenario = Scenario::from_toml(swarmtrack::DEFAULT_SCENARIO).unwrap();
    scenario.steps = 400;
    scenario.targets.w_max = swarmtrack::sim::scenario::SpeedBound::Value(3.0);
    let mut sim = Simulation::new(&scenario).unwrap();
    let mut worst = 0;
    while !sim.finished() {
        let r = sim.step();
        let check = sim.partition.check();
        assert!(check.is_valid(1e-9), "k = {}: {check:?}", r.k);
        assert!(r.assignment.iter().all(|a| a.is_some()));
        worst = worst.max(sim.partition.regions.iter().map(|r| r.piece_count()).sum::<usize>());
    }
    assert!(worst <= 80, "up to {worst} convex pieces for 10 regions");
}

#[test]
fn gossip_over_a_lossy_network_keeps_every_target_assigned_and_covered() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/table-9-1-slow-quadrotor-gossip.toml");
    for variant in [swarmtrack::assign::GossipVariant::PerAgent, swarmtrack::assign::GossipVariant::Pairwise] {
        let mut scenario = Scenario::from_file(&path).unwrap();
        scenario.network.kind = swarmtrack::core::NetworkKind::Lossy;
        scenario.network.p_loss = 0.3;
        scenario.gossip.variant = variant;
        let records = records_of(&scenario);
        // overlaps are allowed (a target tracked twice while an exchange is
        // unfinished), gaps are not
        for r in &records {
            assert_eq!(r.coverage_violations, 0, "{variant:?}: violation at k = {}", r.k);
            assert_eq!(r.targets_unassigned, 0, "{variant:?}: a target without region at k = {}", r.k);
            assert!(r.assignment.iter().all(|a| a.is_some()));
        }
        let exchanges: usize = records.iter().map(|r| r.exchanges).sum();
        assert!(exchanges > 10, "{variant:?}: gossip must exchange ({exchanges})");
    }
}

/// (7.8)'s one-step worst case on `x_{k+2}` leaves a target that runs away
/// for both steps out of range: seed 20 of the slow gossip runs loses
/// target 35 at k = 45 (and for 11 steps, since its owner no longer sees
/// it) with every tracking problem solved. With the two-step worst case
/// (whose starts keep the wider margin, so its runs differ from k = 0 on)
/// that seed and the ones around it keep every target covered.
#[test]
fn the_two_step_worst_case_keeps_a_runaway_target_covered() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/table-9-1-slow-quadrotor-gossip.toml");
    let mut scenario = Scenario::from_file(&path).unwrap();
    scenario.seed = 20;
    let lost = records_of(&scenario);
    let first = lost.iter().position(|r| r.coverage_violations > 0).expect("the one-step worst case loses a target");
    assert!(lost[..=first].iter().all(|r| r.softened == 0 && r.failed == 0), "lost with every problem solved");
    scenario.tracking.worst_case = swarmtrack::core::WorstCase::TwoSteps;
    // the same start, so the two runs part only by the worst case
    let mut same = scenario.clone();
    same.agents.positions = Some(lost[0].agents.clone());
    same.targets.positions = Some(lost[0].targets.clone());
    let kept = records_of(&same);
    assert!(kept.iter().all(|r| r.coverage_violations == 0), "the two-step worst case keeps every target");
    for seed in 18..=22 {
        scenario.seed = seed;
        for r in records_of(&scenario) {
            assert_eq!(r.coverage_violations, 0, "seed {seed}: violation at k = {}", r.k);
        }
    }
}

#[test]
fn gossip_static_and_slow_runs_keep_coverage() {
    check_table_9_1("table-9-1-static-quadrotor-gossip.toml");
    check_table_9_1("table-9-1-slow-quadrotor-gossip.toml");
}

#[test]
fn fixed_wing_slow_runs_keep_coverage_and_lower_energy() {
    for name in ["table-9-1-slow-fixedwing-sync.toml", "table-9-1-slow-fixedwing-gossip.toml"] {
        check_table_9_1(name);
        // every agent stays at h-bar and every applied turn rate within u_max
        let (scenario, records) = run_file(name);
        for r in &records {
            assert!(r.agents.iter().all(|a| a[2] == scenario.fixed_wing.altitude), "{name}: altitude at k = {}", r.k);
        }
        for w in records.windows(2) {
            for (a, b) in w[0].agents.iter().zip(&w[1].agents) {
                let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
                assert!((d - scenario.fixed_wing.speed * scenario.tracking.dt).abs() < 1e-9, "{name}: ground step {d}");
            }
        }
    }
}

#[test]
fn mixed_team_runs_to_the_end_with_coverage() {
    let (scenario, records) = run_file("mixed-team-slow-gossip.toml");
    assert_eq!(records.len(), scenario.steps);
    for r in &records {
        assert_eq!(r.coverage_violations, 0, "violation at k = {}", r.k);
        assert_eq!(r.targets_unassigned, 0);
    }
    // the fixed-wings (odd indices) fly at h-bar, the quadrotors descend
    let last = records.last().unwrap();
    for (i, a) in last.agents.iter().enumerate() {
        if i % 2 == 1 {
            assert_eq!(a[2], scenario.fixed_wing.altitude);
        } else {
            assert!(a[2] >= scenario.quadrotor.h_min - 1e-9);
        }
    }
}

#[test]
fn the_chapter_9_study_draws_the_fixed_wing_and_centralised_paths() {
    let scratch = tempfile::Builder::new().prefix("swarmtrack-chapter9-").tempdir().expect("scratch directory");
    let dir = scratch.path();
    let options = swarmtrack::studies::ExperimentOptions { steps: Some(6), seeds: Some(1), multi: None };
    let report = swarmtrack::studies::ExperimentKind::Chapter9.run(dir, &options).expect("study");
    let paths: Vec<_> = report.artifacts.iter().filter(|a| a.path.ends_with("paths.png")).collect();
    // nine fixed-wing runs and the three centralised quadrotor runs
    assert_eq!(paths.len(), 12, "{:?}", report.artifacts);
    for a in &paths {
        assert!(a.path.is_file(), "{} was written", a.path.display());
        assert!(a.reproduces.as_deref().is_some_and(|f| f.starts_with("Figure")), "{a:?}");
    }
    let title = |run: &str| {
        let svg = std::fs::read_to_string(dir.join(run).join("paths.svg")).expect("paths.svg");
        assert!(dir.join(run).join("replay.html").is_file(), "{run} has its replay page");
        svg
    };
    // the centralised baseline has no partition to draw
    let centralised = title("table-9-1-slow-quadrotor-centralised");
    assert!(centralised.contains("targets by closest agent") && !centralised.contains("over the final partition"));
    assert!(title("table-9-1-fast-fixedwing-gossip").contains("over the final partition"));
    let sync = paths.iter().find(|a| a.path.starts_with(dir.join("table-9-1-static-fixedwing-sync"))).expect("linked");
    assert_eq!(sync.reproduces.as_deref(), Some("Figures 9.4, 9.5 (fixed-wing panel)"));
}

#[test]
fn the_chapter_4_study_finds_table_4_1s_optimum_and_draws_figures_4_2_to_4_7() {
    let scratch = tempfile::Builder::new().prefix("swarmtrack-chapter4-").tempdir().expect("scratch directory");
    let dir = scratch.path();
    let options = swarmtrack::studies::ExperimentOptions { steps: None, seeds: Some(2), multi: None };
    let report = swarmtrack::studies::ExperimentKind::Chapter4.run(dir, &options).expect("study");
    let md = std::fs::read_to_string(dir.join("chapter_4.md")).expect("table");
    // seeds 1 and 2 start where one start per step finds the optimum:
    // each quadrotor above one group's centre at h_min, J-bar (2.8) = 3612
    for seed in [1, 2] {
        let row = md.lines().find(|l| l.starts_with(&format!("| 1 | {seed} |"))).expect("row");
        assert!(row.ends_with("| 3612.0 | yes |"), "{row}");
    }
    assert!(
        md.contains(
            "The optimum: each quadrotor above one group's centre at h_min = 10, at rest, J-bar (2.8) = 3612.0"
        )
    );
    assert!(report.summary.contains("descend to h_min (Figure 4.4): yes"), "{}", report.summary);
    let figures: Vec<&str> = report.artifacts.iter().filter_map(|a| a.reproduces.as_deref()).collect();
    for n in 2..=7 {
        assert!(figures.contains(&format!("Figure 4.{n}").as_str()), "Figure 4.{n} in {figures:?}");
    }
    for a in &report.artifacts {
        assert!(a.path.is_file(), "{} was written", a.path.display());
    }
}

#[test]
fn the_table_7_1_study_runs_problem_6_as_an_sdp_and_an_socp_to_the_same_plans() {
    let scratch = tempfile::Builder::new().prefix("swarmtrack-table71-").tempdir().expect("scratch directory");
    let dir = scratch.path();
    let options = swarmtrack::studies::ExperimentOptions { steps: Some(30), seeds: Some(1), multi: None };
    let report = swarmtrack::studies::ExperimentKind::Table71.run(dir, &options).expect("study");
    let md = std::fs::read_to_string(dir.join("table_7_1.md")).expect("table");
    assert!(report.summary.contains("(agree)"), "{}", report.summary);
    assert!(report.summary.contains("the cost falls, then settles (Figures 7.3, 7.4): stationary J-bar below the first step's in both formulations: yes"));
    for f in ["sdp", "socp"] {
        let row = md.lines().find(|l| l.starts_with(&format!("| {f} |"))).expect("row");
        // no coverage violation, nothing softened
        assert!(row.ends_with("| 0 | 0 |"), "{row}");
    }
    let figures: Vec<&str> = report.artifacts.iter().filter_map(|a| a.reproduces.as_deref()).collect();
    assert!(figures.contains(&"Figure 7.3") && figures.contains(&"Figure 7.4"), "{figures:?}");
}

#[test]
fn recorded_targets_come_and_go_and_every_present_one_has_a_region() {
    // SkillCorner's broadcast tracking: targets appear and vanish with the
    // camera; the partition never depends on who is present
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/recorded-skillcorner-quadrotor-gossip.toml");
    let scenario = Scenario::from_file(&path).expect("scenario loads");
    let mut sim = Simulation::new(&scenario).expect("world sets up");
    let w_max = sim.scenario.targets.params().w_max;
    assert!(w_max > 3.0 && w_max < 12.0, "auto W_max {w_max}");
    let ids = sim.replay.as_ref().expect("recorded").ids();
    let mut present = std::collections::BTreeSet::new();
    let mut seen_ids = std::collections::BTreeSet::new();
    while !sim.finished() {
        // who is there when the agents look (step() moves the targets on)
        let there = sim.targets.present.clone();
        let r = sim.step();
        let check = sim.partition.check();
        assert!(check.is_valid(1e-9), "k = {}: {check:?}", r.k);
        let m = r.targets_present.expect("recorded runs count the targets present");
        assert_eq!((r.targets.len(), r.target_ids.len(), r.assignment.len()), (m, m, m), "k = {}", r.k);
        assert_eq!(r.targets_unassigned, 0, "k = {}: a present target in no region", r.k);
        assert!(r.assignment.iter().all(|a| a.is_some()));
        assert!(r.target_ids.iter().all(|id| ids.contains(id)));
        for a in &sim.agents {
            assert!(a.observations().iter().all(|o| there[o.target]), "an absent target was seen");
        }
        present.insert(m);
        seen_ids.extend(r.target_ids.iter().cloned());
    }
    assert!(present.len() > 5, "the number of targets present hardly changed: {present:?}");
    assert!(seen_ids.len() > 15, "{} ids seen", seen_ids.len());
}

/// The least total `min(d, c)^p` of matching every point of `small` to a
/// distinct point of `large`: dynamic programming over the columns of
/// `large` and the subsets of `small` already matched (exact; exponential
/// in `small.len()`, so only for small sets; independent of the library's
/// Hungarian method, as is [`matched_cost_by_flow`]).
fn matched_cost(small: &[[f64; 2]], large: &[[f64; 2]], c: f64, p: f64) -> f64 {
    let n = small.len();
    let mut best = vec![f64::INFINITY; 1 << n];
    best[0] = 0.0;
    for b in large {
        let mut next = best.clone();
        for mask in 0..best.len() {
            if best[mask].is_infinite() {
                continue;
            }
            for (i, a) in small.iter().enumerate() {
                if mask & (1 << i) == 0 {
                    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt().min(c).powf(p);
                    let to = mask | (1 << i);
                    next[to] = next[to].min(best[mask] + d);
                }
            }
        }
        best = next;
    }
    best[(1 << n) - 1]
}

/// The same least total cost by a second, different exact method:
/// successive shortest augmenting paths (Bellman-Ford on the residual
/// graph) in the flow network source -> rows -> columns -> sink, one unit
/// per row. Polynomial, so every step can be checked.
fn matched_cost_by_flow(small: &[[f64; 2]], large: &[[f64; 2]], c: f64, p: f64) -> f64 {
    let (n, m) = (small.len(), large.len());
    let (source, sink) = (0, n + m + 1);
    // edges as (to, capacity, cost); edge e's reverse is e ^ 1
    let mut to = Vec::new();
    let mut cap = Vec::new();
    let mut cost = Vec::new();
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); n + m + 2];
    let mut add = |a: usize, b: usize, w: f64| {
        for (x, y, k, w) in [(a, b, 1, w), (b, a, 0, -w)] {
            out[x].push(to.len());
            to.push(y);
            cap.push(k);
            cost.push(w);
        }
    };
    for i in 0..n {
        add(source, 1 + i, 0.0);
        for (j, b) in large.iter().enumerate() {
            let a = small[i];
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt().min(c).powf(p);
            add(1 + i, 1 + n + j, d);
        }
    }
    for j in 0..m {
        add(1 + n + j, sink, 0.0);
    }
    let mut total = 0.0;
    for _ in 0..n {
        let mut dist = vec![f64::INFINITY; n + m + 2];
        let mut via = vec![usize::MAX; n + m + 2];
        dist[source] = 0.0;
        for _ in 0..n + m + 2 {
            let mut changed = false;
            for v in 0..n + m + 2 {
                if dist[v].is_infinite() {
                    continue;
                }
                for &e in &out[v] {
                    if cap[e] > 0 && dist[v] + cost[e] < dist[to[e]] - 1e-15 {
                        dist[to[e]] = dist[v] + cost[e];
                        via[to[e]] = e;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        let mut v = sink;
        while v != source {
            let e = via[v];
            cap[e] -= 1;
            cap[e ^ 1] += 1;
            v = to[e ^ 1];
        }
        total += dist[sink];
    }
    total
}

#[test]
fn ospa_and_gospa_recompute_from_the_trace_alone() {
    // recorded targets with noisy measurements and tracks; then a synthetic
    // run: the trace's estimates and targets give the same OSPA and GOSPA
    // as the run reported, by an independent computation
    let recorded = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/recorded-skillcorner-quadrotor-gossip.toml");
    let mut a = Scenario::from_file(&recorded).expect("scenario loads");
    a.steps = 150;
    a.sensing.noise = 0.5;
    a.estimation.mode = swarmtrack::sim::estimation::EstimationMode::Filtered;
    a.estimation.metrics = true;
    let mut b = Scenario::from_toml(swarmtrack::DEFAULT_SCENARIO).unwrap();
    b.steps = 30;
    b.targets.count = Some(12);
    b.sensing.noise = 0.3;
    b.estimation.metrics = true;
    b.estimation.ospa_order = 1.0;
    for s in [a, b] {
        let scratch = tempfile::Builder::new()
            .prefix(&format!("swarmtrack-gospa-{}-", s.name))
            .tempdir()
            .expect("scratch directory");
        let dir = scratch.path();
        swarmtrack::sim::run_to_dir(&s, dir).expect("runs");
        let (c, p) = (s.estimation.ospa_cutoff, s.estimation.ospa_order);
        let text = std::fs::read_to_string(dir.join("trace.jsonl")).expect("trace");
        let (mut checked, mut small_checked) = (0, 0);
        for line in text.lines() {
            let r: serde_json::Value = serde_json::from_str(line).expect("json");
            let point = |v: &serde_json::Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()];
            let truth: Vec<[f64; 2]> = r["targets"].as_array().unwrap().iter().map(point).collect();
            let est: Vec<[f64; 2]> = r["estimates"]
                .as_array()
                .map(|agents| {
                    agents.iter().flat_map(|a| a.as_array().unwrap().iter().map(|e| point(&e["position"]))).collect()
                })
                .unwrap_or_default();
            let (small, large) = if est.len() <= truth.len() { (&est, &truth) } else { (&truth, &est) };
            let (n, m) = (small.len() as f64, large.len() as f64);
            let matched = if large.is_empty() { 0.0 } else { matched_cost_by_flow(small, large, c, p) };
            if small.len() <= 14 {
                // and the subset programme where it is cheap: the two agree
                let dp = if large.is_empty() { 0.0 } else { matched_cost(small, large, c, p) };
                assert!((dp - matched).abs() <= 1e-9 * (1.0 + dp), "{dp} against {matched}");
                small_checked += 1;
            }
            let ospa = if large.is_empty() { 0.0 } else { ((matched + c.powf(p) * (m - n)) / m).powf(1.0 / p) };
            let gospa = (matched + 0.5 * c.powf(p) * (m - n)).powf(1.0 / p);
            let (got_ospa, got_gospa) = (r["ospa"].as_f64().unwrap(), r["gospa"].as_f64().unwrap());
            assert!((got_ospa - ospa).abs() <= 1e-9, "{} k = {}: OSPA {got_ospa} against {ospa}", s.name, r["k"]);
            assert!((got_gospa - gospa).abs() <= 1e-9, "{} k = {}: GOSPA {got_gospa} against {gospa}", s.name, r["k"]);
            checked += 1;
        }
        eprintln!(
            "{}: OSPA and GOSPA recomputed at {checked} of {} steps (the two matchings compared at {small_checked})",
            s.name, s.steps
        );
        assert_eq!(checked, s.steps, "{}", s.name);
        assert!(small_checked > s.steps / 2, "{}", s.name);
    }
}

#[test]
fn the_recorded_study_compares_windows_with_twins_and_prediction_with_raw() {
    let scratch = tempfile::Builder::new().prefix("swarmtrack-recorded-study-").tempdir().expect("scratch directory");
    let dir = scratch.path();
    let options = swarmtrack::studies::ExperimentOptions { steps: Some(40), seeds: None, multi: None };
    let report = swarmtrack::studies::ExperimentKind::Recorded.run(dir, &options).expect("study");
    let md = std::fs::read_to_string(dir.join("recorded.md")).expect("table");
    // six windows and the overall row, each against its twin
    let rows = md.lines().filter(|l| l.starts_with("| ") && l.contains(" / ")).count();
    assert!(rows >= 7, "{md}");
    assert!(md.lines().any(|l| l.starts_with("| all |")), "{md}");
    for xi in ["0", "0.05"] {
        let line = format!("prediction against raw planning on real motion, xi = {xi}: J-bar per target ");
        assert!(md.contains(&line) && md.contains("spread across windows"), "{md}");
    }
    assert!(md.contains("at a step with a breach of W_max"), "{md}");
    for a in &report.artifacts {
        assert!(a.path.is_file(), "{} was written", a.path.display());
    }
    assert!(report.artifacts.len() >= 7);
}
