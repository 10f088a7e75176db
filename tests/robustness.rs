//! Random parameter sets never panic the loaders, the world set-up, the
//! simulator or the solver: they are accepted and run, or refused with an
//! error naming a field.

use proptest::prelude::*;
use swarmtrack::sim::{Scenario, Simulation};
use swarmtrack::track::request::parse_request;

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        2 => (-1e3f64..1e3).prop_map(|v| format!("{v:?}")),
        24 => (0.01f64..60.0).prop_map(|v| format!("{v:?}")),
        1 => Just("0.0".to_string()),
        1 => Just("-1.0".to_string()),
        1 => Just("1e300".to_string()),
        1 => Just("-1e300".to_string()),
        1 => Just("nan".to_string()),
        1 => Just("inf".to_string()),
        1 => Just("-inf".to_string()),
        1 => Just("1e-300".to_string()),
    ]
}

fn count() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => (1u64..12).prop_map(|v| v.to_string()),
        1 => Just("0".to_string()),
        1 => Just("-3".to_string()),
        1 => Just("2.5".to_string())
    ]
}

fn scenario_text() -> impl Strategy<Value = String> {
    (
        (count(), count(), prop_oneof![6 => Just("3".to_string()), 1 => (0u64..5).prop_map(|v| v.to_string())]),
        (number(), number(), number(), number()),
        (number(), number(), number(), number()),
        (
            prop_oneof![6 => Just("100.0".to_string()), 1 => number()],
            number(),
            prop::sample::select(vec!["lloyd", "sync", "sync", "lloyd", "centralised", "gossip", "x"]),
            prop::sample::select(vec!["quadrotor", "quadrotor", "fixed_wing", "jet"]),
        ),
    )
        .prop_map(|((n, m, horizon), (range, h_min, v_max, f_max), (rho, phi, dt, w_max), (e_max, noise, algo, model))| {
            format!(
                "steps = 3\nalgorithm = \"{algo}\"\n[agents]\ncount = {n}\nmodel = \"{model}\"\nplacement_attempts = 50\n[targets]\ncount = {m}\nw_max = {w_max}\n\
                 [sensing]\nrange = {range}\nnoise = {noise}\n[quadrotor]\nh_min = {h_min}\nv_max = {v_max}\nf_max = {f_max}\n\
                 [fixed_wing]\naltitude = {h_min}\nspeed = {v_max}\nu_max = {f_max}\n\
                 [tracking]\nhorizon = {horizon}\nrho = {rho}\nphi = {phi}\ndt = {dt}\n[area]\ne_max = {e_max}\n"
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn random_scenarios_never_panic(text in scenario_text()) {
        match Scenario::from_toml(&text) {
            Ok(s) => match Simulation::new(&s) {
                Ok(mut sim) => {
                    while !sim.finished() {
                        let r = sim.step();
                        prop_assert_eq!(r.agents.len(), s.agents.count());
                        prop_assert_eq!(r.assignment.len(), s.targets.count());
                    }
                }
                Err(e) => prop_assert_eq!(e.field.as_str(), "agents", "only the start can fail: {}", e),
            },
            Err(e) => prop_assert!(!e.field.is_empty() && !e.message.is_empty()),
        }
    }

    #[test]
    fn random_solve_requests_never_panic(
        pos in prop::array::uniform3(-1e4f64..1e4),
        vel in prop::array::uniform3(-50f64..50.0),
        targets in prop::collection::vec(prop::array::uniform2(-1e3f64..1e3), 0..30),
        (h_min, v_max, f_max, range, w_max) in (number(), number(), number(), number(), number()),
        horizon in 0usize..6,
    ) {
        let t: Vec<String> = targets.iter().map(|t| format!("[{:?}, {:?}]", t[0], t[1])).collect();
        let json = format!(
            r#"{{"horizon": {horizon}, "quadrotor": {{"h_min": {h_min}, "v_max": {v_max}, "f_max": {f_max}}},
                "w_max": {w_max}, "range": {range},
                "state": {{"position": [{:?}, {:?}, {:?}], "velocity": [{:?}, {:?}, {:?}]}},
                "targets": [{}]}}"#,
            pos[0], pos[1], pos[2], vel[0], vel[1], vel[2], t.join(", ")
        );
        match parse_request(&json) {
            Ok(req) => {
                let (plan, resp) = req.solve().expect("a parsed request solves or softens");
                prop_assert!(["solved", "softened", "failed"].contains(&resp.status.as_str()));
                prop_assert_eq!(plan.inputs.len(), 3 * horizon);
            }
            Err(e) => prop_assert!(!e.field.is_empty()),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    /// Valid but unusual parameter sets run: the partition stays a partition
    /// and every target keeps a region at every step; infeasibility ends in
    /// a softened or failed plan, never a panic.
    #[test]
    fn random_valid_scenarios_run(
        (n, m) in (1usize..8, 0usize..60),
        (range, h_min, v_max, f_max) in (15.0f64..120.0, 0.0f64..20.0, 0.1f64..5.0, 0.1f64..5.0),
        (rho, phi, dt, w_max) in (0.0f64..2.0, 0.0f64..2.0, 0.1f64..2.0, 0.0f64..4.0),
        (horizon, lloyd, seed, noise) in (2usize..6, any::<bool>(), 0u64..1000, 0.0f64..0.5),
    ) {
        let text = format!(
            "steps = 4\nseed = {seed}\nalgorithm = \"{}\"\n[agents]\ncount = {n}\nplacement_attempts = 200\n\
             [targets]\ncount = {m}\nw_max = {w_max:?}\n[sensing]\nrange = {range:?}\nnoise = {noise:?}\n\
             [quadrotor]\nh_min = {h_min:?}\nv_max = {v_max:?}\nf_max = {f_max:?}\n\
             [tracking]\nhorizon = {horizon}\nrho = {rho:?}\nphi = {phi:?}\ndt = {dt:?}\n",
            if lloyd { "lloyd" } else { "sync" }
        );
        let s = Scenario::from_toml(&text).expect("valid by construction");
        match Simulation::new(&s) {
            Ok(mut sim) => {
                while !sim.finished() {
                    let r = sim.step();
                    prop_assert!(r.assignment.iter().all(|a| a.is_some()));
                    let check = sim.partition.check();
                    prop_assert!(check.is_valid(1e-9), "{:?}", check);
                    prop_assert!(r.cost.is_finite());
                }
            }
            Err(e) => prop_assert_eq!(e.field.as_str(), "agents"),
        }
    }
}
