//! 10,000 scenarios and 10,000 solve requests, each a valid one with one
//! field set to a random, often extreme or non-finite value, and 2,000
//! scenarios with several fields changed at once (seeded, so every run
//! tries the same cases): no panic anywhere, and every refusal names a
//! field that was changed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarmtrack::sim::{Scenario, Simulation};
use swarmtrack::track::request::parse_request;

const VALUES: [&str; 16] = [
    "nan", "inf", "-inf", "-1.0", "0", "0.0", "1e300", "-1e300", "1e-300", "2.5", "3", "-7", "\"text\"", "true",
    "1e20", "0.5",
];

/// `(section, key)`: `section` empty for top-level keys.
const SCENARIO_FIELDS: [(&str, &str); 59] = [
    ("", "steps"),
    ("", "seed"),
    ("", "algorithm"),
    ("", "threads"),
    ("area", "e_min"),
    ("area", "e_max"),
    ("area", "n_min"),
    ("area", "n_max"),
    ("tracking", "horizon"),
    ("tracking", "dt"),
    ("tracking", "rho"),
    ("tracking", "phi"),
    ("tracking", "worst_case"),
    ("quadrotor", "h_min"),
    ("quadrotor", "v_max"),
    ("quadrotor", "f_max"),
    ("fixed_wing", "speed"),
    ("fixed_wing", "u_max"),
    ("fixed_wing", "altitude"),
    ("sensing", "range"),
    ("sensing", "noise"),
    ("sensing", "noise_bound"),
    ("actuation", "noise"),
    ("actuation", "noise_bound"),
    ("agents", "count"),
    ("agents", "jitter"),
    ("agents", "placement_attempts"),
    ("targets", "count"),
    ("targets", "w_max"),
    ("targets", "velocity_std"),
    ("targets", "motion"),
    ("targets", "persistence"),
    ("solver", "formulation"),
    ("solver", "backend"),
    ("solver", "soft_penalty"),
    ("solver", "qp_facets"),
    ("solver.scp", "tau"),
    ("solver.scp", "alpha"),
    ("solver.scp", "i_max"),
    ("centralised", "starts"),
    ("centralised", "tau"),
    ("network", "p_loss"),
    ("network", "rounds_per_step"),
    ("collision", "enabled"),
    ("collision", "range"),
    ("collision", "climb_rate"),
    ("collision", "alert"),
    ("endurance", "enabled"),
    ("endurance", "flight_steps"),
    ("endurance", "turnaround_steps"),
    ("endurance", "stagger"),
    ("endurance", "max_away"),
    ("estimation", "mode"),
    ("estimation", "ospa_cutoff"),
    ("estimation", "ospa_order"),
    ("estimation", "margin_sigmas"),
    ("estimation", "acceleration_std"),
    ("estimation", "association"),
    ("estimation", "gate"),
];

fn scenario_text(section: &str, key: &str, value: &str, model: &str) -> String {
    scenario_with(&[(section, key, value.to_string())], model)
}

/// The base scenario with each `(section, key, value)` set in turn.
fn scenario_with(changes: &[(&str, &str, String)], model: &str) -> String {
    let mut sections: Vec<(&str, Vec<(String, String)>)> = vec![
        ("", vec![("steps".into(), "2".into()), ("algorithm".into(), "\"gossip\"".into())]),
        (
            "agents",
            vec![
                ("count".into(), "4".into()),
                ("model".into(), format!("\"{model}\"")),
                ("placement_attempts".into(), "200".into()),
            ],
        ),
        ("targets", vec![("count".into(), "12".into())]),
        ("sensing", vec![("range".into(), "60.0".into())]),
    ];
    for (section, key, value) in changes {
        match sections.iter_mut().find(|(s, _)| s == section) {
            Some((_, keys)) => match keys.iter_mut().find(|(k, _)| k == key) {
                Some(kv) => kv.1.clone_from(value),
                None => keys.push((key.to_string(), value.clone())),
            },
            None => sections.push((section, vec![(key.to_string(), value.clone())])),
        }
    }
    let mut text = String::new();
    for (s, keys) in &sections {
        if !s.is_empty() {
            text.push_str(&format!("[{s}]\n"));
        }
        for (k, v) in keys {
            text.push_str(&format!("{k} = {v}\n"));
        }
    }
    text
}

