//! Tests of the placement methods against brute force and closed forms.

use std::time::Instant;

use super::bound;
use super::fischer;
use super::relax;
use super::*;
use crate::dense::cholesky_logdet;

/// Small deterministic generator (xorshift64* with Box-Muller).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// Stack of K rank-q Gramians G G^T with G (s x q) standard normal.
pub(super) fn random_gramians(k: usize, s: usize, q: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
    let mut out = vec![0.0; k * s * s];
    for i in 0..k {
        let g: Vec<f64> = (0..s * q).map(|_| rng.normal()).collect();
        for r in 0..s {
            for c in 0..s {
                out[i * s * s + r * s + c] = (0..q).map(|t| g[r * q + t] * g[c * q + t]).sum();
            }
        }
    }
    out
}

fn problem(g: &[f64], k: usize, s: usize, r: f64) -> Problem {
    Problem::new(g, k, s, None, r, SINGULAR_TOL, RIDGE).unwrap()
}

/// Brute force over all subsets of size m by a fresh Cholesky each (independent of the
/// incremental enumeration).
fn brute(p: &Problem, m: usize) -> f64 {
    let mut best = f64::INFINITY;
    let k = p.k();
    for mask in 0u64..(1 << k) {
        if mask.count_ones() as usize != m {
            continue;
        }
        let set: Vec<usize> = (0..k).filter(|&i| mask >> i & 1 == 1).collect();
        best = best.min(p.cost(&set).unwrap());
    }
    best
}

#[test]
fn placement_cholesky_logdet_hand_case() {
    // [[4, 2], [2, 3]]: L = [[2, 0], [1, sqrt 2]], det = 8.
    let mut a = vec![4.0, 2.0, 2.0, 3.0];
    let v = cholesky_logdet(&mut a, 2, 0.0).unwrap();
    assert!((v - 8f64.ln()).abs() < 1e-14);
    assert!((a[0] - 2.0).abs() < 1e-15 && (a[2] - 1.0).abs() < 1e-15);
    assert!((a[3] - 2f64.sqrt()).abs() < 1e-15);
    // Singular and indefinite.
    let mut a = vec![1.0, 1.0, 1.0, 1.0];
    assert!(cholesky_logdet(&mut a, 2, 1e-12).is_none());
    let mut a = vec![1.0, 2.0, 2.0, 1.0];
    assert!(cholesky_logdet(&mut a, 2, 0.0).is_none());
}

#[test]
fn placement_cost_matches_hand_case_and_scaling() {
    // Diagonal Gramians: cost = -log prod of the summed diagonal.
    let g = vec![
        2.0, 0.0, 0.0, 0.0, // W_0 = diag(2, 0)
        0.0, 0.0, 0.0, 5.0, // W_1 = diag(0, 5)
        1.0, 0.0, 0.0, 1.0, // W_2 = I
    ];
    let p = problem(&g, 3, 2, 2.0);
    assert!((p.cost(&[0, 1]).unwrap() + 10f64.ln()).abs() < 1e-12);
    assert!((p.cost(&[0, 2]).unwrap() + 3f64.ln()).abs() < 1e-12);
    assert_eq!(p.cost(&[0]).unwrap(), f64::INFINITY);
    let ex = p.exhaustive(100).unwrap();
    // {0, 1}: diag(2, 5), det 10; {1, 2}: diag(1, 6), det 6; {0, 2}: diag(3, 1), det 3.
    assert_eq!(ex.sensors, vec![0, 1]);
    assert!((ex.cost + 10f64.ln()).abs() < 1e-12);
    assert_eq!(ex.status, Status::Optimal);
}

#[test]
fn placement_exhaustive_tiny_against_brute_force() {
    for seed in 0..5 {
        let (k, s) = (7, 4);
        let g = random_gramians(k, s, 1, seed);
        for r in 1..=4 {
            let p = problem(&g, k, s, r as f64);
            let ex = p.exhaustive(1000).unwrap();
            let want = brute(&p, r);
            if want.is_finite() {
                assert!((ex.cost - want).abs() < 1e-10, "{} vs {want}", ex.cost);
                assert_eq!(ex.sensors.len(), r);
                assert!((p.cost(&ex.sensors).unwrap() - ex.cost).abs() < 1e-12);
            } else {
                assert_eq!(ex.cost, f64::INFINITY);
                assert_eq!(ex.status, Status::Infeasible);
            }
        }
    }
}

#[test]
fn placement_concavity_bound_is_valid() {
    for seed in 0..5 {
        let (k, s) = (9, 5);
        let g = random_gramians(k, s, 2, 100 + seed);
        let p = problem(&g, k, s, 3.0);
        let opt = p.exhaustive(10_000).unwrap().cost;
        let mut rng = Rng(seed + 7);
        for _ in 0..20 {
            let beta: Vec<f64> = (0..k).map(|_| rng.uniform()).collect();
            let lb = p.concavity_bound(&beta).unwrap();
            assert!(lb <= opt + 1e-9, "bound {lb} above optimum {opt}");
        }
    }
}

