//! The conformance suite every conic back-end must pass (feature
//! `testing`): statuses map correctly, infeasible and unbounded problems are
//! reported as such, bad input is an error before any solve, cones outside
//! [`ConicBackend::cones`] are refused with
//! [`SolverError::UnsupportedCone`], repeated solves of one structure give
//! the same answers as a fresh back-end, and data of extreme scale ends in a
//! status, never a panic.
//!
//! [`conformance`] runs all of it on a back-end made by a factory, so a
//! back-end written outside this crate is checked exactly like ours:
//!
//! ```
//! use swarmtrack_solvers::{BackendKind, SolverSettings, testing};
//! testing::conformance(&mut || BackendKind::DenseQp.create(SolverSettings::default()));
//! ```
//!
//! Each check panics, with the back-end's name, on the first property that
//! fails: call them from a test.

use crate::{Cone, ConicBackend, ConicProblem, CscMatrix, SolveStatus, SolverError, TripletMatrix};

/// Runs every check of this module on a back-end from `make` (called again
/// for the fresh back-ends the repeated-solve check compares against).
///
/// # Panics
/// On the first property the back-end breaks, naming it.
pub fn conformance(make: &mut dyn FnMut() -> Box<dyn ConicBackend>) {
    let mut b = make();
    check_small_qp(b.as_mut());
    check_lp_with_equality(b.as_mut());
    check_qp_with_equality(b.as_mut());
    check_soc(b.as_mut());
    check_psd(b.as_mut());
    check_infeasible(b.as_mut());
    check_unbounded(b.as_mut());
    check_bad_input(b.as_mut());
    check_unsupported_cones(b.as_mut());
    check_repeated_solves(b.as_mut(), make);
    check_extreme_scale(b.as_mut());
}

fn csc(nrows: usize, ncols: usize, entries: &[(usize, usize, f64)]) -> CscMatrix {
    let mut t = TripletMatrix::new(nrows, ncols);
    for &(r, c, v) in entries {
        t.push(r, c, v);
    }
    t.to_csc()
}

/// A small QP every back-end takes: min 1/2 (x^2 + y^2) - 3x - y  s.t.
/// x + y <= 1,  x >= 0.
/// Optimum: (1.5, -0.5), objective -2.75 (the unconstrained (3, 1) is cut
/// off; the first constraint is active with multiplier 1.5, the second is
/// inactive).
pub fn small_qp() -> ConicProblem {
    ConicProblem {
        p: csc(2, 2, &[(0, 0, 1.0), (1, 1, 1.0)]),
        q: vec![-3.0, -1.0],
        a: csc(2, 2, &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, -1.0)]),
        b: vec![1.0, 0.0],
        cones: vec![Cone::Nonneg(2)],
    }
}

fn check_small_qp(backend: &mut dyn ConicBackend) {
    let sol = backend.solve(&small_qp()).expect("well-formed");
    assert_eq!(sol.status, SolveStatus::Solved, "{}", backend.name());
    let name = backend.name();
    assert!((sol.x[0] - 1.5).abs() < 1e-6 && (sol.x[1] + 0.5).abs() < 1e-6, "{name}: x = {:?}", sol.x);
    assert!((sol.objective + 2.75).abs() < 1e-6, "{name}: objective {}", sol.objective);
    assert!(sol.z.len() == 2 && (sol.z[0] - 1.5).abs() < 1e-6 && sol.z[1].abs() < 1e-6, "{name}: duals {:?}", sol.z);
}

fn check_lp_with_equality(backend: &mut dyn ConicBackend) {
    // min x + 2y  s.t.  x + y = 3, x <= 2, y >= 0  ->  x = 2, y = 1, obj 4
    let problem = ConicProblem {
        p: CscMatrix::zeros(2, 2),
        q: vec![1.0, 2.0],
        a: csc(3, 2, &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0), (2, 1, -1.0)]),
        b: vec![3.0, 2.0, 0.0],
        cones: vec![Cone::Zero(1), Cone::Nonneg(2)],
    };
    if !backend.takes_semidefinite_p() {
        assert!(matches!(backend.solve(&problem), Err(SolverError::InvalidProblem(_))), "an LP needs a semidefinite P");
        return check_qp_with_equality(backend);
    }
    let sol = backend.solve(&problem).expect("well-formed");
    assert_eq!(sol.status, SolveStatus::Solved);
    assert!((sol.x[0] - 2.0).abs() < 1e-6 && (sol.x[1] - 1.0).abs() < 1e-6, "{:?}", sol.x);
    assert!((sol.objective - 4.0).abs() < 1e-6);
    // duals: P x + q + A' z = 0, with z >= 0 on the inequalities
    let mut r = problem.q.clone();
    problem.a.mul_transpose_add(&sol.z, 1.0, &mut r);
    assert!(r.iter().all(|v| v.abs() < 1e-6), "{}: dual residual {r:?}", backend.name());
    assert!(sol.z[1..].iter().all(|z| *z >= -1e-8), "{}: duals {:?}", backend.name(), sol.z);
}

