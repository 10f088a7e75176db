//! `swarmtrack solve` returns the optimum of Problem 6, checked against
//! derivations that share no code with the formulation:
//!
//! * with no constraint binding, the closed-form optimum of the equality
//!   constrained QP in the stacked variables of Problem 6
//!   (`o = [u_t; x_{t+1,pos}; x_{t+1,vel}]`, dynamics (7.4)-(7.5) as
//!   equalities) from one dense KKT solve;
//! * with constraints binding, the KKT conditions: the gradient of (7.2)
//!   (finite differences of a forward simulation written here) must be a
//!   non-negative combination of the gradients of the active constraints
//!   (multipliers from non-negative least squares), and every constraint
//!   must hold. The problem is convex, so KKT means global optimum.

use nalgebra::{DMatrix, DVector};
use swarmtrack::track::request::{SolveRequest, parse_request};

/// Forward simulation of (2.9) written out: positions x_{k+1..k+N}.
fn rollout(p0: [f64; 3], v0: [f64; 3], u: &[f64], n: usize, dt: f64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let (mut p, mut v) = (p0, v0);
    let mut ps = Vec::new();
    let mut vs = Vec::new();
    for t in 0..n {
        for a in 0..3 {
            p[a] += dt * v[a];
            v[a] += dt * u[3 * t + a];
        }
        ps.push(p);
        vs.push(v);
    }
    (ps, vs)
}

/// The quadrotor's start position of a request.
fn pos(req: &SolveRequest) -> [f64; 3] {
    [req.state.position[0], req.state.position[1], req.state.position[2]]
}

/// The quadrotor's start velocity of a request (zero when absent).
fn vel(req: &SolveRequest) -> [f64; 3] {
    req.state.velocity.unwrap_or_default()
}

/// (7.2) with its constants, written out.
fn objective(req: &SolveRequest, u: &[f64]) -> f64 {
    let n = req.horizon;
    let (ps, _) = rollout(pos(req), vel(req), u, n, req.dt);
    let mut j = 0.0;
    for (t, p) in ps.iter().enumerate() {
        let s: f64 = req.targets.iter().map(|q| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + p[2] * p[2]).sum();
        j += if t + 1 == n { (1.0 + req.phi) * s } else { s };
    }
    j + req.rho * u.iter().map(|x| x * x).sum::<f64>()
}

/// Worst-case next target positions (7.8), ground direction.
fn worst_case(req: &SolveRequest) -> Vec<[f64; 2]> {
    let x = pos(req);
    req.targets
        .iter()
        .map(|t| {
            let (de, dn) = (t[0] - x[0], t[1] - x[1]);
            let d = (de * de + dn * dn).sqrt();
            if d == 0.0 {
                [t[0] + req.w_max * req.dt, t[1]]
            } else {
                [t[0] + req.w_max * req.dt * de / d, t[1] + req.w_max * req.dt * dn / d]
            }
        })
        .collect()
}

/// Every constraint of Problem 6 as `g(U) <= 0`.
fn constraints(req: &SolveRequest, u: &[f64]) -> Vec<f64> {
    let n = req.horizon;
    let q = &req.quadrotor;
    let (ps, vs) = rollout(pos(req), vel(req), u, n, req.dt);
    let mut g = Vec::new();
    for x in u {
        g.push(x - q.f_max);
        g.push(-x - q.f_max);
    }
    for v in &vs {
        for a in 0..3 {
            g.push(v[a] - q.v_max);
            g.push(-v[a] - q.v_max);
        }
    }
    for p in &ps[1..] {
        g.push(q.h_min - p[2]);
    }
    let p2 = ps[1];
    for w in worst_case(req) {
        let d = ((p2[0] - w[0]).powi(2) + (p2[1] - w[1]).powi(2) + p2[2] * p2[2]).sqrt();
        g.push(d - req.range);
    }
    g
}

fn gradient(f: impl Fn(&[f64]) -> f64, u: &[f64]) -> DVector<f64> {
    let h = 1e-5;
    DVector::from_iterator(
        u.len(),
        (0..u.len()).map(|i| {
            let mut a = u.to_vec();
            let mut b = u.to_vec();
            a[i] += h;
            b[i] -= h;
            (f(&a) - f(&b)) / (2.0 * h)
        }),
    )
}