#[test]
fn placement_branch_and_bound_equals_exhaustive() {
    for seed in 0..6 {
        let (k, s, r) = (14, 6, 3);
        let g = random_gramians(k, s, 2, 200 + seed);
        let p = problem(&g, k, s, r as f64);
        let ex = p.exhaustive(1_000_000).unwrap();
        let opts = BnbOptions {
            enum_factor: 0.0,
            ..BnbOptions::default()
        };
        let bb = p.branch_and_bound(opts).unwrap();
        assert_eq!(bb.status, Status::Optimal);
        assert!(
            (bb.cost - ex.cost).abs() < 1e-8,
            "{} vs {}",
            bb.cost,
            ex.cost
        );
        assert!(bb.lower_bound <= bb.cost + 1e-12);
        assert!(bb.cost - bb.lower_bound <= 1e-6 + 1e-12);
    }
}

#[test]
fn placement_greedy_never_beats_optimum_and_handles_singular() {
    let (k, s) = (10, 6);
    let g = random_gramians(k, s, 1, 42);
    let p = problem(&g, k, s, 6.0);
    let ex = p.exhaustive(10_000).unwrap();
    let gr = p.greedy(true);
    assert!(gr.cost >= ex.cost - 1e-10);
    // Rank-1 Gramians in 6 states and r = 6: every sum of fewer is singular, and greedy
    // must still find a nonsingular set.
    assert!(gr.cost.is_finite());
    let p5 = problem(&g, k, s, 5.0);
    let ex5 = p5.exhaustive(10_000).unwrap();
    assert_eq!(ex5.status, Status::Infeasible);
    let bb5 = p5.branch_and_bound(BnbOptions::default()).unwrap();
    assert_eq!(bb5.status, Status::Infeasible);
    assert_eq!(bb5.cost, f64::INFINITY);
}

#[test]
fn placement_rejects_bad_input() {
    let g = vec![1.0, 2.0, 0.0, 1.0];
    assert!(matches!(
        Problem::new(&g, 1, 2, None, 1.0, SINGULAR_TOL, RIDGE),
        Err(Error::Value { .. })
    ));
    let g = vec![1.0, 2.0, 2.0, 1.0];
    assert!(Problem::new(&g, 1, 2, None, 1.0, SINGULAR_TOL, RIDGE).is_err());
    assert!(Problem::new(&g[..3], 1, 2, None, 1.0, SINGULAR_TOL, RIDGE).is_err());
    let g = vec![1.0, 0.0, 0.0, f64::NAN];
    assert!(Problem::new(&g, 1, 2, None, 1.0, SINGULAR_TOL, RIDGE).is_err());
}

#[test]
fn placement_weighted_budget() {
    let (k, s) = (8, 4);
    let g = random_gramians(k, s, 2, 9);
    let w = [1.0, 2.0, 1.5, 1.0, 3.0, 0.5, 2.5, 1.0];
    let p = Problem::new(&g, k, s, Some(&w), 3.5, SINGULAR_TOL, RIDGE).unwrap();
    let ex = p.exhaustive(100_000).unwrap();
    // Brute force over all subsets within the budget.
    let mut best = f64::INFINITY;
    for mask in 0u64..(1 << k) {
        let set: Vec<usize> = (0..k).filter(|&i| mask >> i & 1 == 1).collect();
        if set.iter().map(|&i| w[i]).sum::<f64>() <= 3.5 {
            best = best.min(p.cost(&set).unwrap());
        }
    }
    assert!((ex.cost - best).abs() < 1e-10);
    let bb = p.branch_and_bound(BnbOptions::default()).unwrap();
    assert!((bb.cost - best).abs() < 1e-8);
    assert!(p.greedy(true).cost >= best - 1e-10);
}