#[test]
fn ten_thousand_scenarios_never_panic_and_refusals_name_the_field() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut accepted, mut refused) = (0, 0);
    for case in 0..10_000 {
        let (section, key) = SCENARIO_FIELDS[rng.random_range(0..SCENARIO_FIELDS.len())];
        let value = VALUES[rng.random_range(0..VALUES.len())];
        let model = if case % 3 == 0 { "fixed_wing" } else { "quadrotor" };
        let text = scenario_text(section, key, value, model);
        let path = if section.is_empty() { key.to_string() } else { format!("{section}.{key}") };
        match Scenario::from_toml(&text) {
            Ok(s) => {
                accepted += 1;
                // accepted: the world sets up (or no start covers the
                // targets, the one set-up refusal) and steps
                if case % 10 == 0 {
                    match Simulation::new(&s) {
                        Ok(mut sim) => {
                            sim.step();
                        }
                        Err(e) => assert_eq!(e.field, "agents", "case {case}, {path} = {value}: {e}"),
                    }
                }
            }
            Err(e) => {
                refused += 1;
                // a value that breaks a rule across fields (a range that
                // does not reach the ground from the fixed-wing altitude)
                // may be reported at the other field of the rule
                let groups: [&[&str]; 3] = [
                    &["area.e_min", "area.e_max"],
                    &["area.n_min", "area.n_max"],
                    &["sensing.range", "fixed_wing.altitude"],
                ];
                let across =
                    groups.iter().any(|g| g.contains(&path.as_str()) && g.iter().any(|f| e.field.starts_with(f)));
                assert!(
                    e.field.starts_with(&path) || across,
                    "case {case}: {path} = {value} was refused naming `{}`: {}",
                    e.field,
                    e.message
                );
            }
        }
    }
    println!("{accepted} accepted, {refused} refused");
    assert!(accepted > 1000 && refused > 1000);
}

/// Values a field takes beside [`VALUES`]: the names of its choices, or
/// ordinary numbers, so that several changed fields meet in a scenario
/// that runs.
fn meaningful(section: &str, key: &str) -> &'static [&'static str] {
    match (section, key) {
        ("", "algorithm") => &["\"gossip\"", "\"sync\"", "\"lloyd\"", "\"centralised\""],
        ("", "steps") => &["2", "3"],
        ("targets", "motion") => &["\"static\"", "\"random_walk\"", "\"persistent\""],
        ("estimation", "mode") => &["\"raw\"", "\"filtered\"", "\"predicted\""],
        ("estimation", "association") => &["\"identity\"", "\"nearest\"", "\"global\""],
        ("collision", "enabled") | ("endurance", "enabled") | ("endurance", "stagger") => &["true", "false"],
        ("solver", "formulation") => &["\"socp\"", "\"sdp\"", "\"qp\""],
        ("solver", "backend") => &["\"clarabel\"", "\"osqp\"", "\"dense_qp\""],
        _ => &["1", "0.9", "10", "0.05"],
    }
}

/// Several fields changed at once (two to five, half of them to a
/// meaningful value): the rules across fields meet values they were not
/// written against. Every accepted scenario runs to its end without a
/// panic; every refusal names one of the changed fields (or `agents`, when
/// no start covers the targets).
#[test]
fn scenarios_with_several_changed_fields_run_or_are_refused_naming_one() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut ran, mut refused) = (0, 0);
    for case in 0..2_000 {
        let changes: Vec<(&str, &str, String)> = (0..rng.random_range(2..=5))
            .map(|_| {
                let (section, key) = SCENARIO_FIELDS[rng.random_range(0..SCENARIO_FIELDS.len())];
                let choices = meaningful(section, key);
                let value = if rng.random_bool(0.5) {
                    choices[rng.random_range(0..choices.len())]
                } else {
                    VALUES[rng.random_range(0..VALUES.len())]
                };
                (section, key, value.to_string())
            })
            .collect();
        let model = if case % 3 == 0 { "fixed_wing" } else { "quadrotor" };
        let text = scenario_with(&changes, model);
        let paths: Vec<String> =
            changes.iter().map(|(s, k, _)| if s.is_empty() { k.to_string() } else { format!("{s}.{k}") }).collect();
        let named = |field: &str| {
            // a rule across fields may name its other field
            let partners = [("area.e_", "area.e_"), ("area.n_", "area.n_"), ("fixed_wing.altitude", "sensing.range")];
            paths.iter().any(|p| {
                field.starts_with(p.as_str())
                    || partners.iter().any(|(a, b)| {
                        (p.starts_with(a) && field.starts_with(b)) || (p.starts_with(b) && field.starts_with(a))
                    })
            })
        };
        match Scenario::from_toml(&text) {
            Ok(s) => match Simulation::new(&s) {
                Ok(mut sim) => {
                    while !sim.finished() {
                        sim.step();
                    }
                    ran += 1;
                }
                Err(e) => assert_eq!(e.field, "agents", "case {case}:\n{text}{e}"),
            },
            Err(e) => {
                refused += 1;
                assert!(named(&e.field), "case {case}: refused naming `{}` ({}):\n{text}", e.field, e.message);
            }
        }
    }
    println!("{ran} ran to the end, {refused} refused");
    assert!(ran > 200 && refused > 200);
}