/// Lawson-Hanson non-negative least squares: `min ||A x - b||, x >= 0`.
fn nnls(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let n = a.ncols();
    let mut x = DVector::zeros(n);
    let mut passive = vec![false; n];
    for _ in 0..(3 * n + 10) {
        let w = a.transpose() * (b - a * &x);
        let cand = (0..n).filter(|&j| !passive[j] && w[j] > 1e-12).max_by(|&i, &j| w[i].total_cmp(&w[j]));
        let Some(j) = cand else { break };
        passive[j] = true;
        loop {
            let idx: Vec<usize> = (0..n).filter(|&k| passive[k]).collect();
            let ap = DMatrix::from_fn(a.nrows(), idx.len(), |r, c| a[(r, idx[c])]);
            let z = ap.clone().svd(true, true).solve(b, 1e-14).expect("svd solve");
            if z.iter().all(|v| *v > 0.0) {
                x.fill(0.0);
                for (c, &k) in idx.iter().enumerate() {
                    x[k] = z[c];
                }
                break;
            }
            let mut alpha = f64::INFINITY;
            for (c, &k) in idx.iter().enumerate() {
                if z[c] <= 0.0 {
                    alpha = alpha.min(x[k] / (x[k] - z[c]));
                }
            }
            for (c, &k) in idx.iter().enumerate() {
                x[k] += alpha * (z[c] - x[k]);
                if x[k] <= 1e-15 {
                    passive[k] = false;
                    x[k] = 0.0;
                }
            }
        }
    }
    x
}

fn solve(req: &SolveRequest) -> (Vec<f64>, f64, String) {
    let (plan, resp) = req.solve().expect("valid request");
    (plan.inputs.clone(), resp.objective, resp.status)
}

#[test]
fn closed_form_optimum_when_no_constraint_binds() {
    let req = parse_request(
        r#"{"horizon": 4, "dt": 0.5, "rho": 20.0, "phi": 0.2,
            "quadrotor": {"h_min": 0.0, "v_max": 1000.0, "f_max": 1000.0},
            "w_max": 1.0, "range": 10000.0,
            "state": {"position": [50.0, 50.0, 30.0], "velocity": [0.5, -0.3, 0.2]},
            "targets": [[40.1, 52.3], [61.0, 47.5], [55.0, 70.0], [48.0, 40.0]]}"#,
    )
    .unwrap();
    let n = req.horizon;
    let dt = req.dt;
    let m = req.targets.len() as f64;
    // stacked variables o = [u_t (3), x_{t+1,pos} (3), x_{t+1,vel} (3)] for t = 0..N-1
    let nv = 9 * n;
    let idx_u = |t: usize, a: usize| 9 * t + a;
    let idx_p = |t: usize, a: usize| 9 * t + 3 + a;
    let idx_v = |t: usize, a: usize| 9 * t + 6 + a;
    // cost 1/2 o' H o + f' o + c
    let mut h = DMatrix::<f64>::zeros(nv, nv);
    let mut f = DVector::<f64>::zeros(nv);
    let tsum: Vec<f64> = (0..2).map(|a| req.targets.iter().map(|q| q[a]).sum()).collect();
    for t in 0..n {
        let w = if t + 1 == n { 1.0 + req.phi } else { 1.0 };
        for a in 0..3 {
            h[(idx_u(t, a), idx_u(t, a))] += 2.0 * req.rho;
            h[(idx_p(t, a), idx_p(t, a))] += 2.0 * w * m;
            if a < 2 {
                f[idx_p(t, a)] -= 2.0 * w * tsum[a];
            }
        }
    }
    // dynamics (7.4)-(7.5): x_{t+1} = A x_t + B u_t, x_0 given
    let mut aeq = DMatrix::<f64>::zeros(6 * n, nv);
    let mut beq = DVector::<f64>::zeros(6 * n);
    for t in 0..n {
        for a in 0..3 {
            let rp = 6 * t + a;
            let rv = 6 * t + 3 + a;
            aeq[(rp, idx_p(t, a))] = 1.0;
            aeq[(rv, idx_v(t, a))] = 1.0;
            aeq[(rv, idx_u(t, a))] = -dt;
            if t == 0 {
                beq[rp] = pos(&req)[a] + dt * vel(&req)[a];
                beq[rv] = vel(&req)[a];
            } else {
                aeq[(rp, idx_p(t - 1, a))] = -1.0;
                aeq[(rp, idx_v(t - 1, a))] = -dt;
                aeq[(rv, idx_v(t - 1, a))] = -1.0;
            }
        }
    }
    let k = nv + 6 * n;
    let mut kkt = DMatrix::<f64>::zeros(k, k);
    kkt.view_mut((0, 0), (nv, nv)).copy_from(&h);
    kkt.view_mut((0, nv), (nv, 6 * n)).copy_from(&aeq.transpose());
    kkt.view_mut((nv, 0), (6 * n, nv)).copy_from(&aeq);
    let mut rhs = DVector::<f64>::zeros(k);
    rhs.rows_mut(0, nv).copy_from(&(-&f));
    rhs.rows_mut(nv, 6 * n).copy_from(&beq);
    let sol = kkt.lu().solve(&rhs).expect("KKT system is regular");
    let u_star: Vec<f64> = (0..n).flat_map(|t| (0..3).map(move |a| (t, a))).map(|(t, a)| sol[idx_u(t, a)]).collect();

    // the instance really has no binding constraint
    let g = constraints(&req, &u_star);
    assert!(g.iter().all(|v| *v < -1e-3), "closed form violates or touches a constraint: {g:?}");

    let (u, obj, status) = solve(&req);
    assert_eq!(status, "solved");
    for (a, b) in u.iter().zip(&u_star) {
        assert!((a - b).abs() < 1e-6 * (1.0 + b.abs()), "inputs {u:?} vs closed form {u_star:?}");
    }
    let obj_star = objective(&req, &u_star);
    assert!((obj - obj_star).abs() < 1e-8 * obj_star, "objective {obj} vs closed form {obj_star}");
}