#[test]
fn placement_branch_and_bound_resumes_from_its_state() {
    let (k, s, r) = (16, 6, 4);
    let g = random_gramians(k, s, 2, 77);
    let p = problem(&g, k, s, r as f64);
    let opts = BnbOptions {
        enum_factor: 0.0,
        ..BnbOptions::default()
    };
    let full = p.branch_and_bound(opts.clone()).unwrap();
    assert!(full.nodes > 6, "the test needs a search of several nodes");
    let mut part = BranchAndBound::new(
        p.clone(),
        BnbOptions {
            max_nodes: 5,
            ..opts.clone()
        },
    )
    .unwrap();
    while !part.step(f64::INFINITY) {}
    assert_eq!(part.result().status, Status::IterationLimit);
    let state = part.state();
    // the same options: still stopped, the same result
    let again = BranchAndBound::resume(p.clone(), part.options().clone(), state.clone()).unwrap();
    assert_eq!(again.result().sensors, part.result().sensors);
    assert_eq!(again.state().open, state.open);
    // lifted limit: goes on to the uninterrupted result
    let mut rest = BranchAndBound::resume(p.clone(), opts, state).unwrap();
    while !rest.step(f64::INFINITY) {}
    let done = rest.result();
    assert_eq!(
        (done.sensors.clone(), done.cost, done.nodes),
        (full.sensors, full.cost, full.nodes)
    );
    assert_eq!(done.lower_bound, full.lower_bound);
    assert_eq!(done.status, Status::Optimal);
    // a state of another problem is refused
    let other = problem(&random_gramians(k + 1, s, 2, 1), k + 1, s, r as f64);
    assert!(BranchAndBound::resume(other, BnbOptions::default(), part.state()).is_err());
}

/// Timing probe: `cargo test --release -p obscore placement_probe -- --ignored --nocapture`.
#[test]
#[ignore]
fn placement_probe() {
    for seed in 0..3 {
        let (k, s, r) = (40, 10, 5);
        let g = random_gramians(k, s, 2, 1000 + seed);
        let p = problem(&g, k, s, r as f64);
        let t = Instant::now();
        let ex = p.exhaustive(10_000_000).unwrap();
        let te = t.elapsed().as_secs_f64();
        let gr = p.greedy(true);
        let t = Instant::now();
        let bb = p.branch_and_bound(BnbOptions::default()).unwrap();
        let tb = t.elapsed().as_secs_f64();
        println!(
            "seed {seed}: exhaustive {:.6} in {te:.2}s, greedy {:.6}, bnb {:.6} lb {:.6} \
             {:?} nodes {} in {tb:.2}s",
            ex.cost, gr.cost, bb.cost, bb.lower_bound, bb.status, bb.nodes
        );
    }
}

/// Stack of Gramians of mixed ranks: candidate i has rank `qs[i % qs.len()]`.
fn mixed_gramians(k: usize, s: usize, qs: &[usize], seed: u64) -> Vec<f64> {
    let mut out = vec![0.0; k * s * s];
    for (t, &q) in qs.iter().enumerate() {
        let one = random_gramians(k, s, q, seed + 31 * t as u64);
        for i in (t..k).step_by(qs.len()) {
            out[i * s * s..(i + 1) * s * s].copy_from_slice(&one[i * s * s..(i + 1) * s * s]);
        }
    }
    out
}

/// Best scaled `log det(W_F + W_T)` over every completion `T` of the free candidates within the
/// budget `b` (brute force, a fresh Cholesky each).
fn brute_completion(p: &Problem, fixed: &[usize], free: &[usize], b: f64) -> f64 {
    let mut best = f64::NEG_INFINITY;
    let mut buf = Vec::new();
    for mask in 0u64..(1 << free.len()) {
        let t: Vec<usize> = (0..free.len()).filter(|&j| mask >> j & 1 == 1).collect();
        let w: f64 = t.iter().map(|&j| p.weights()[free[j]]).sum();
        if w > b + 1e-12 {
            continue;
        }
        let mut set = fixed.to_vec();
        set.extend(t.iter().map(|&j| free[j]));
        best = best.max(p.logdet_set(&set, 0.0, p.singular_tol, &mut buf));
    }
    best
}

