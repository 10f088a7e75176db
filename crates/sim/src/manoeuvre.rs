//! Collision avoidance at run time (Algorithm 6; the rule as built is in
//! [`crate::events`]): which pairs are in conflict, who climbs, and each
//! agent's vertical command for the step.

use crate::events::CollisionSettings;
use serde::{Deserialize, Serialize};
use swarmtrack_core::{AgentModel, AgentState, Vec3};

/// One manoeuvre in progress: `climber` rises above `holder`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manoeuvre {
    /// The agent that climbs (the higher one when it started).
    pub climber: usize,
    /// The agent that holds its altitude.
    pub holder: usize,
}

/// What the manoeuvre asks of one agent this step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vertical {
    /// A fixed-wing's altitude change over the step (m).
    pub climb: f64,
    /// A quadrotor's altitude floor over the horizon (m), if it climbs.
    pub floor: Option<f64>,
    /// The altitude a fixed-wing's climb heads for (m): `h_j + R_CA` while
    /// it climbs, where it is while it holds, h-bar otherwise.
    #[serde(default)]
    pub toward: Option<f64>,
}

impl Vertical {
    /// The command replayed from altitude `h` when no new one came (a
    /// fleet agent that missed a tick): a fixed-wing keeps heading for
    /// [`Vertical::toward`] no faster than the last step and stops there,
    /// so a silent climber cannot overshoot; a quadrotor's floor stays.
    pub fn replayed(&self, h: f64) -> Vertical {
        match self.toward {
            Some(to) => {
                let rate = self.climb.abs();
                Vertical { climb: (to - h).clamp(-rate, rate), ..*self }
            }
            None => *self,
        }
    }
}

/// Ground-speed bound of a vehicle (m/s).
pub fn ground_speed(model: &AgentModel) -> f64 {
    match model {
        AgentModel::Quadrotor(p) => p.v_max * std::f64::consts::SQRT_2,
        AgentModel::FixedWing(p) => p.speed,
        AgentModel::Custom(m) => m.0.max_ground_speed(),
    }
}

/// Vertical speed the manoeuvre can use (m/s): the climb rate, and for a
/// quadrotor no more than its `v_max`.
fn vertical_speed(model: &AgentModel, c: f64) -> f64 {
    match model {
        AgentModel::Quadrotor(p) => c.min(p.v_max),
        AgentModel::FixedWing(_) | AgentModel::Custom(_) => c,
    }
}

/// The largest alert radius of any pair of members: two agents farther
/// apart than this are in no conflict, whoever they are (the sweep's
/// cut-off, and the range of a fleet's traffic sensing).
pub fn traffic_radius(settings: &CollisionSettings, dt: f64, models: &[AgentModel], active: &[bool]) -> f64 {
    let members = (0..models.len()).filter(|&i| active[i]);
    let s_max = members.clone().map(|i| ground_speed(&models[i])).fold(0.0, f64::max);
    let c_min = members.map(|i| vertical_speed(&models[i], settings.climb_rate)).fold(f64::INFINITY, f64::min);
    settings.alert_radius(s_max, s_max, c_min, dt)
}

/// A coin both agents of the pair `(i, j)` toss alike at step `k` from the
/// scenario's seed, without talking: the tie-break of a fleet, whose agents
/// draw from no shared stream. `true`: the lower-numbered one climbs.
pub fn shared_coin(seed: u64, k: u64, i: usize, j: usize) -> bool {
    let (a, b) = (i.min(j) as u64, i.max(j) as u64);
    swarmtrack_core::rng::shared_hash(seed, &[k, a, b]) & 1 == 1
}

/// Pairs `(i, j)`, `i < j`, of members closer than `radius(i, j)` (at most
/// `r_max`), by a sweep along East: `O(n log n)` when few are close.
pub fn close_pairs(
    positions: &[Vec3],
    active: &[bool],
    r_max: f64,
    mut radius: impl FnMut(usize, usize) -> f64,
) -> Vec<(usize, usize, f64)> {
    let mut order: Vec<usize> = (0..positions.len()).filter(|&i| active[i]).collect();
    order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x));
    let mut out = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            if positions[j].x - positions[i].x >= r_max {
                break;
            }
            let d = (positions[i] - positions[j]).norm();
            if d < radius(i.min(j), i.max(j)) {
                out.push((i.min(j), i.max(j), d));
            }
        }
    }
    out.sort_by_key(|&(i, j, _)| (i, j));
    out
}