const REQUEST_FIELDS: [&str; 15] = [
    "horizon",
    "dt",
    "rho",
    "phi",
    "w_max",
    "worst_case",
    "range",
    "quadrotor.h_min",
    "quadrotor.v_max",
    "quadrotor.f_max",
    "state.position",
    "state.velocity",
    "targets",
    "formulation",
    "prune",
];

#[test]
fn ten_thousand_solve_requests_never_panic_and_refusals_name_the_field() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut accepted, mut refused) = (0, 0);
    for case in 0..10_000 {
        let field = REQUEST_FIELDS[rng.random_range(0..REQUEST_FIELDS.len())];
        let value = VALUES[rng.random_range(0..VALUES.len())];
        // JSON has no nan or inf: written as numbers they are syntax
        // errors of the field; as strings, type errors of the field
        let value = match value {
            "nan" | "inf" | "-inf" if case % 2 == 0 => format!("\"{value}\""),
            v => v.to_string(),
        };
        let mut obj = serde_json::json!({
            "w_max": 1.0, "range": 50.0,
            "state": {"position": [50.0, 50.0, 15.0], "velocity": [0.5, -0.3, 0.0]},
            "targets": [[40.0, 52.0], [61.0, 47.0], [55.0, 58.0]]
        });
        let mut text = obj.to_string();
        let parsed: Result<serde_json::Value, _> = serde_json::from_str(&value);
        match parsed {
            Ok(v) => {
                let mut slot = &mut obj;
                let parts: Vec<&str> = field.split('.').collect();
                for p in &parts[..parts.len() - 1] {
                    slot = &mut slot[*p];
                }
                let last = parts[parts.len() - 1];
                // arrays get the value as one of their entries
                let v = match (field, &v) {
                    ("state.position" | "state.velocity", serde_json::Value::Number(_)) => {
                        serde_json::json!([50.0, v, 15.0])
                    }
                    ("targets", serde_json::Value::Number(_)) => serde_json::json!([[40.0, 52.0], [v, 47.0]]),
                    _ => v,
                };
                slot[last] = v;
                text = obj.to_string();
            }
            Err(_) => {
                // not JSON (nan, inf): splice the bare token in place of the field's value
                let key = field.split('.').next_back().unwrap_or(field);
                text = text.replacen(&format!("\"{key}\":"), &format!("\"{key}\":{value},\"_{key}\":"), 1);
            }
        }
        match parse_request(&text) {
            Ok(req) => {
                accepted += 1;
                let (_, resp) = req.solve().unwrap_or_else(|e| {
                    panic!("case {case}: {field} = {value}: a parsed request failed to solve: {e}")
                });
                assert!(["solved", "softened", "failed"].contains(&resp.status.as_str()));
            }
            Err(e) => {
                refused += 1;
                let top = field.split('.').next().unwrap_or(field);
                // a bare nan/inf token is a JSON syntax error where it
                // stands: the parser names the position, not the field
                let syntax = e.field == "request" || e.message.contains("line 1");
                assert!(
                    e.field.starts_with(top) || (syntax && parsed_is_token(&value)),
                    "case {case}: {field} = {value} was refused naming `{}`: {}",
                    e.field,
                    e.message
                );
            }
        }
    }
    println!("{accepted} accepted, {refused} refused");
    assert!(accepted > 1000 && refused > 1000);
}