/// min 1/2 (x^2 + y^2 + z^2) s.t. x + y + z = 3, x <= 0.5 -> x = 0.5,
/// y = z = 1.25; duals z_eq = -1.25, z_ineq = 0.75.
fn check_qp_with_equality(backend: &mut dyn ConicBackend) {
    let problem = ConicProblem {
        p: csc(3, 3, &[(0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0)]),
        q: vec![0.0; 3],
        a: csc(2, 3, &[(0, 0, 1.0), (0, 1, 1.0), (0, 2, 1.0), (1, 0, 1.0)]),
        b: vec![3.0, 0.5],
        cones: vec![Cone::Zero(1), Cone::Nonneg(1)],
    };
    let sol = backend.solve(&problem).expect("well-formed");
    assert_eq!(sol.status, SolveStatus::Solved, "{}", backend.name());
    let expect = [0.5, 1.25, 1.25];
    assert!(sol.x.iter().zip(expect).all(|(a, b)| (a - b).abs() < 1e-6), "{}: {:?}", backend.name(), sol.x);
    // P x + q + A' z = 0
    let mut r = vec![0.0; 3];
    problem.p.sym_upper_mul(&sol.x, &mut r);
    problem.a.mul_transpose_add(&sol.z, 1.0, &mut r);
    assert!(r.iter().all(|v| v.abs() < 1e-6), "{}: dual residual {r:?} (z = {:?})", backend.name(), sol.z);
    assert!(sol.z[1] >= -1e-9);
}

fn check_soc(backend: &mut dyn ConicBackend) {
    // min t  s.t. ||(3 - x, 4 - y)|| <= t, x = 0, y = 0  ->  t = 5
    let problem = ConicProblem {
        p: CscMatrix::zeros(3, 3),
        q: vec![0.0, 0.0, 1.0],
        a: csc(5, 3, &[(0, 0, 1.0), (1, 1, 1.0), (2, 2, -1.0), (3, 0, 1.0), (4, 1, 1.0)]),
        b: vec![0.0, 0.0, 0.0, 3.0, 4.0],
        cones: vec![Cone::Zero(2), Cone::Soc(3)],
    };
    if !backend.supports(&Cone::Soc(3)) {
        assert!(matches!(backend.solve(&problem), Err(SolverError::UnsupportedCone { .. })));
        return;
    }
    let sol = backend.solve(&problem).expect("well-formed");
    assert_eq!(sol.status, SolveStatus::Solved);
    assert!((sol.objective - 5.0).abs() < 1e-6, "{}", sol.objective);
}

fn check_psd(backend: &mut dyn ConicBackend) {
    // min x  s.t. [[x, 1], [1, x]] >= 0  ->  x = 1 (svec: x, sqrt2, x)
    let problem = ConicProblem {
        p: CscMatrix::zeros(1, 1),
        q: vec![1.0],
        a: csc(3, 1, &[(0, 0, -1.0), (2, 0, -1.0)]),
        b: vec![0.0, std::f64::consts::SQRT_2, 0.0],
        cones: vec![Cone::PsdTriangle(2)],
    };
    if !backend.supports(&Cone::PsdTriangle(2)) {
        assert!(matches!(backend.solve(&problem), Err(SolverError::UnsupportedCone { .. })));
        return;
    }
    let sol = backend.solve(&problem).expect("well-formed");
    assert_eq!(sol.status, SolveStatus::Solved);
    assert!((sol.x[0] - 1.0).abs() < 1e-6, "{:?}", sol.x);
}

fn check_infeasible(backend: &mut dyn ConicBackend) {
    // x >= 1 and x <= 0
    let problem = ConicProblem {
        p: if backend.takes_semidefinite_p() { CscMatrix::zeros(1, 1) } else { csc(1, 1, &[(0, 0, 1.0)]) },
        q: vec![1.0],
        a: csc(2, 1, &[(0, 0, -1.0), (1, 0, 1.0)]),
        b: vec![-1.0, 0.0],
        cones: vec![Cone::Nonneg(2)],
    };
    let sol = backend.solve(&problem).expect("well-formed");
    assert!(sol.status.is_infeasible(), "got {}", sol.status);
    assert!(!sol.status.is_solved());
}

fn check_unbounded(backend: &mut dyn ConicBackend) {
    // min -x s.t. x >= 0 (a strictly convex problem is never unbounded)
    if !backend.takes_semidefinite_p() {
        return;
    }
    let problem = ConicProblem {
        p: CscMatrix::zeros(1, 1),
        q: vec![-1.0],
        a: csc(1, 1, &[(0, 0, -1.0)]),
        b: vec![0.0],
        cones: vec![Cone::Nonneg(1)],
    };
    let sol = backend.solve(&problem).expect("well-formed");
    assert!(sol.status.is_unbounded(), "got {}", sol.status);
}