/// Smallest 3-D distance between two members; `None` with fewer than two.
pub fn min_separation(positions: &[Vec3], active: &[bool]) -> Option<f64> {
    let mut order: Vec<usize> = (0..positions.len()).filter(|&i| active[i]).collect();
    if order.len() < 2 {
        return None;
    }
    order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x));
    let mut best = f64::INFINITY;
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            if positions[j].x - positions[i].x >= best {
                break;
            }
            best = best.min((positions[i] - positions[j]).norm());
        }
    }
    Some(best)
}

/// Updates the manoeuvres in progress from the states at `k` and returns
/// each agent's vertical command. Manoeuvres of pairs now beyond their
/// alert radius (or with a member out of the team) end; new conflicts start
/// with the higher agent climbing, a tie broken by `tie(i, j)` for the pair
/// `i < j` (`true`: `i` climbs). The simulator tosses its event stream; a
/// fleet's agents toss [`shared_coin`], so the two of a pair agree.
#[allow(clippy::too_many_arguments)]
pub fn update(
    settings: &CollisionSettings,
    dt: f64,
    states: &[AgentState],
    models: &[AgentModel],
    active: &[bool],
    manoeuvres: &mut Vec<Manoeuvre>,
    tie: &mut dyn FnMut(usize, usize) -> bool,
    out: &mut Vec<Vertical>,
) {
    let n = states.len();
    out.clear();
    out.resize(n, Vertical::default());
    let positions: Vec<Vec3> = states.iter().map(|s| s.position()).collect();
    let c = settings.climb_rate;
    let alert = |i: usize, j: usize| {
        let climb = vertical_speed(&models[i], c).min(vertical_speed(&models[j], c));
        settings.alert_radius(ground_speed(&models[i]), ground_speed(&models[j]), climb, dt)
    };
    let r_max = traffic_radius(settings, dt, models, active);
    let close = close_pairs(&positions, active, r_max, alert);
    let in_conflict =
        |a: usize, b: usize| close.binary_search_by_key(&(a.min(b), a.max(b)), |&(i, j, _)| (i, j)).is_ok();
    manoeuvres.retain(|m| active[m.climber] && active[m.holder] && in_conflict(m.climber, m.holder));
    for &(i, j, _) in &close {
        if manoeuvres.iter().any(|m| (m.climber.min(m.holder), m.climber.max(m.holder)) == (i, j)) {
            continue;
        }
        let (hi, hj) = (positions[i].z, positions[j].z);
        let i_climbs = if (hi - hj).abs() <= 1e-9 * hi.abs().max(hj.abs()).max(1.0) { tie(i, j) } else { hi > hj };
        manoeuvres.push(if i_climbs {
            Manoeuvre { climber: i, holder: j }
        } else {
            Manoeuvre { climber: j, holder: i }
        });
    }
    for i in (0..n).filter(|&i| active[i]) {
        let target = manoeuvres
            .iter()
            .filter(|m| m.climber == i)
            .map(|m| positions[m.holder].z + settings.range)
            .fold(f64::NEG_INFINITY, f64::max);
        let climbing = target > f64::NEG_INFINITY;
        let holding = manoeuvres.iter().any(|m| m.holder == i);
        let h = positions[i].z;
        out[i] = match (&states[i], &models[i]) {
            (AgentState::FixedWing { .. }, AgentModel::FixedWing(p)) => {
                let step = c * dt;
                let (climb, toward) = if climbing {
                    ((target - h).clamp(0.0, step), target)
                } else if holding {
                    (0.0, h)
                } else {
                    // back to h-bar once separated
                    ((p.altitude - h).clamp(-step, step), p.altitude)
                };
                Vertical { climb, floor: None, toward: Some(toward) }
            }
            (AgentState::Quadrotor(s), AgentModel::Quadrotor(p)) if climbing => {
                // the highest h_{k+2} its dynamics reach from here, a little
                // inside so the tracking problem stays feasible
                let z1 = h + dt * s.velocity.z;
                let reach = z1 + 0.95 * dt * p.v_max.min(s.velocity.z + dt * p.f_max);
                let floor = target.min(reach).max(p.h_min);
                Vertical { climb: 0.0, floor: Some(floor), toward: None }
            }
            _ => Vertical::default(),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use swarmtrack_core::{FixedWingParams, FixedWingState, Vec2};

    fn wing(x: f64, h: f64) -> AgentState {
        AgentState::FixedWing { state: FixedWingState { position: Vec2::new(x, 0.0), heading: 0.0 }, altitude: h }
    }

    #[test]
    fn the_higher_agent_climbs_and_the_other_holds() {
        let s = CollisionSettings { enabled: true, ..CollisionSettings::default() };
        let p = FixedWingParams::default();
        let models = [AgentModel::FixedWing(p); 3];
        // alert radius 10 + 4 (5 + 1) = 34 m
        let states = [wing(0.0, 10.5), wing(30.0, 10.0), wing(200.0, 12.0)];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut m, mut out) = (Vec::new(), Vec::new());
        update(&s, 1.0, &states, &models, &[true; 3], &mut m, &mut |_, _| rng.random::<bool>(), &mut out);
        assert_eq!(m, vec![Manoeuvre { climber: 0, holder: 1 }]);
        assert_eq!(out[0].climb, 2.0);
        assert_eq!(out[1].climb, 0.0);
        // the third, alone and above h-bar, descends
        assert_eq!(out[2].climb, -2.0);
        // farther apart than the alert radius: the manoeuvre ends and the
        // climber heads back down
        let states = [wing(0.0, 20.0), wing(40.0, 10.0), wing(200.0, 10.0)];
        update(&s, 1.0, &states, &models, &[true; 3], &mut m, &mut |_, _| rng.random::<bool>(), &mut out);
        assert!(m.is_empty());
        assert_eq!(out[0].climb, -2.0);
        assert_eq!(out[0].toward, Some(p.altitude));
        // an agent out of the team is ignored
        let states = [wing(0.0, 10.0), wing(5.0, 10.0), wing(200.0, 10.0)];
        update(&s, 1.0, &states, &models, &[true, false, true], &mut m, &mut |_, _| rng.random::<bool>(), &mut out);
        assert!(m.is_empty());
    }

    #[test]
    fn a_replayed_climb_stops_at_the_altitude_it_headed_for() {
        let s = CollisionSettings { enabled: true, ..CollisionSettings::default() };
        let models = [AgentModel::FixedWing(FixedWingParams::default()); 2];
        let mut states = [wing(0.0, 10.5), wing(5.0, 10.0)];
        let (mut m, mut out) = (Vec::new(), Vec::new());
        update(&s, 1.0, &states, &models, &[true; 2], &mut m, &mut |_, _| true, &mut out);
        let (climb, hold) = (out[0], out[1]);
        assert_eq!(climb.toward, Some(10.0 + s.range));
        assert_eq!(hold.toward, Some(10.0));
        // the command replayed tick after tick, as a fleet's world does for
        // an agent that stays silent: the climber rises at its rate and
        // stops at h_j + R_CA; the holder stays where it is
        let (mut v, mut w) = (climb, hold);
        let mut peak: f64 = 0.0;
        for _ in 0..50 {
            for (st, cmd) in states.iter_mut().zip([v, w]) {
                if let AgentState::FixedWing { altitude, .. } = st {
                    *altitude += cmd.climb;
                }
            }
            peak = peak.max(states[0].position().z);
            v = v.replayed(states[0].position().z);
            w = w.replayed(states[1].position().z);
        }
        assert_eq!(peak, 10.0 + s.range);
        assert_eq!(states[0].position().z, 10.0 + s.range);
        assert_eq!(states[1].position().z, 10.0);
        // a quadrotor's floor is replayed as it was
        let q = Vertical { climb: 0.0, floor: Some(15.0), toward: None };
        assert_eq!(q.replayed(12.0), q);
    }

    #[test]
    fn the_shared_coin_is_the_same_for_both_of_a_pair_and_fair() {
        let mut heads = 0;
        for k in 0..2000u64 {
            let c = shared_coin(7, k, 3, 5);
            assert_eq!(c, shared_coin(7, k, 5, 3), "k = {k}");
            heads += usize::from(c);
        }
        // 2000 tosses of a fair coin: 1000 +- 22 (one standard deviation)
        assert!((900..=1100).contains(&heads), "{heads} heads");
        // another pair, step or seed tosses another coin
        let differs = |f: &dyn Fn(u64) -> bool| (0..64).any(|k| f(k) != shared_coin(7, k, 3, 5));
        assert!(differs(&|k| shared_coin(7, k, 3, 6)));
        assert!(differs(&|k| shared_coin(8, k, 3, 5)));
        assert!(differs(&|k| shared_coin(7, k + 1, 3, 5)));
    }

    #[test]
    fn min_separation_is_the_closest_pair() {
        let p = [Vec3::new(0.0, 0.0, 10.0), Vec3::new(50.0, 0.0, 10.0), Vec3::new(3.0, 4.0, 10.0)];
        assert_eq!(min_separation(&p, &[true; 3]), Some(5.0));
        assert_eq!(min_separation(&p, &[true, true, false]), Some(50.0));
        assert_eq!(min_separation(&p, &[true, false, false]), None);
    }
}