fn parsed_is_token(v: &str) -> bool {
    matches!(v, "nan" | "inf" | "-inf")
}

/// Random event lists (departures, arrivals, swaps at random steps, some
/// naming unknown agents, some emptying the team) on a 3-agent team: each
/// is refused naming the event's field, or runs with the partition valid at
/// every step and departed agents holding nothing.
#[test]
fn random_event_lists_are_refused_at_load_or_keep_the_partition_valid() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let kinds = ["depart", "arrive", "swap_regions", "vanish"];
    let algorithms = ["sync", "gossip", "lloyd"];
    let (mut accepted, mut refused) = (0, 0);
    for case in 0..2_000 {
        let mut text = format!(
            "steps = 4\nalgorithm = \"{}\"\n[agents]\ncount = 3\nmodel = \"{}\"\n[targets]\ncount = 15\n\
             [sensing]\nrange = 120.0\n[collision]\nenabled = {}\n",
            algorithms[case % 3],
            if case % 4 == 0 { "fixed_wing" } else { "quadrotor" },
            case % 2 == 0
        );
        // mostly events valid for the team as replayed so far, some junk
        let mut team = [true; 3];
        let mut step = 0;
        for _ in 0..rng.random_range(1..=4) {
            step += rng.random_range(0..2);
            let junk = rng.random_bool(0.25);
            let away: Vec<usize> = (0..3).filter(|&i| !team[i]).collect();
            let here: Vec<usize> = (0..3).filter(|&i| team[i]).collect();
            let (kind, agent, with) = if junk {
                (
                    kinds[rng.random_range(0..kinds.len())],
                    rng.random_range(0..4),
                    rng.random_bool(0.5).then(|| rng.random_range(0..4)),
                )
            } else if !away.is_empty() && rng.random_bool(0.5) {
                let a = away[rng.random_range(0..away.len())];
                team[a] = true;
                ("arrive", a, None)
            } else if here.len() > 1 && rng.random_bool(0.7) {
                let a = here[rng.random_range(0..here.len())];
                team[a] = false;
                ("depart", a, None)
            } else {
                ("swap_regions", here[0], here.get(1).copied().or(Some(here[0])))
            };
            text.push_str(&format!("[[events]]\nstep = {}\nkind = \"{kind}\"\nagent = {agent}\n", step.min(4)));
            if let Some(w) = with {
                text.push_str(&format!("with = {w}\n"));
            }
            if kind == "arrive" && rng.random_bool(0.3) {
                let v = VALUES[rng.random_range(0..VALUES.len())];
                text.push_str(&format!("position = [{v}, 50.0, 12.0]\n"));
            }
        }
        match Scenario::from_toml(&text) {
            Err(e) => {
                refused += 1;
                assert!(e.field.starts_with("events"), "case {case}: refused naming `{}`: {e}\n{text}", e.field);
            }
            Ok(s) => {
                accepted += 1;
                let mut sim = match Simulation::new(&s) {
                    Ok(sim) => sim,
                    Err(e) => {
                        assert_eq!(e.field, "agents", "case {case}: {e}");
                        continue;
                    }
                };
                while !sim.finished() {
                    let r = sim.step();
                    assert_eq!(r.targets_unassigned, 0, "case {case}, k = {}:\n{text}", r.k);
                    let c = sim.partition.cover_check();
                    assert!(c.gap <= 1e-9, "case {case}, k = {}: gap {}\n{text}", r.k, c.gap);
                    for (i, on) in sim.active.iter().enumerate() {
                        assert!(
                            *on || sim.partition.regions[i].is_empty(),
                            "case {case}: agent {i} away but holds area"
                        );
                        assert!(!*on || !sim.partition.regions[i].is_empty(), "case {case}: agent {i} holds nothing");
                    }
                    assert!(sim.team_size() >= 1);
                }
            }
        }
    }
    println!("{accepted} accepted, {refused} refused");
    assert!(accepted > 100 && refused > 100, "{accepted} accepted, {refused} refused");
}
