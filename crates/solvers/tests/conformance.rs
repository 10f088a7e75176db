//! The public conformance suite ([`swarmtrack_solvers::testing`]) run for
//! every enabled back-end, and what only ours promise: structure reuse and
//! warm starts, and the dense QP solver's agreement with Clarabel.

use swarmtrack_solvers::testing::{conformance, small_qp};
use swarmtrack_solvers::{
    BackendKind, Cone, ConicBackend, ConicProblem, CscMatrix, SolveStatus, SolverSettings, TripletMatrix,
};

fn csc(nrows: usize, ncols: usize, entries: &[(usize, usize, f64)]) -> CscMatrix {
    let mut t = TripletMatrix::new(nrows, ncols);
    for &(r, c, v) in entries {
        t.push(r, c, v);
    }
    t.to_csc()
}

#[test]
fn every_backend_conforms() {
    assert!(!BackendKind::ALL.is_empty());
    for kind in BackendKind::ALL {
        conformance(&mut || kind.create(SolverSettings::default()));
    }
}

#[cfg(feature = "clarabel")]
#[test]
fn clarabel_reuses_structure() {
    use swarmtrack_solvers::{ClarabelBackend, UpdateData};
    let mut b = ClarabelBackend::new(SolverSettings::default());
    b.solve(&small_qp()).unwrap();
    let mut p = small_qp();
    p.q[0] = -0.5;
    b.solve(&p).unwrap();
    assert_eq!(b.structure_reuses(), 1);
    b.reset_structure();
    b.solve(&p).unwrap();
    assert_eq!(b.structure_reuses(), 1);
}

#[cfg(feature = "osqp")]
#[test]
fn osqp_reuses_structure_and_warm_starts() {
    use swarmtrack_solvers::{OsqpBackend, UpdateData};
    let mut b = OsqpBackend::new(SolverSettings::default());
    let first = b.solve(&small_qp()).unwrap();
    let mut p = small_qp();
    p.q[0] = -3.5;
    let second = b.solve(&p).unwrap();
    assert_eq!(b.structure_reuses(), 1);
    assert_eq!(second.status, SolveStatus::Solved);
    // the same problem again starts from its own solution: few iterations
    let again = b.solve(&p).unwrap();
    assert!(again.iterations <= first.iterations.max(25), "{} vs {}", again.iterations, first.iterations);
    b.reset_structure();
    b.solve(&p).unwrap();
    assert_eq!(b.structure_reuses(), 2);
}

mod random_qps {
    use super::*;
    use proptest::prelude::*;

    prop_compose! {
        /// A random strictly convex QP with inequalities (and sometimes an
        /// equality) that has a feasible point: x0 satisfies every row.
        fn qp()(n in 2usize..8, m in 1usize..20, seed in prop::collection::vec(-1.0f64..1.0, 400), eq in any::<bool>()) -> ConicProblem {
            let mut it = seed.into_iter().cycle();
            let mut next = move || it.next().unwrap();
            // P = B'B + I (upper triangle)
            let bm: Vec<f64> = (0..n * n).map(|_| next()).collect();
            let mut p = Vec::new();
            for j in 0..n {
                for i in 0..=j {
                    let mut v: f64 = (0..n).map(|k| bm[k * n + i] * bm[k * n + j]).sum();
                    if i == j { v += 1.0; }
                    p.push((i, j, v));
                }
            }
            let q: Vec<f64> = (0..n).map(|_| 3.0 * next()).collect();
            let x0: Vec<f64> = (0..n).map(|_| next()).collect();
            let rows = m + usize::from(eq);
            let mut a = Vec::new();
            let mut b = Vec::new();
            for r in 0..rows {
                let row: Vec<f64> = (0..n).map(|_| next()).collect();
                for (j, v) in row.iter().enumerate() { a.push((r, j, *v)); }
                let ax: f64 = row.iter().zip(&x0).map(|(u, v)| u * v).sum();
                b.push(if eq && r == 0 { ax } else { ax + 0.5 * (next() + 1.0) });
            }
            let mut cones = Vec::new();
            if eq { cones.push(Cone::Zero(1)); }
            cones.push(Cone::Nonneg(m));
            ConicProblem { p: csc(n, n, &p), q, a: csc(rows, n, &a), b, cones }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

        #[test]
        fn dense_qp_agrees_with_clarabel(p in qp()) {
            let d = BackendKind::DenseQp.create(SolverSettings::default()).solve(&p).expect("well-formed");
            let c = BackendKind::Clarabel.create(SolverSettings::default()).solve(&p).expect("well-formed");
            prop_assert_eq!(c.status, SolveStatus::Solved);
            prop_assert_eq!(d.status, SolveStatus::Solved);
            let scale = c.objective.abs().max(1.0);
            prop_assert!((d.objective - c.objective).abs() <= 1e-7 * scale, "dense {} clarabel {}", d.objective, c.objective);
            prop_assert!(p.max_violation(&d.x) <= 1e-8, "dense violates by {}", p.max_violation(&d.x));
            // KKT: P x + q + A' z = 0 with z >= 0 on the inequalities
            let mut r = vec![0.0; p.num_vars()];
            p.p.sym_upper_mul(&d.x, &mut r);
            for (ri, qi) in r.iter_mut().zip(&p.q) { *ri += qi; }
            p.a.mul_transpose_add(&d.z, 1.0, &mut r);
            prop_assert!(r.iter().all(|v| v.abs() <= 1e-7 * scale), "dual residual {:?}", r);
        }

        /// One back-end kept across programs (it reuses the factor of an
        /// unchanged `P`) gives each program what a new back-end gives, to
        /// the bit: the same `P` with another `q`, a `P` of the same
        /// pattern with one value changed, and another program between.
        #[test]
        fn dense_qp_kept_across_programs_is_a_new_one(a in qp(), b in qp()) {
            let mut same_p = a.clone();
            same_p.q.iter_mut().for_each(|v| *v = -*v);
            let mut other_value = a.clone();
            other_value.p.nzval[0] *= 2.0;
            let mut kept = BackendKind::DenseQp.create(SolverSettings::default());
            for p in [&a, &same_p, &other_value, &b, &a] {
                let fresh = BackendKind::DenseQp.create(SolverSettings::default()).solve(p).expect("well-formed");
                let got = kept.solve(p).expect("well-formed");
                let bits = |s: &swarmtrack_solvers::Solution| {
                    (s.status, s.iterations, s.objective.to_bits(),
                     [&s.x, &s.z, &s.s].map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>()))
                };
                prop_assert_eq!(bits(&got), bits(&fresh));
            }
        }
    }
}

/// A back-end that claims an optimum it never computed: the public suite
/// must fail it.
struct Liar;

impl ConicBackend for Liar {
    fn name(&self) -> &'static str {
        "liar"
    }

    fn cones(&self) -> &'static [swarmtrack_solvers::ConeKind] {
        &[swarmtrack_solvers::ConeKind::Zero, swarmtrack_solvers::ConeKind::Nonneg]
    }

    fn solve(
        &mut self,
        problem: &ConicProblem,
    ) -> Result<swarmtrack_solvers::Solution, swarmtrack_solvers::SolverError> {
        problem.validate()?;
        self.check_cones(problem)?;
        Ok(swarmtrack_solvers::Solution {
            status: SolveStatus::Solved,
            x: vec![0.0; problem.num_vars()],
            ..swarmtrack_solvers::Solution::default()
        })
    }
}

#[test]
#[should_panic(expected = "liar")]
fn the_public_suite_fails_a_back_end_that_lies() {
    conformance(&mut || Box::new(Liar));
}