fn check_bad_input(backend: &mut dyn ConicBackend) {
    let mut p = small_qp();
    p.b.push(1.0);
    assert!(matches!(backend.solve(&p), Err(SolverError::InvalidProblem(_))));
    let mut p = small_qp();
    p.cones = vec![Cone::Nonneg(3)];
    assert!(matches!(backend.solve(&p), Err(SolverError::InvalidProblem(_))));
    let mut p = small_qp();
    p.q[1] = f64::NAN;
    assert!(matches!(backend.solve(&p), Err(SolverError::NonFinite(_))));
    let mut p = small_qp();
    p.a.nzval[0] = f64::INFINITY;
    assert!(matches!(backend.solve(&p), Err(SolverError::NonFinite(_))));
    let mut p = small_qp();
    p.p = csc(2, 2, &[(0, 0, 1.0), (1, 0, 0.5), (1, 1, 1.0)]);
    assert!(matches!(backend.solve(&p), Err(SolverError::InvalidProblem(_))), "lower triangle refused");
    let mut p = small_qp();
    p.cones = vec![Cone::Soc(1), Cone::Nonneg(1)];
    assert!(matches!(backend.solve(&p), Err(SolverError::InvalidProblem(_))), "SOC of dim 1 refused");
    // and a good solve afterwards still works
    check_small_qp(backend);
}

fn check_unsupported_cones(backend: &mut dyn ConicBackend) {
    for cone in [Cone::Zero(1), Cone::Nonneg(1), Cone::Soc(2), Cone::PsdTriangle(2)] {
        let problem = ConicProblem {
            p: CscMatrix::zeros(cone.dim(), cone.dim()),
            q: vec![0.0; cone.dim()],
            a: {
                let entries: Vec<(usize, usize, f64)> = (0..cone.dim()).map(|i| (i, i, -1.0)).collect();
                csc(cone.dim(), cone.dim(), &entries)
            },
            b: vec![0.0; cone.dim()],
            cones: vec![cone],
        };
        let r = backend.solve(&problem);
        if backend.supports(&cone) && !backend.takes_semidefinite_p() {
            assert!(matches!(r, Err(SolverError::InvalidProblem(_))), "{}: singular P must be refused", backend.name());
        } else if backend.supports(&cone) {
            assert!(r.is_ok(), "{} refused a {} cone: {r:?}", backend.name(), cone.kind());
        } else {
            match r {
                Err(SolverError::UnsupportedCone { cone: c, .. }) => assert_eq!(c, cone.kind()),
                other => panic!("{} should refuse {} cones, got {other:?}", backend.name(), cone.kind()),
            }
        }
    }
}

fn check_repeated_solves(backend: &mut dyn ConicBackend, make: &mut dyn FnMut() -> Box<dyn ConicBackend>) {
    // same pattern, new values: answers must match a fresh back-end's
    for k in 0..5 {
        let mut p = small_qp();
        p.q = vec![-3.0 - k as f64, -1.0 + 0.3 * k as f64];
        p.b[0] = 1.0 + 0.5 * k as f64;
        let reused = backend.solve(&p).expect("well-formed");
        let fresh = make().solve(&p).expect("well-formed");
        assert_eq!(reused.status, fresh.status, "{}", backend.name());
        for (a, b) in reused.x.iter().zip(&fresh.x) {
            assert!(
                (a - b).abs() < 1e-7,
                "{}: reuse changed the answer: {:?} vs {:?}",
                backend.name(),
                reused.x,
                fresh.x
            );
        }
    }
}

/// Finite data of extreme scale (squares overflow `f64`): the back-end's
/// numerics may break down, which is a status of the solve (or, for a back-end
/// that needs `P` positive definite, a refusal), never a panic; the problem
/// of ordinary scale solves again afterwards.
fn check_extreme_scale(backend: &mut dyn ConicBackend) {
    let huge = 1e300;
    let psd = ConicProblem {
        p: CscMatrix::zeros(1, 1),
        q: vec![huge],
        a: csc(3, 1, &[(0, 0, -huge), (2, 0, -huge)]),
        b: vec![0.0, huge, 0.0],
        cones: vec![Cone::PsdTriangle(2)],
    };
    let qp = ConicProblem {
        p: csc(2, 2, &[(0, 0, huge), (1, 1, 1e-300)]),
        q: vec![-huge, 1.0],
        a: csc(2, 2, &[(0, 0, huge), (0, 1, huge), (1, 0, -1.0)]),
        b: vec![huge, 0.0],
        cones: vec![Cone::Nonneg(2)],
    };
    for problem in [&psd, &qp] {
        if !problem.cones.iter().all(|c| backend.supports(c)) {
            continue;
        }
        match backend.solve(problem) {
            Ok(sol) => {
                assert_eq!(sol.x.len(), problem.num_vars(), "{}", backend.name());
                if sol.status.is_solved() {
                    assert!(sol.x.iter().all(|v| v.is_finite()), "{}: solved with {:?}", backend.name(), sol.x);
                }
            }
            Err(e) => assert!(
                !backend.takes_semidefinite_p() && matches!(e, SolverError::InvalidProblem(_)),
                "{}: {e}",
                backend.name()
            ),
        }
    }
    check_small_qp(backend);
}