/// Random nodes (fixed in, excluded, the rest free) of a problem: their bounds against the
/// brute-force best completion. Returns (nodes checked, nodes where the projected bound was
/// the one returned, sum of (natural - returned) over the projected ones).
fn check_node_bounds(p: &Problem, seed: u64, nodes: usize) -> (usize, usize, f64) {
    let k = p.k();
    let s = p.s();
    let mut rng = Rng(seed.wrapping_mul(0x2545_f491) | 1);
    let (mut checked, mut projected, mut gain) = (0, 0, 0.0);
    for _ in 0..nodes {
        let mut fixed = Vec::new();
        let mut free = Vec::new();
        let mut used = 0.0;
        let nfix = (rng.uniform() * 3.0) as usize;
        let mut perm: Vec<usize> = (0..k).collect();
        for i in 0..k {
            let j = i + ((rng.uniform() * (k - i) as f64) as usize).min(k - i - 1);
            perm.swap(i, j);
        }
        for &i in &perm {
            if fixed.len() < nfix && used + p.weights()[i] <= p.budget() - 0.5 {
                fixed.push(i);
                used += p.weights()[i];
            } else if rng.uniform() < 0.85 {
                free.push(i);
            }
        }
        fixed.sort_unstable();
        free.sort_unstable();
        let b = p.budget() - used;
        free.retain(|&i| p.weights()[i] <= b + 1e-12);
        if free.is_empty() {
            continue;
        }
        let truth = brute_completion(p, &fixed, &free, b);
        let mut base = vec![0.0; s * s];
        for &i in &fixed {
            for (x, w) in base.iter_mut().zip(p.wmat(i)) {
                *x += w;
            }
        }
        let rk: Vec<f64> = free.iter().map(|&i| p.ranks()[i] as f64).collect();
        let wf: Vec<f64> = free.iter().map(|&i| p.weights()[i]).collect();
        let rank_free = relax::knapsack_lp(&rk, &wf, p.unit_weights, b, &mut Vec::new());
        for iters in [1, 5, 60] {
            let mut x = vec![0.0; free.len()];
            let nb = p.node_bound(
                &base,
                &fixed,
                &free,
                b,
                rank_free,
                &mut x,
                bound::NodeIters::all(iters),
                f64::NEG_INFINITY,
                2,
            );
            assert!(
                nb.bound >= truth - 1e-8 * truth.abs().max(1.0),
                "node bound {} below the best completion {truth} (fixed {fixed:?}, free \
                 {free:?}, b {b}, iters {iters}, projected {})",
                nb.bound,
                nb.projected
            );
            let mut x = vec![0.0; free.len()];
            let nat = p.relax(&base, &fixed, &free, b, &mut x, iters, f64::NEG_INFINITY);
            assert!(nat.bound >= truth - 1e-8 * truth.abs().max(1.0));
            if iters == 60 && nb.projected && truth.is_finite() {
                projected += 1;
                gain += nat.bound - nb.bound;
            }
        }
        checked += 1;
    }
    (checked, projected, gain)
}