fn check_kkt(req: &SolveRequest, expect_active: usize) {
    let (u, obj, status) = solve(req);
    assert_eq!(status, "solved");
    assert!((obj - objective(req, &u)).abs() < 1e-9 * obj.abs().max(1.0), "reported objective is (7.2)");
    let g = constraints(req, &u);
    let scale = 1e-6;
    assert!(g.iter().all(|v| *v <= scale), "infeasible: max violation {}", g.iter().copied().fold(f64::MIN, f64::max));
    let active: Vec<usize> = (0..g.len()).filter(|&c| g[c] > -1e-5).collect();
    assert!(active.len() >= expect_active, "expected binding constraints, active set {active:?}");
    let grad_f = gradient(|x| objective(req, x), &u);
    let jac: Vec<DVector<f64>> = active.iter().map(|&c| gradient(|x| constraints(req, x)[c], &u)).collect();
    // grad f + sum lambda_c grad g_c = 0, lambda >= 0  <=>  min || G lambda + grad f ||
    let gmat = DMatrix::from_columns(&jac);
    let lambda = nnls(&gmat, &(-&grad_f));
    let residual = (&gmat * &lambda + &grad_f).norm();
    assert!(
        residual <= 1e-5 * grad_f.norm().max(1.0),
        "KKT residual {residual:e} (|grad f| = {:e}), multipliers {lambda:?}",
        grad_f.norm()
    );
    assert!(lambda.iter().any(|l| *l > 1e-6), "some constraint must carry the gradient");
}

#[test]
fn kkt_conditions_hold_when_constraints_bind() {
    // Table 9.1 limits: the agent wants to dive and race to far targets:
    // the altitude, velocity and force bounds bind
    let far = parse_request(
        r#"{"w_max": 1.0, "range": 200.0,
            "state": {"position": [10.0, 10.0, 12.0], "velocity": [1.5, 0.0, -1.0]},
            "targets": [[80.0, 70.0], [85.0, 75.0], [90.0, 60.0]]}"#,
    )
    .unwrap();
    check_kkt(&far, 2);

    // coverage binds: two groups far apart, the lone target at the edge of
    // the range pulls against the group
    let coverage = parse_request(
        r#"{"w_max": 3.0, "range": 40.0,
            "state": {"position": [50.0, 50.0, 10.0], "velocity": [0.0, 0.0, 0.0]},
            "targets": [[20.0, 50.0], [20.5, 51.0], [21.0, 49.0], [19.5, 50.5], [84.0, 50.0]]}"#,
    )
    .unwrap();
    let (u, _, _) = solve(&coverage);
    let g = constraints(&coverage, &u);
    let cov = g.len() - coverage.targets.len();
    assert!(g[cov..].iter().any(|v| *v > -1e-5), "a coverage constraint binds: {:?}", &g[cov..]);
    check_kkt(&coverage, 1);
}
