//! The closed loop as an environment: the baseline policy is the run, the
//! rewards are the shares of J (2.7), bad actions are refused by name.

use swarmtrack_sim::{EnvOptions, Environment, Simulation, library};

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn environment_baseline_is_the_run() {
    for name in ["table-9-1-slow-quadrotor-sync", "table-9-1-slow-fixedwing-gossip"] {
        let mut s = library::scenario(name).unwrap();
        s.steps = 40;
        let mut sim = Simulation::new(&s).unwrap();
        let mut env = Environment::new(&s, EnvOptions::default()).unwrap();
        let mut steps = 0;
        while !env.done() {
            let actions = env.baseline_actions().unwrap();
            let t = env.step(&actions).unwrap();
            let r = sim.step();
            assert_eq!(t.record.cost_single_step, r.cost_single_step, "{name} step {}", r.k);
            assert_eq!(t.record.agents, r.agents, "{name} step {}", r.k);
            assert_eq!(t.record.energy, r.energy, "{name} step {}", r.k);
            let total: f64 = t.shares.iter().sum();
            assert!(relative(total, r.cost_single_step) < 1e-12, "{name}: {total} vs {}", r.cost_single_step);
            let uncovered: usize = t.uncovered.iter().sum();
            assert_eq!(uncovered, r.coverage_violations);
            let penalty = EnvOptions::default().uncovered_penalty;
            let reward: f64 = t.rewards.iter().sum();
            assert!(relative(-reward, total + penalty * uncovered as f64) < 1e-12);
            steps += 1;
        }
        assert_eq!(steps, 40);
        assert!(sim.finished());
    }
}

#[test]
fn observations_have_their_shapes_and_hold_what_the_agents_sense() {
    let s = library::scenario("table-9-1-slow-quadrotor-gossip").unwrap();
    let opts = EnvOptions { max_targets: Some(5), horizon: Some(3), ..EnvOptions::default() };
    let env = Environment::new(&s, opts).unwrap();
    let n = env.agents();
    let o = env.observations();
    assert_eq!(o.state.len(), n * 6);
    assert_eq!(o.centroid.len(), n * 2);
    assert_eq!(o.targets.len(), n * 5 * 2);
    assert_eq!(o.mask.len(), n * 5);
    assert_eq!(o.active, vec![1; n]);
    for (i, a) in env.simulation().agents.iter().enumerate() {
        let p = a.state.position();
        assert_eq!(&o.state[6 * i..6 * i + 3], &[p.x, p.y, p.z]);
        let rows = o.mask[5 * i..5 * i + 5].iter().filter(|m| **m == 1).count();
        assert_eq!(rows, a.observations().len().min(5));
        // the rows kept are the nearest measurements
        let mut d: Vec<f64> =
            a.observations().iter().map(|ob| (ob.position.x - p.x).powi(2) + (ob.position.y - p.y).powi(2)).collect();
        d.sort_by(f64::total_cmp);
        for r in 0..rows {
            let (x, y) = (o.targets[(5 * i + r) * 2], o.targets[(5 * i + r) * 2 + 1]);
            let dr = (x - p.x).powi(2) + (y - p.y).powi(2);
            assert!(dr <= d[rows - 1] + 1e-9);
        }
    }
}

#[test]
fn bad_actions_and_options_name_their_field_and_change_nothing() {
    let s = library::scenario("table-9-1-slow-quadrotor-gossip").unwrap();
    let mut env = Environment::new(&s, EnvOptions { horizon: Some(2), ..EnvOptions::default() }).unwrap();
    let n = env.agents();
    assert_eq!(env.step(&vec![0.0; 3 * n - 1]).unwrap_err().field, "actions");
    let mut nan = vec![0.0; 3 * n];
    nan[4] = f64::NAN;
    assert_eq!(env.step(&nan).unwrap_err().field, "actions");
    assert_eq!(env.step_index(), 0);
    // a too large input is clipped to f_max, as the actuators clip it
    let f_max = env.action_bounds()[0];
    let mut twin = Environment::new(&s, EnvOptions { horizon: Some(2), ..EnvOptions::default() }).unwrap();
    let t = env.step(&vec![1e6; 3 * n]).unwrap();
    let u = twin.step(&vec![f_max; 3 * n]).unwrap();
    assert!(!t.done);
    assert_eq!(t.record.cost_single_step, u.record.cost_single_step);
    assert_eq!(env.observations(), twin.observations());
    let t = env.step(&vec![0.0; 3 * n]).unwrap();
    assert!(t.done);
    assert_eq!(env.step(&vec![0.0; 3 * n]).unwrap_err().field, "step");
    env.reset(Some(7)).unwrap();
    assert_eq!(env.step_index(), 0);
    assert_eq!(env.scenario().seed, 7);
    let bad = |o: EnvOptions| Environment::new(&s, o).err().map(|e| e.field);
    assert_eq!(bad(EnvOptions { horizon: Some(0), ..EnvOptions::default() }).as_deref(), Some("horizon"));
    assert_eq!(bad(EnvOptions { max_targets: Some(0), ..EnvOptions::default() }).as_deref(), Some("max_targets"));
    assert_eq!(
        bad(EnvOptions { uncovered_penalty: f64::NAN, ..EnvOptions::default() }).as_deref(),
        Some("uncovered_penalty")
    );
    let quiet = Environment::new(&s, EnvOptions { baseline: false, ..EnvOptions::default() }).unwrap();
    assert_eq!(quiet.baseline_actions().unwrap_err().field, "baseline");
}

#[test]
fn every_built_in_scenario_survives_a_toml_value_and_a_bad_field_is_named() {
    for (name, _) in library::FILES {
        let s = library::scenario(name).unwrap();
        let back = swarmtrack_sim::Scenario::from_toml_value(toml::Value::try_from(&s).unwrap()).unwrap();
        assert_eq!(back, s, "{name}");
    }
    let mut v = toml::Value::try_from(library::scenario("table-9-1-slow-quadrotor-sync").unwrap()).unwrap();
    v["tracking"]["horizon"] = toml::Value::from("five");
    assert_eq!(swarmtrack_sim::Scenario::from_toml_value(v.clone()).unwrap_err().field, "tracking.horizon");
    v["tracking"]["horizon"] = toml::Value::from(0);
    assert!(swarmtrack_sim::Scenario::from_toml_value(v).unwrap_err().field.starts_with("tracking"));
}