#[test]
fn placement_node_bounds_hold_on_every_subtree() {
    // (k, s, ranks, r, weights): r * rank = s (no rank excess), excess 1 and 2, mixed ranks,
    // rank-1 Gramians and weighted budgets.
    type Case = (usize, usize, &'static [usize], f64, bool);
    let cases: [Case; 7] = [
        (10, 6, &[2], 3.0, false),
        (10, 5, &[2], 3.0, false),
        (11, 6, &[2], 4.0, false),
        (10, 6, &[1, 2, 3], 3.0, false),
        (10, 4, &[1], 4.0, false),
        (10, 6, &[2], 3.5, true),
        (9, 7, &[3, 2], 3.0, false),
    ];
    let mut total_proj = 0;
    for (c, &(k, s, qs, r, weighted)) in cases.iter().enumerate() {
        for seed in 0..3u64 {
            let g = mixed_gramians(k, s, qs, 500 + 10 * c as u64 + seed);
            let wts: Vec<f64> = (0..k).map(|i| 0.5 + (i % 4) as f64 * 0.5).collect();
            let w = weighted.then_some(&wts[..]);
            let p = Problem::new(&g, k, s, w, r, SINGULAR_TOL, RIDGE).unwrap();
            let (checked, projected, gain) = check_node_bounds(&p, seed + 3 * c as u64, 25);
            assert!(checked > 10);
            total_proj += projected;
            if qs == [2] && !weighted && (r as usize) * 2 == s {
                // no rank excess: the projected bound is used and tighter
                assert!(projected > 0 && gain > 0.0, "case {c}: {projected} {gain}");
            }
        }
    }
    assert!(total_proj > 30);
}

/// All completions (positions into `free`) within the budget with their scaled `log det`.
fn all_completions(p: &Problem, fixed: &[usize], free: &[usize], b: f64) -> Vec<(Vec<usize>, f64)> {
    let mut out = Vec::new();
    let mut buf = Vec::new();
    for mask in 0u64..(1 << free.len()) {
        let t: Vec<usize> = (0..free.len()).filter(|&j| mask >> j & 1 == 1).collect();
        if t.iter().map(|&j| p.weights()[free[j]]).sum::<f64>() > b + 1e-12 {
            continue;
        }
        let mut set = fixed.to_vec();
        set.extend(t.iter().map(|&j| free[j]));
        let v = p.logdet_set(&set, 0.0, p.singular_tol, &mut buf);
        out.push((t, v));
    }
    out
}

#[test]
fn placement_fixing_never_removes_a_good_completion() {
    let cases: [(usize, usize, &[usize], f64, bool); 4] = [
        (11, 6, &[2], 3.0, false),
        (11, 5, &[2], 3.0, false),
        (10, 6, &[1, 2], 4.0, false),
        (10, 6, &[2], 3.5, true),
    ];
    let (mut fixed0, mut fixed1) = (0, 0);
    for (c, &(k, s, qs, r, weighted)) in cases.iter().enumerate() {
        for seed in 0..4u64 {
            let g = mixed_gramians(k, s, qs, 900 + 10 * c as u64 + seed);
            let wts: Vec<f64> = (0..k).map(|i| 0.5 + (i % 4) as f64 * 0.5).collect();
            let p = Problem::new(
                &g,
                k,
                s,
                weighted.then_some(&wts[..]),
                r,
                SINGULAR_TOL,
                RIDGE,
            )
            .unwrap();
            let mut rng = Rng(seed * 77 + c as u64 + 1);
            for _ in 0..12 {
                let nfix = (rng.uniform() * 2.0) as usize;
                let fixed: Vec<usize> = (0..nfix).map(|t| (t * 5 + seed as usize) % k).collect();
                let used: f64 = fixed.iter().map(|&i| p.weights()[i]).sum();
                let b = p.budget() - used;
                let free: Vec<usize> = (0..k)
                    .filter(|i| !fixed.contains(i) && p.weights()[*i] <= b + 1e-12)
                    .filter(|_| rng.uniform() < 0.9)
                    .collect();
                let comps = all_completions(&p, &fixed, &free, b);
                let truth = comps.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
                if !truth.is_finite() {
                    continue;
                }
                let mut base = vec![0.0; s * s];
                for &i in &fixed {
                    for (x, w) in base.iter_mut().zip(p.wmat(i)) {
                        *x += w;
                    }
                }
                let rk: Vec<f64> = free.iter().map(|&i| p.ranks()[i] as f64).collect();
                let wf: Vec<f64> = free.iter().map(|&i| p.weights()[i]).collect();
                let rank_free = relax::knapsack_lp(&rk, &wf, p.unit_weights, b, &mut Vec::new());
                for iters in [3, 60] {
                    let mut x = vec![0.0; free.len()];
                    let nb = p.node_bound(
                        &base,
                        &fixed,
                        &free,
                        b,
                        rank_free,
                        &mut x,
                        bound::NodeIters::all(iters),
                        f64::NEG_INFINITY,
                        2,
                    );
                    for slack in [1e-9, 0.3, 1.0] {
                        let level = truth - slack;
                        let (out, inn) =
                            bound::fixings(nb.lin_const, &nb.lin, &wf, p.unit_weights, b, level);
                        fixed0 += out.len();
                        fixed1 += inn.len();
                        for (t, v) in &comps {
                            if *v >= level {
                                assert!(out.iter().all(|j| !t.contains(j)), "excluded a good one");
                                assert!(inn.iter().all(|j| t.contains(j)), "forced a bad one");
                            }
                        }
                    }
                }
            }
        }
    }
    // the test must exercise both rules
    assert!(
        fixed0 > 50 && fixed1 > 5,
        "fixed to 0: {fixed0}, to 1: {fixed1}"
    );
}

#[test]
fn placement_branch_and_bound_equals_exhaustive_with_rank_excess_and_weights() {
    let cases: [(usize, usize, &[usize], f64, bool); 5] = [
        (16, 6, &[2], 3.0, false),
        (16, 5, &[2], 3.0, false),
        (14, 7, &[2], 4.0, false),
        (14, 6, &[1, 2, 3], 3.0, false),
        (13, 6, &[2], 3.5, true),
    ];
    for (c, &(k, s, qs, r, weighted)) in cases.iter().enumerate() {
        for seed in 0..3u64 {
            let g = mixed_gramians(k, s, qs, 1300 + 10 * c as u64 + seed);
            let wts: Vec<f64> = (0..k).map(|i| 0.5 + (i % 4) as f64 * 0.5).collect();
            let p = Problem::new(
                &g,
                k,
                s,
                weighted.then_some(&wts[..]),
                r,
                SINGULAR_TOL,
                RIDGE,
            )
            .unwrap();
            let ex = p.exhaustive(10_000_000).unwrap();
            let opts = BnbOptions {
                enum_factor: 0.0,
                ils_rounds: 0,
                ..BnbOptions::default()
            };
            let bb = p.branch_and_bound(opts).unwrap();
            assert_eq!(bb.status, ex.status, "case {c} seed {seed}");
            assert!(
                (bb.cost - ex.cost).abs() < 1e-8,
                "{} vs {}",
                bb.cost,
                ex.cost
            );
            assert!(bb.lower_bound <= ex.cost + 1e-9);
        }
    }
}

/// Probe of a larger search: `PROBE="k s r seconds node_iters [max_excess max_nodes
/// fischer_iters root_fischer_iters fischer_relax_iters]" cargo test --release -p obscore placement_probe_large --
/// --ignored --nocapture`.
#[test]
#[ignore]
fn placement_probe_large() {
    let spec = std::env::var("PROBE").unwrap_or_else(|_| "200 20 10 20 40".into());
    let v: Vec<f64> = spec
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let (k, s, r) = (v[0] as usize, v[1] as usize, v[2]);
    for seed in 0..1 {
        let g = random_gramians(k, s, 2, 5000 + seed);
        let p = problem(&g, k, s, r);
        let t = Instant::now();
        let gr = p.greedy(true);
        let bb = p
            .branch_and_bound(BnbOptions {
                time_limit: v[3],
                node_iters: v[4] as usize,
                max_excess: v.get(5).map_or(bound::MAX_EXCESS, |&m| m as usize),
                max_nodes: v.get(6).map_or(u64::MAX, |&m| m as u64),
                fischer_iters: v.get(7).map_or(20, |&m| m as usize),
                root_fischer_iters: v.get(8).map_or(300, |&m| m as usize),
                fischer_relax_iters: v.get(9).map_or(3, |&m| m as usize),
                ..BnbOptions::default()
            })
            .unwrap();
        println!(
            "seed {seed}: greedy {:.4} bnb {:.4} lb {:.4} gap {:.4} {:?} nodes {} in {:.1}s; first \
             incumbent {:?}",
            gr.cost,
            bb.cost,
            bb.lower_bound,
            bb.cost - bb.lower_bound,
            bb.status,
            bb.nodes,
            t.elapsed().as_secs_f64(),
            bb.history.first()
        );
    }
}

#[test]
fn placement_branch_and_bound_is_independent_of_the_thread_count() {
    // Large enough for batches of parallel node evaluations and parallel loops inside them.
    let (k, s, r) = (120, 12, 6);
    let g = random_gramians(k, s, 2, 4242);
    let p = problem(&g, k, s, r as f64);
    let opts = BnbOptions {
        max_nodes: 400,
        ..BnbOptions::default()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut bb = BranchAndBound::new(p.clone(), opts.clone()).unwrap();
            while !bb.step(f64::INFINITY) {}
            (bb.result(), bb.state().open)
        })
    };
    let (one, open1) = run(1);
    assert!(
        one.nodes >= 100,
        "the search must branch: {} nodes",
        one.nodes
    );
    for threads in [2, 3] {
        let (other, open) = run(threads);
        assert_eq!(other.sensors, one.sensors);
        assert_eq!(other.cost.to_bits(), one.cost.to_bits());
        assert_eq!(other.lower_bound.to_bits(), one.lower_bound.to_bits());
        assert_eq!((other.nodes, other.status), (one.nodes, one.status));
        assert_eq!(open, open1);
    }
}

