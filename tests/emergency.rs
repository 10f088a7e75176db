//! Emergency manoeuvres in closed loop (Section 8.4): collision avoidance
//! (Algorithm 6) keeps two crossing agents R_CA apart and brings a
//! fixed-wing back to h-bar; departures and arrivals (Algorithms 7 and 8)
//! keep the partition valid under every assignment algorithm, lossy gossip
//! included.

use swarmtrack::sim::{Scenario, Simulation, StepRecord, TraceEventCause, TraceEventKind};

fn scenario(name: &str) -> Scenario {
    Scenario::from_file(std::path::Path::new(&format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"))))
        .expect("scenario")
}

fn records(s: &Scenario) -> (Simulation, Vec<StepRecord>) {
    let mut sim = Simulation::new(s).expect("set up");
    let mut out = Vec::new();
    while !sim.finished() {
        out.push(sim.step());
    }
    (sim, out)
}

fn min_sep(rs: &[StepRecord]) -> f64 {
    rs.iter().filter_map(|r| r.min_separation).fold(f64::INFINITY, f64::min)
}

/// Two agents crossing: with Algorithm 6 the 3-D separation stays at or
/// above R_CA from the manoeuvre's start on, without it it does not.
fn check_crossing(mut s: Scenario, fixed_wing: bool) {
    let r_ca = s.collision.range;
    let (_, with) = records(&s);
    let start = with.iter().position(|r| !r.avoiding.is_empty()).expect("a manoeuvre starts");
    assert!(start >= s.events[0].step, "no conflict before the swap");
    let after = min_sep(&with[start..]);
    assert!(after >= r_ca, "separation {after} below R_CA = {r_ca}");
    assert_eq!(with.iter().map(|r| r.coverage_violations).sum::<usize>(), 0);
    s.collision.enabled = false;
    let (_, without) = records(&s);
    assert!(min_sep(&without) < r_ca, "the crossing needs the manoeuvre: {}", min_sep(&without));
    if fixed_wing {
        let climber = with[start].avoiding[0][0];
        let h_bar = s.fixed_wing.altitude;
        let separated = start + with[start..].iter().position(|r| r.avoiding.is_empty()).expect("separated");
        let back = with[separated..]
            .iter()
            .position(|r| (r.agents[climber][2] - h_bar).abs() <= 1e-9 * h_bar)
            .expect("back at h-bar");
        assert!(back <= 20, "back at h-bar after {back} steps");
        // the climber rose by R_CA over the other, which held h-bar
        let peak = with.iter().map(|r| r.agents[climber][2]).fold(0.0, f64::max);
        assert!((peak - (h_bar + r_ca)).abs() < 1e-9, "peak {peak}");
        let other = 1 - climber;
        assert!(with.iter().all(|r| r.agents[other][2] == h_bar));
    }
}

#[test]
fn crossing_fixed_wings_keep_r_ca_and_return_to_h_bar() {
    for seed in [1, 2] {
        let mut s = scenario("emergency-collision-fixedwing-gossip");
        s.seed = seed;
        check_crossing(s, true);
    }
}

#[test]
fn crossing_quadrotors_keep_r_ca() {
    let mut s = scenario("emergency-collision-fixedwing-gossip");
    s.agents.model = swarmtrack::sim::scenario::Vehicle::Quadrotor;
    s.agents.headings = None;
    check_crossing(s, false);
}

fn check_team(rs: &[StepRecord], sim: &Simulation) {
    for r in rs {
        assert_eq!(r.targets_unassigned, 0, "k = {}", r.k);
        assert_eq!(r.coverage_violations, 0, "k = {}", r.k);
    }
    let c = sim.partition.check();
    let absent = sim.active.iter().filter(|a| !**a).count();
    assert!(c.area_error < 1e-9 && c.max_overlap < 1e-9 && c.empty_regions == absent, "{c:?}");
}

#[test]
fn refuelling_keeps_a_valid_partition_and_the_cost_recovers() {
    let s = scenario("emergency-refuelling-quadrotor-gossip");
    let mut sim = Simulation::new(&s).expect("set up");
    let mut rs = Vec::new();
    while !sim.finished() {
        let r = sim.step();
        // every step: regions cover Q without overlap; the one away holds none
        let c = sim.partition.check();
        let away = usize::from(r.k >= 40 && r.k < 70);
        assert!(c.area_error < 1e-9 && c.max_overlap < 1e-9 && c.empty_regions == away, "k = {}: {c:?}", r.k);
        assert_eq!(r.is_active(2), away == 0, "k = {}", r.k);
        assert_eq!(r.targets_unassigned, 0);
        assert!(r.charge.is_empty(), "no endurance model, no charges in the trace");
        rs.push(r);
    }
    assert!(rs[40].events[0].is(TraceEventKind::Depart, 2), "{:?}", rs[40].events);
    assert!(rs[70].events[0].is(TraceEventKind::Arrive, 2), "{:?}", rs[70].events);
    check_team(&rs, &sim);
    let before: f64 = rs[20..40].iter().map(|r| r.cost).sum::<f64>() / 20.0;
    assert!(rs[45].cost > 1.2 * before, "two agents track worse: {} vs {before}", rs[45].cost);
    let back = rs[70..].iter().position(|r| (r.cost / before - 1.0).abs() <= 0.1).expect("recovers");
    assert!(back <= 30, "recovered {back} steps after the return");
}

/// Departures and arrivals under sync, central Lloyd and lossy, delayed
/// gossip, with fixed-wings and quadrotors: no target ever falls in no
/// region, and a departed agent holds nothing.
#[test]
fn departures_and_arrivals_under_every_algorithm() {
    let events = "[[events]]\nstep = 5\nkind = \"depart\"\nagent = 1\n\
                  [[events]]\nstep = 9\nkind = \"depart\"\nagent = 3\n\
                  [[events]]\nstep = 14\nkind = \"arrive\"\nagent = 1\nposition = [5.0, 5.0, 15.0]\n\
                  [[events]]\nstep = 14\nkind = \"depart\"\nagent = 0\n\
                  [[events]]\nstep = 20\nkind = \"arrive\"\nagent = 3\n\
                  [[events]]\nstep = 22\nkind = \"swap_regions\"\nagent = 2\nwith = 4\n";
    let setups = [
        ("sync", "quadrotor", ""),
        ("lloyd", "quadrotor", ""),
        ("gossip", "quadrotor", "[network]\nkind = \"lossy_delayed\"\np_loss = 0.3\ndelay = 1\n"),
        ("gossip", "fixed_wing", "[network]\nkind = \"lossy\"\np_loss = 0.3\n"),
        ("sync", "fixed_wing", ""),
    ];
    for (algorithm, model, network) in setups {
        let text = format!(
            "steps = 30\nalgorithm = \"{algorithm}\"\n[agents]\ncount = 5\nmodel = \"{model}\"\n[sensing]\n\
             range = 120.0\n[targets]\ncount = 60\nw_max = 1.0\n[collision]\nenabled = true\n{network}{events}"
        );
        let s = Scenario::from_toml(&text).expect("valid");
        let mut sim = Simulation::new(&s).expect("set up");
        while !sim.finished() {
            let r = sim.step();
            assert_eq!(r.targets_unassigned, 0, "{algorithm}/{model} k = {}", r.k);
            let c = sim.partition.cover_check();
            assert!(c.gap < 1e-9, "{algorithm}/{model} k = {}: {c:?}", r.k);
            for (i, on) in sim.active.iter().enumerate() {
                assert_eq!(!*on, sim.partition.regions[i].is_empty(), "{algorithm}/{model} k = {}: agent {i}", r.k);
            }
            let expected = match r.k {
                0..=4 => 5,
                5..=8 => 4,
                9..=19 => 3,
                _ => 4,
            };
            assert_eq!(sim.team_size(), expected, "{algorithm}/{model} k = {}: {:?}", r.k, r.events);
        }
    }
}

/// The endurance model against an independent replay of its rule: an
/// agent leaves at the start of the step after its charge runs out, comes
/// back `turnaround` steps later with a full charge, and the last agent in
/// the team never leaves. Every step the partition is valid and every
/// target is in a region of an agent in the team.
#[test]
fn flight_time_triggers_departures_and_arrivals() {
    let (flight, turnaround, n) = (9, 4, 4);
    for (stagger, model, max_away) in [
        (true, "quadrotor", None),
        (false, "quadrotor", None),
        (true, "fixed_wing", None),
        (false, "quadrotor", Some(1)),
        (true, "fixed_wing", Some(1)),
    ] {
        let mut text = format!(
            "steps = 40\nalgorithm = \"gossip\"\n[agents]\ncount = {n}\nmodel = \"{model}\"\n[sensing]\nrange = 120.0\n\
             [targets]\ncount = 60\nw_max = 1.0\n[collision]\nenabled = true\n\
             [endurance]\nenabled = true\nflight_steps = {flight}\nturnaround_steps = {turnaround}\nstagger = {stagger}\n"
        );
        if let Some(m) = max_away {
            text.push_str(&format!("max_away = {m}\n"));
        }
        let s = Scenario::from_toml(&text).expect("valid");
        let mut sim = Simulation::new(&s).expect("set up");
        // the replay: charge left and the step each absent agent is due back
        let mut charge: Vec<usize> = (0..n).map(|i| s.endurance.initial_charge(i, n)).collect();
        let mut back: Vec<Option<usize>> = vec![None; n];
        let (mut departures, mut arrivals, mut stayed) = (0, 0, 0);
        while !sim.finished() {
            let k = sim.k;
            for j in 0..n {
                if back[j].is_some_and(|b| b <= k) {
                    back[j] = None;
                    charge[j] = flight;
                    arrivals += 1;
                }
            }
            for j in 0..n {
                let team = back.iter().filter(|b| b.is_none()).count();
                if back[j].is_none() && charge[j] == 0 {
                    if team > 1 && max_away.is_none_or(|m| n - team < m) {
                        back[j] = Some(k + turnaround);
                        departures += 1;
                    } else {
                        stayed += 1;
                    }
                }
            }
            for j in 0..n {
                if back[j].is_none() {
                    charge[j] = charge[j].saturating_sub(1);
                }
            }
            let r = sim.step();
            assert_eq!(
                r.charge, charge,
                "{model} stagger = {stagger} max_away = {max_away:?}, k = {k}: the trace's charges"
            );
            let expected: Vec<bool> = back.iter().map(|b| b.is_none()).collect();
            assert_eq!(
                sim.active, expected,
                "{model} stagger = {stagger} max_away = {max_away:?}, k = {k}: {:?}",
                r.events
            );
            assert!(sim.team_size() >= 1);
            assert!(max_away.is_none_or(|m| n - sim.team_size() <= m), "k = {k}: more than {max_away:?} away");
            assert_eq!(r.targets_unassigned, 0, "k = {k}");
            let c = sim.partition.check();
            let absent = expected.iter().filter(|a| !**a).count();
            assert!(c.area_error < 1e-9 && c.max_overlap < 1e-9 && c.empty_regions == absent, "k = {k}: {c:?}");
        }
        assert!(
            departures >= n && arrivals >= n,
            "{model} stagger = {stagger}: {departures} departures, {arrivals} arrivals"
        );
        // without a stagger the whole team runs out at once and the last
        // agent in it has to stay on; with the rotation limited some wait
        // their turn
        assert_eq!(stayed > 0, !stagger || max_away.is_some(), "{model} stagger = {stagger}: {stayed} steps stayed");
    }
}

#[test]
fn the_endurance_scenario_staggers_its_departures() {
    // five agents with 40-step charges, staggered: agent i first leaves at
    // k = ceil(40 (i + 1) / 5) = 8 (i + 1) and is back 15 steps later
    let mut s = scenario("emergency-endurance-quadrotor-gossip");
    s.steps = 50;
    let (sim, rs) = records(&s);
    for (i, k) in [(0, 8), (1, 16), (2, 24), (3, 32), (4, 40)] {
        assert!(
            rs[k]
                .events
                .iter()
                .any(|e| e.is(TraceEventKind::Depart, i) && e.cause == Some(TraceEventCause::OutOfCharge)),
            "k = {k}: {:?}",
            rs[k].events
        );
        assert!(!rs[k].is_active(i) && rs[k - 1].is_active(i), "agent {i} at k = {k}");
        if k + 15 < 50 {
            let back = &rs[k + 15];
            assert!(
                back.events
                    .iter()
                    .any(|e| e.is(TraceEventKind::Arrive, i) && e.cause == Some(TraceEventCause::Refuelled)),
                "{:?}",
                back.events
            );
        }
    }
    check_team(&rs, &sim);
}

#[test]
fn the_figures_mark_an_agent_that_is_away() {
    // agent 2 departs at k = 40 and is still away at the end: paths.svg
    // labels it "2 away", the replay page's last frame says so
    let mut s = scenario("emergency-refuelling-quadrotor-gossip");
    s.steps = 50;
    s.events.retain(|e| e.step < 50);
    let scratch = tempfile::Builder::new().prefix("swarmtrack-away-").tempdir().expect("scratch directory");
    let dir = scratch.path();
    let (_, files) = swarmtrack::sim::run_to_dir(&s, dir).expect("run");
    let svg = std::fs::read_to_string(&files.paths_plot).expect("paths.svg");
    assert!(svg.contains("2 away"), "paths.svg marks agent 2");
    assert!(!svg.contains("1 away") && !svg.contains("0 away"));
    let page = std::fs::read_to_string(swarmtrack::sim::write_replay(dir).expect("replay")).expect("replay.html");
    let last = page.rfind("\"away\":").expect("frames carry away");
    assert!(page[last..].starts_with("\"away\":[false,false,true]"), "{}", &page[last..last + 40]);
    let first = page.find("\"away\":").expect("frames carry away");
    assert!(page[first..].starts_with("\"away\":[false,false,false]") || page[first..].starts_with("\"away\":[]"));
}

#[test]
fn the_endurance_study_compares_the_rotations_with_a_team_that_stays() {
    let scratch = tempfile::Builder::new().prefix("swarmtrack-endurance-").tempdir().expect("scratch directory");
    let dir = scratch.path();
    let options = swarmtrack::studies::ExperimentOptions { steps: Some(60), seeds: Some(2), multi: None };
    let report = swarmtrack::studies::ExperimentKind::Endurance.run(dir, &options).expect("study");
    let md = std::fs::read_to_string(dir.join("endurance.md")).expect("table");
    let rows: Vec<Vec<&str>> = md
        .lines()
        .filter(|l| l.starts_with("| no refuelling") || l.starts_with("| staggered") || l.starts_with("| all at once"))
        .map(|l| l.split('|').map(str::trim).collect())
        .collect();
    assert_eq!(rows.len(), 4, "{md}");
    // cells after the leading empty one: variant, mean cost, against, peak,
    // mean team, smallest team (6), departures, overdue, valid partition,
    // targets in no region, coverage violations (11)
    assert_eq!((rows[0][6], rows[0][7], rows[0][8]), ("5", "0", "0"), "no refuelling keeps the team: {md}");
    assert!(rows[1][7].parse::<usize>().unwrap() > 0, "staggered agents depart: {md}");
    assert_eq!(rows[1][8], "0", "a staggered rotation is never overdue: {md}");
    assert_eq!(rows[2][6], "1", "all at once: the last agent stays alone: {md}");
    assert!(rows[2][8].parse::<usize>().unwrap() > 0, "{md}");
    // max_away = 1: never more than one away, so the team keeps four of five
    assert_eq!(rows[3][1], "all at once, one away at a time", "{md}");
    assert_eq!(rows[3][6], "4", "one away at a time: {md}");
    assert!(rows[3][7].parse::<usize>().unwrap() > 0, "the rotation still runs: {md}");
    for r in &rows {
        assert_eq!(r[9], "120/120", "{md}");
        assert_eq!((r[10], r[11]), ("0", "0"), "{md}");
    }
    // refuelling costs: fewer agents track
    let cost = |r: &Vec<&str>| r[2].parse::<f64>().unwrap();
    assert!(cost(&rows[1]) > cost(&rows[0]) && cost(&rows[2]) > cost(&rows[0]), "{md}");
    assert!(report.summary.contains("valid") && report.summary.contains("coverage violations over all runs: 0"));
}

#[test]
fn the_sensing_noise_study_splits_the_cost_between_the_layers() {
    let scratch = tempfile::Builder::new().prefix("swarmtrack-sensing-split-").tempdir().expect("scratch directory");
    let dir = scratch.path();
    let options = swarmtrack::studies::ExperimentOptions { steps: Some(16), seeds: Some(1), multi: None };
    swarmtrack::studies::ExperimentKind::SensingNoise.run(dir, &options).expect("study");
    let md = std::fs::read_to_string(dir.join("sensing_noise.md")).expect("table");
    let section = |heading: &str| {
        let after = md.split(heading).nth(1).unwrap_or_else(|| panic!("{heading}: {md}"));
        after.split("\n## ").next().unwrap_or(after).to_string()
    };
    let split = section("## Where the cost goes");
    // cells: xi, owner term, altitude, off centroid, RMS off, about centroid, in no region,
    // off their owner's plan, in another's plan; each part "value (change)"
    let value = |cell: &str| cell.split_whitespace().next().unwrap().parse::<f64>().unwrap();
    // the body of the first table in `text`: the rows after its rule
    let rows_of = |text: &str| -> Vec<Vec<String>> {
        text.lines()
            .skip_while(|l| !l.starts_with("| ---"))
            .skip(1)
            .take_while(|l| l.starts_with("| "))
            .map(|l| l.split('|').map(str::trim).filter(|c| !c.is_empty()).map(String::from).collect())
            .collect()
    };
    let rows = rows_of(&split);
    assert_eq!(rows.len(), 6, "{split}");
    for r in &rows {
        let parts = value(&r[2]) + value(&r[3]) + value(&r[5]);
        assert!((value(&r[1]) - parts).abs() <= 2.0, "the parts add up to the owner term: {r:?}");
        assert!(value(&r[2]) >= 100.0 * 100.0, "a hundred targets under agents at h >= 10: {r:?}");
    }
    let off = |row: &Vec<String>| value(&row[4]);
    assert!(off(&rows[5]) > off(&rows[0]) + 1.0, "xi = 5 throws the agents off their targets' centroid: {split}");
    // without noise every agent plans on exactly the targets its region
    // holds; with it, measurements across borders move targets between plans
    assert_eq!((rows[0][7].as_str(), rows[0][8].as_str()), ("0.00", "0.00"), "{split}");
    assert!(value(&rows[5][7]) > 1.0 && value(&rows[5][8]) > 1.0, "{split}");
    assert!(split.contains("At xi = 1 the owner distance term is"), "{split}");
    // the same levels with (2.15) as printed: identical without noise (the
    // disc and Q hold an exact measurement), more problems softened at xi = 5
    let printed = section("## (2.15) as printed");
    let rows = rows_of(&printed);
    assert_eq!(rows.len(), 6, "{printed}");
    assert_eq!(rows[0][1], rows[0][2], "clipping moves no exact measurement: {printed}");
    assert_eq!(rows[0][5], "+0.0 %", "{printed}");
    // "softened of problems": `value` reads the count
    assert!(value(&rows[5][2]) > value(&rows[5][1]), "raw measurements beyond the range: {printed}");
    assert!(md.contains("every TP feasible at every xi (the thesis): with (2.15) as printed"), "{md}");
    // xi = 1 at other bounds of the bounded Gaussian: b = 3 is the default
    // (the main table's xi = 1 row), a bound of half a deviation costs less
    // than none in effect
    let main = rows_of(md.split("## Where the cost goes").next().unwrap());
    let at_one = main.iter().find(|r| r[0] == "1").expect("xi = 1 in the main table");
    let bounds = section("## The bound of the bounded Gaussian at xi = 1");
    let rows = rows_of(&bounds);
    let b: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(b, ["0.5", "1", "2", "3", "10"], "{bounds}");
    assert_eq!(rows[3][1], at_one[1], "b = 3 is the default: {bounds}");
    assert!(value(&rows[0][1]) < value(&rows[4][1]), "{bounds}");
}