/// Every completion's scaled `log det` over all subsets of `0..k` within the budget.
fn every_completion(p: &Problem) -> Vec<(Vec<usize>, f64)> {
    let free: Vec<usize> = (0..p.k()).collect();
    all_completions(p, &[], &free, p.budget())
}

#[test]
fn placement_fischer_bound_holds_and_starts_below_the_concavity_bound() {
    // (k, s, ranks, r, weighted): every completion has rank <= s (no excess).
    type Case = (usize, usize, &'static [usize], f64, bool);
    let cases: [Case; 5] = [
        (10, 6, &[2], 3.0, false),
        (11, 8, &[2], 4.0, false),
        (10, 6, &[1, 2], 3.0, false),
        (10, 4, &[1], 4.0, false),
        (10, 6, &[2], 3.0, true),
    ];
    let mut tighter = 0;
    for (c, &(k, s, qs, r, weighted)) in cases.iter().enumerate() {
        for seed in 0..4u64 {
            let g = mixed_gramians(k, s, qs, 900 + 10 * c as u64 + seed);
            // weights 1 or 1.5 with budget r: still at most r members, so rank <= s
            let wts: Vec<f64> = (0..k).map(|i| if i % 3 == 0 { 1.5 } else { 1.0 }).collect();
            let w = weighted.then_some(&wts[..]);
            let p = Problem::new(&g, k, s, w, r, SINGULAR_TOL, RIDGE).unwrap();
            let comps = every_completion(&p);
            let truth = comps.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
            let free: Vec<usize> = (0..k).collect();
            let mut rng = Rng(seed + 77);
            let x: Vec<f64> = (0..k).map(|_| 0.1 + 0.5 * rng.uniform()).collect();
            // the concavity bound at the same M0 = Σ x_j W_j (unit weights: top-r traces)
            let mut l = vec![0.0; s * s];
            for (j, &xj) in x.iter().enumerate() {
                for (a, wv) in l.iter_mut().zip(p.wmat(j)) {
                    *a += xj * wv;
                }
            }
            let logdet_m0 = cholesky_logdet(&mut l, s, 0.0).unwrap();
            let traces = p.traces(&l);
            let lin = relax::knapsack_lp(
                &traces,
                p.weights(),
                p.unit_weights,
                p.budget(),
                &mut Vec::new(),
            );
            let concavity = logdet_m0 - s as f64 + lin;
            let mut previous = f64::INFINITY;
            for iters in [0, 3, 30, 200] {
                let fb = p
                    .fischer(&free, p.budget(), &x, iters, f64::NEG_INFINITY)
                    .unwrap();
                let tol = 1e-9 * truth.abs().max(1.0);
                assert!(
                    fb.bound >= truth - tol,
                    "case {c} seed {seed} iters {iters}: Fischer {} below the optimum {truth}",
                    fb.bound
                );
                assert!(
                    fb.bound <= previous + 1e-12,
                    "more steps never raise the bound"
                );
                previous = fb.bound;
                if iters == 0 {
                    assert!(
                        fb.bound <= concavity + 1e-9,
                        "case {c}: Fischer {} above the concavity bound {concavity} at M0",
                        fb.bound
                    );
                }
                // its linear form bounds every single completion and gives the bound
                let kp = relax::knapsack_lp(
                    &fb.lin,
                    p.weights(),
                    p.unit_weights,
                    p.budget(),
                    &mut Vec::new(),
                );
                assert!(fb.lin_const + kp >= fb.bound - 1e-9);
                for (t, v) in &comps {
                    let sum: f64 = t.iter().map(|&j| fb.lin[j]).sum();
                    assert!(
                        fb.lin_const + sum >= v - tol,
                        "linear form below a completion"
                    );
                }
            }
            if previous < concavity - 1e-3 {
                tighter += 1;
            }
        }
    }
    assert!(
        tighter >= 15,
        "the descent tightens the bound: {tighter} of 20"
    );
}

#[test]
fn placement_fischer_bound_is_exact_for_a_single_completion() {
    // Three rank-2 candidates in 6 dimensions, all three chosen: min over Λ of the bound is
    // log det(W_1 + W_2 + W_3) (Λ = W_T⁻¹ makes Fischer's inequality an equality).
    for seed in 0..5 {
        let (k, s) = (3, 6);
        let g = random_gramians(k, s, 2, 1300 + seed);
        let p = problem(&g, k, s, 3.0);
        let truth = -p.cost(&[0, 1, 2]).unwrap() - p.log_scale();
        let fb = p
            .fischer(&[0, 1, 2], 3.0, &[0.2, 0.9, 0.5], 400, f64::NEG_INFINITY)
            .unwrap();
        assert!(fb.bound >= truth - 1e-9);
        assert!(
            fb.bound - truth < 1e-6,
            "seed {seed}: {} against {truth}",
            fb.bound
        );
    }
}

#[test]
fn placement_exact_rank_knapsack_against_brute_force() {
    let mut rng = Rng(4711);
    for case in 0..300 {
        let n = 3 + case % 6;
        let d = 2 + case % 5;
        let uniform = case % 3 == 0;
        let unit = case % 2 == 0;
        let rho: Vec<usize> = (0..n)
            .map(|_| {
                if uniform {
                    1 + d % 2
                } else {
                    1 + (rng.uniform() * 3.0) as usize
                }
            })
            .collect();
        let c: Vec<f64> = (0..n).map(|_| 4.0 * rng.normal()).collect();
        let w: Vec<f64> = (0..n)
            .map(|_| if unit { 1.0 } else { 0.5 + rng.uniform() })
            .collect();
        let b = if unit {
            (1 + case % 4) as f64
        } else {
            1.0 + 3.0 * rng.uniform()
        };
        let mut best = f64::NEG_INFINITY;
        for mask in 0u32..(1 << n) {
            let t: Vec<usize> = (0..n).filter(|&j| mask >> j & 1 == 1).collect();
            let rank: usize = t.iter().map(|&j| rho[j]).sum();
            let cost: f64 = t.iter().map(|&j| w[j]).sum();
            if rank == d && cost <= b + 1e-12 {
                best = best.max(t.iter().map(|&j| c[j]).sum());
            }
        }
        let (v, alpha) = fischer::exact_rank_knapsack(
            &c,
            &rho,
            &w,
            unit,
            b,
            d,
            &mut Vec::new(),
            &mut Vec::new(),
        );
        assert!(
            v >= best - 1e-9,
            "case {case}: {v} below the best set {best}"
        );
        if uniform && unit {
            let same = v == best || (v - best).abs() <= 1e-12 * (1.0 + best.abs());
            assert!(same, "case {case}: the top-m sum {v} is exact ({best})");
        }
        if v.is_finite() {
            // the α returned reproduces the value through the shifted knapsack
            let shifted: Vec<f64> = (0..n).map(|j| c[j] - alpha * rho[j] as f64).collect();
            let kp = relax::knapsack_lp(&shifted, &w, unit, b, &mut Vec::new());
            assert!(
                (alpha * d as f64 + kp - v).abs() <= 1e-9 * (1.0 + v.abs()),
                "case {case}"
            );
        }
    }
}

#[test]
fn placement_scaled_projection_against_bisection() {
    // The breakpoint walk against a plain bisection on the multiplier, and the optimality
    // conditions: feasible, and the budget is used up when the projection moves y.
    let mut rng = Rng(99);
    for case in 0..400 {
        let n = 1 + case % 30;
        let y: Vec<f64> = (0..n).map(|_| 1.5 * rng.normal() + 0.3).collect();
        let d: Vec<f64> = (0..n).map(|_| 0.1 + 3.0 * rng.uniform()).collect();
        let w: Vec<f64> = (0..n)
            .map(|j| {
                if case % 2 == 0 {
                    1.0
                } else {
                    0.5 + j as f64 % 3.0
                }
            })
            .collect();
        let b = 0.2 + rng.uniform() * n as f64 * 0.5;
        let mut x = vec![0.0; n];
        relax::scaled_projection(&y, &d, &w, b, &mut x, &mut Vec::new());
        let at = |lam: f64| -> Vec<f64> {
            (0..n)
                .map(|j| (y[j] - lam * w[j] / d[j]).clamp(0.0, 1.0))
                .collect()
        };
        let used = |x: &[f64]| -> f64 { x.iter().zip(&w).map(|(a, c)| a * c).sum() };
        let want = if used(&at(0.0)) <= b {
            at(0.0)
        } else {
            let (mut lo, mut hi) = (0.0, 1e6);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if used(&at(mid)) > b {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            at(hi)
        };
        assert!(used(&x) <= b + 1e-12, "case {case}: infeasible");
        for j in 0..n {
            assert!(
                (x[j] - want[j]).abs() <= 1e-9,
                "case {case}: {} vs {}",
                x[j],
                want[j]
            );
        }
    }
}

#[test]
fn placement_whitening_gathered_and_per_candidate_agree() {
    // The relaxation's traces tr(M⁻¹ W_j), tr((M⁻¹ W_j)²): one product over the gathered
    // factors (serial and in blocks) against the per-candidate solves, and against the
    // definition with an explicit inverse.
    let (k, s) = (600, 7);
    let g = mixed_gramians(k, s, &[1, 2, 3], 77);
    let p = problem(&g, k, s, 3.0);
    let free: Vec<usize> = (0..k).filter(|i| i % 5 != 0).collect();
    let mut m = vec![0.0; s * s];
    for &i in &free {
        for (a, w) in m.iter_mut().zip(p.wmat(i)) {
            *a += 0.01 * w;
        }
    }
    let mut l = m.clone();
    cholesky_logdet(&mut l, s, 0.0).unwrap();
    let n = free.len();
    let run = |gather_max: usize, par: bool| {
        let (mut gv, mut hv) = (vec![0.0; n], vec![0.0; n]);
        let mut w = relax::Whitening::new(&p, &free, gather_max);
        w.traces(&p, &l, &free, par, &mut gv, &mut hv);
        (gv, hv)
    };
    let (g0, h0) = run(0, false);
    // M⁻¹ by solving with the factor, then the traces by their definition
    let mut minv = vec![0.0; s * s];
    for c in 0..s {
        let mut e = vec![0.0; s];
        e[c] = 1.0;
        crate::dense::forward_solve(&l, s, &mut e);
        for r in (0..s).rev() {
            let v = e[r] - (r + 1..s).map(|t| l[t * s + r] * e[t]).sum::<f64>();
            e[r] = v / l[r * s + r];
        }
        for r in 0..s {
            minv[r * s + c] = e[r];
        }
    }
    for (t, &i) in free.iter().enumerate() {
        let w = p.wmat(i);
        let mut a = vec![0.0; s * s]; // M⁻¹ W
        for r in 0..s {
            for c in 0..s {
                a[r * s + c] = (0..s).map(|q| minv[r * s + q] * w[q * s + c]).sum();
            }
        }
        let tr: f64 = (0..s).map(|r| a[r * s + r]).sum();
        let tr2: f64 = (0..s)
            .flat_map(|r| (0..s).map(move |c| (r, c)))
            .map(|(r, c)| a[r * s + c] * a[c * s + r])
            .sum();
        assert!(
            (g0[t] - tr).abs() <= 1e-9 * (1.0 + tr.abs()),
            "trace of {i}"
        );
        assert!(
            (h0[t] - tr2).abs() <= 1e-9 * (1.0 + tr2.abs()),
            "squared trace of {i}"
        );
    }
    for (gather_max, par) in [
        (0, true),
        (relax::GATHER_MAX, false),
        (relax::GATHER_MAX, true),
    ] {
        let (g1, h1) = run(gather_max, par);
        for t in 0..n {
            assert!((g1[t] - g0[t]).abs() <= 1e-12 * (1.0 + g0[t].abs()));
            assert!((h1[t] - h0[t]).abs() <= 1e-12 * (1.0 + h0[t].abs()));
        }
    }
}
