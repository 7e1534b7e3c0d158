//! Exact best-first branch and bound for (6.10) (see [`BranchAndBound`]).

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Instant;

use rayon::prelude::*;

use super::bound::{self, NodeIters};
use super::relax::knapsack_lp;
use super::{HistoryEntry, Placement, Problem, Status, GAP_TOL};
use crate::dense::cholesky_logdet;
use crate::error::{Error, Result};

/// Options of [`BranchAndBound`].
#[derive(Clone, Debug)]
pub struct BnbOptions {
    /// Absolute optimality tolerance in nats: a node is pruned when its bound is below the
    /// incumbent's `log det` plus this.
    pub gap_tol: f64,
    /// Wall-clock limit in seconds (`inf`: none).
    pub time_limit: f64,
    /// Limit on evaluated nodes.
    pub max_nodes: u64,
    /// Decision mode: stop as soon as a set with cost `<= target` is found, and prune every
    /// node whose bound shows that it cannot reach it.
    pub target: Option<f64>,
    /// Ascent iterations for the root relaxation and for the other nodes.
    pub root_iters: usize,
    pub node_iters: usize,
    /// Descent steps of the Fischer bound ([`super::fischer`]) at the root and at the other
    /// nodes, where it applies (no rank excess); 0: not used.
    pub root_fischer_iters: usize,
    pub fischer_iters: usize,
    /// Ascent iterations of the relaxation at the nodes (other than the root) where the Fischer
    /// bound applies: there the relaxation only supplies the descent's starting point and the
    /// branching values, and the bound comes from the descent.
    pub fischer_relax_iters: usize,
    /// A node is enumerated instead of bounded when enumerating its completions costs less
    /// than this many times one bound computation.
    pub enum_factor: f64,
    /// Initial incumbent (default: greedy and swap local search, then `ils_rounds` rounds of
    /// iterated local search).
    pub initial: Option<Vec<usize>>,
    pub ils_rounds: usize,
    /// Randomised roundings of the root relaxation, each improved by the swap local search
    /// (exchange moves with determinant-lemma gains), offered as incumbents.
    pub roundings: usize,
    /// Use the projected bound of [`super::bound::Projected`] where it applies (else only the
    /// concavity bound of the full node).
    pub projected: bool,
    /// Variable fixing from the node bounds ([`super::bound::fixings`]).
    pub fixing: bool,
    /// Largest rank excess at which the projected bound is tried (then beside the concavity
    /// bound, keeping the smaller).
    pub max_excess: usize,
    /// Open nodes branched on together (their children evaluated in parallel); a constant of
    /// the search, never the thread count, so results do not depend on the threads.
    pub batch: usize,
}

impl BnbOptions {
    /// The search as it was before the projected bound, the fixing, the batches and the
    /// roundings (the benchmark's baseline).
    pub fn plain() -> BnbOptions {
        BnbOptions {
            roundings: 0,
            projected: false,
            fixing: false,
            root_fischer_iters: 0,
            fischer_iters: 0,
            fischer_relax_iters: 0,
            batch: 1,
            ..BnbOptions::default()
        }
    }
}

impl Default for BnbOptions {
    fn default() -> Self {
        BnbOptions {
            gap_tol: GAP_TOL,
            time_limit: f64::INFINITY,
            max_nodes: u64::MAX,
            target: None,
            root_iters: 400,
            node_iters: 40,
            root_fischer_iters: 300,
            fischer_iters: 20,
            fischer_relax_iters: 3,
            enum_factor: 4.0,
            initial: None,
            ils_rounds: 100,
            roundings: 24,
            projected: true,
            fixing: true,
            max_excess: bound::MAX_EXCESS,
            batch: BATCH,
        }
    }
}

struct Node {
    bound: f64,
    depth: u32,
    seq: u64,
    fixed: Vec<u32>,
    excluded: Vec<u64>,
    x: Vec<f32>,
}

impl PartialEq for Node {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Node {
    /// Best bound first, then deeper, then older.
    fn cmp(&self, other: &Self) -> Ordering {
        self.bound
            .total_cmp(&other.bound)
            .then(self.depth.cmp(&other.depth))
            .then(other.seq.cmp(&self.seq))
    }
}

fn check_options(opts: &BnbOptions) -> Result<()> {
    if !(opts.gap_tol.is_finite() && opts.gap_tol >= 0.0) {
        return Err(Error::value(
            "gap_tol",
            format!("must be finite and >= 0, got {}", opts.gap_tol),
        ));
    }
    if opts.time_limit.is_nan() || opts.time_limit <= 0.0 {
        return Err(Error::value(
            "time_limit",
            format!("must be > 0, got {}", opts.time_limit),
        ));
    }
    if opts.batch == 0 {
        return Err(Error::value("batch", "must be >= 1"));
    }
    if let Some(t) = opts.target {
        if t.is_nan() {
            return Err(Error::value("max_cost", "must not be NaN"));
        }
    }
    Ok(())
}

/// The scaled `log det` a target cost corresponds to.
fn target_logdet(p: &Problem, opts: &BnbOptions) -> Option<f64> {
    opts.target.map(|t| {
        if p.log_scale == f64::NEG_INFINITY {
            f64::INFINITY
        } else {
            -t - p.log_scale
        }
    })
}

fn bit(bits: &[u64], i: usize) -> bool {
    bits[i / 64] >> (i % 64) & 1 == 1
}

/// Default of [`BnbOptions::batch`]: nodes popped from the heap and branched on together; their
/// children are evaluated in parallel against the same incumbent and merged in order, so the
/// search does not depend on the number of threads (a constant, never the thread count).
pub const BATCH: usize = 8;

/// A node to evaluate: its fixings, the parent's relaxed point and bound.
struct Child {
    fixed: Vec<u32>,
    excluded: Vec<u64>,
    depth: u32,
    warm: Vec<f32>,
    parent_bound: f64,
    iters: NodeIters,
}

/// What evaluating one node produced.
struct Eval {
    nodes: u64,
    /// Improved incumbents found (already improved by the local search), in order.
    offers: Vec<(f64, Vec<usize>)>,
    /// The largest bound of the subtrees closed.
    closed: f64,
    node: Option<Node>,
}

/// The read-only context of a node evaluation: the problem, the options and a snapshot of the
/// incumbent (improved only by what this evaluation finds), so that evaluations run in parallel.
struct Ctx<'a> {
    p: &'a Problem,
    opts: &'a BnbOptions,
    target_logdet: Option<f64>,
    best: f64,
    out: Eval,
}

/// A set offered as incumbent, sorted and, with `search`, improved by the swap local search:
/// its log det (never below `v`) and the set.
fn polish(p: &Problem, v: f64, mut set: Vec<usize>, search: bool) -> (f64, Vec<usize>) {
    set.sort_unstable();
    let mut v = v;
    if search && v.is_finite() {
        let mut evals = 0;
        p.local_search(&mut set, &mut evals);
        let mut buf = Vec::new();
        v = v.max(p.logdet_set(&set, 0.0, p.singular_tol, &mut buf));
    }
    (v, set)
}

impl Ctx<'_> {
    fn level(&self) -> f64 {
        match self.target_logdet {
            Some(t) => t,
            None => self.best + self.opts.gap_tol,
        }
    }

    fn offer(&mut self, v: f64, set: Vec<usize>, search: bool) {
        if v > self.best {
            let (v, set) = polish(self.p, v, set, search);
            self.best = v;
            self.out.offers.push((v, set));
        }
    }

    fn close(&mut self, v: f64) {
        if v > self.out.closed {
            self.out.closed = v;
        }
    }

    /// Evaluates a node: closes it (returns `None`) or returns it with its bound.
    fn evaluate(
        &mut self,
        fixed: Vec<u32>,
        excluded: Vec<u64>,
        depth: u32,
        warm: &[f32],
        parent_bound: f64,
        iters: NodeIters,
    ) -> Option<Node> {
        self.out.nodes += 1;
        let p = &self.p;
        let s = p.s;
        let ss = s * s;
        let used: f64 = fixed.iter().map(|&i| p.weights[i as usize]).sum();
        let b = p.budget - used;
        let mut isfixed = vec![false; p.k];
        for &i in &fixed {
            isfixed[i as usize] = true;
        }
        let free: Vec<usize> = (0..p.k)
            .filter(|&i| !isfixed[i] && !bit(&excluded, i) && p.weights[i] <= b + 1e-12)
            .collect();
        let fixed_us: Vec<usize> = fixed.iter().map(|&i| i as usize).collect();
        let mut base = vec![0.0; ss];
        for &i in &fixed_us {
            for (x, w) in base.iter_mut().zip(p.wmat(i)) {
                *x += w;
            }
        }
        if free.is_empty() {
            let mut l = base.clone();
            let v = cholesky_logdet(&mut l, s, p.singular_tol).unwrap_or(f64::NEG_INFINITY);
            self.offer(v, fixed_us, false);
            self.close(v);
            return None;
        }
        // Rank count.
        let rank_fixed: usize = fixed_us.iter().map(|&i| p.ranks[i]).sum();
        let rk: Vec<f64> = free.iter().map(|&i| p.ranks[i] as f64).collect();
        let wf: Vec<f64> = free.iter().map(|&i| p.weights[i]).collect();
        let mut order = Vec::new();
        let rank_free = knapsack_lp(&rk, &wf, p.unit_weights, b, &mut order);
        if (rank_fixed as f64 + rank_free) < s as f64 - 1e-9 {
            self.close(f64::NEG_INFINITY);
            return None;
        }
        // Singular W_F + W_C: every completion is singular.
        let mut l = base.clone();
        for &i in &free {
            for (x, w) in l.iter_mut().zip(p.wmat(i)) {
                *x += w;
            }
        }
        if !crate::dense::cholesky_in_place(&mut l, s, p.singular_tol) {
            self.close(f64::NEG_INFINITY);
            return None;
        }
        // Enumerate when cheaper than bounding.
        let n = free.len();
        let qbar = (free.iter().map(|&i| p.ranks[i]).sum::<usize>() as f64 / n as f64).max(1.0);
        let sf = s as f64;
        // (one relaxation's work: at Fischer nodes the descent replaces most of its ascent)
        let bound_cost = iters.relax as f64 * (n as f64 * sf * sf * qbar + sf * sf * sf);
        let leaf_cost = sf * sf * sf / 3.0 + 2.0 * sf * sf;
        let cap = (self.opts.enum_factor * bound_cost / leaf_cost).min(1e12) as u64;
        let count = p.count_completions(&free, b, cap);
        if count <= cap {
            let (v, t) = p.best_completion(&base, &free, b, count > 20_000);
            let mut set = fixed_us;
            set.extend(t);
            self.offer(v, set, false);
            self.close(v);
            return None;
        }
        // Relaxation.
        let mut x: Vec<f64> = free.iter().map(|&i| warm[i] as f64).collect();
        let level = self.level();
        let r = if self.opts.projected {
            self.p.node_bound(
                &base,
                &fixed_us,
                &free,
                b,
                rank_free,
                &mut x,
                iters,
                level,
                self.opts.max_excess,
            )
        } else {
            let r = self
                .p
                .relax(&base, &fixed_us, &free, b, &mut x, iters.relax, level);
            bound::NodeBound {
                bound: r.bound,
                pruned: r.pruned,
                lin_const: r.lin_const,
                lin: r.lin,
                projected: false,
            }
        };
        let bound = r.bound.min(parent_bound);
        if r.pruned || bound < level {
            self.close(bound);
            return None;
        }
        // Rounding heuristic.
        let mut ord: Vec<usize> = (0..n).collect();
        ord.sort_by(|&a, &c| x[c].total_cmp(&x[a]).then(a.cmp(&c)));
        let mut set = fixed_us.clone();
        let mut left = b;
        for &t in &ord {
            if self.p.weights[free[t]] <= left + 1e-12 {
                left -= self.p.weights[free[t]];
                set.push(free[t]);
            }
        }
        let mut buf = Vec::new();
        let v = self.p.logdet_set(&set, 0.0, self.p.singular_tol, &mut buf);
        self.offer(v, set, true);
        let level = self.level();
        if bound < level {
            self.close(bound);
            return None;
        }
        // Variable fixing from the node's linear bound (bound::fixings).
        let (out, inn) = if self.opts.fixing {
            bound::fixings(r.lin_const, &r.lin, &wf, self.p.unit_weights, b, level)
        } else {
            (Vec::new(), Vec::new())
        };
        let mut excluded = excluded;
        for &t in &out {
            let i = free[t];
            excluded[i / 64] |= 1 << (i % 64);
            x[t] = 0.0;
        }
        let mut xf = vec![0.0f32; self.p.k];
        for &i in &fixed_us {
            xf[i] = 1.0;
        }
        for (t, &i) in free.iter().enumerate() {
            xf[i] = x[t] as f32;
        }
        if !inn.is_empty() || 4 * out.len() >= n {
            // A changed node: bound it again (fixing in strengthens the projected bound).
            let mut fixed = fixed;
            fixed.extend(inn.iter().map(|&t| free[t] as u32));
            fixed.sort_unstable();
            let used: f64 = fixed.iter().map(|&i| self.p.weights[i as usize]).sum();
            if used > self.p.budget + 1e-12 {
                self.close(bound.min(level));
                return None;
            }
            for &t in &inn {
                xf[free[t]] = 1.0;
            }
            return self.evaluate(fixed, excluded, depth, &xf, bound, iters);
        }
        Some(Node {
            bound,
            depth,
            seq: 0,
            fixed,
            excluded,
            x: xf,
        })
    }
}

/// Exact best-first branch and bound for (6.10), resumable in steps (so that a caller can
/// report progress or stop between them).
///
/// Bound of a node with sensors `F` fixed in, candidate set `C` and remaining budget `b`
/// ([`Problem::node_bound`], chosen by cost): the projected bound of
/// [`super::bound::Projected`] when the completions have little rank to spare (rank excess at
/// most `max_excess`), else the concavity bound of [`Problem::concavity_bound`] at
/// `M0 = W_F + sum_{C} x_j W_j`. Either is the concavity bound at an iterate `x` of a
/// diagonally scaled projected Newton ascent on the (projected or full) node relaxation
/// `max log det M(x)`, `0 <= x <= 1`, `sum w x <= b`, warm-started from the parent's solution.
/// The bound is valid for every iterate (it only needs `M0` positive definite), so stopping
/// the ascent early (after `node_iters` iterations, or as soon as the bound falls below the
/// incumbent) costs tightness, never validity. Where the completions have no rank to spare
/// (nothing fixed and every completion of rank at most `s`, or a projected node without
/// excess), the Fischer bound of [`super::fischer`] follows: `fischer_iters` descent steps from
/// the relaxation's `M0` (whose ascent is then cut to `fischer_relax_iters` steps), the
/// smaller bound kept. Then variable fixing from the bound's linear form
/// ([`super::bound::fixings`]): candidates that cannot reach the incumbent are excluded, ones
/// every good completion needs are fixed in (and the node is bounded again). Other closures:
/// a rank count (`rank W_F + max rank of a completion < s`), a singular `W_F + W_C` (every
/// completion is singular), and enumeration of all completions when that is cheaper than
/// bounding. Branching: include / exclude the free sensor with the largest relaxed value.
/// Incumbent: greedy with swaps and iterated local search, randomised roundings of the root
/// relaxation with swaps, and the rounding of every node's relaxed solution (with a swap local
/// search on improvement).
///
/// Parallelism: up to `batch` open nodes (a constant of the options, never the thread count)
/// are popped together and their children evaluated in parallel against the same incumbent;
/// the results are merged in a fixed order. Rayon is also used inside large enumerations and
/// gain loops with fixed-order reductions. So the result does not depend on the number of
/// threads (tested).
pub struct BranchAndBound {
    p: Problem,
    opts: BnbOptions,
    heap: BinaryHeap<Node>,
    best: f64,
    best_set: Vec<usize>,
    max_closed: f64,
    nodes: u64,
    seq: u64,
    start: Instant,
    /// seconds spent before `start` (by the search a resumed one continues)
    before: f64,
    history: Vec<HistoryEntry>,
    status: Option<Status>,
    next_log: u64,
    target_logdet: Option<f64>,
}

/// An open node of a search, as [`BnbState`] keeps it.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenNode {
    /// Upper bound on the scaled `log det` of the node's completions.
    pub bound: f64,
    pub depth: u32,
    /// Creation order (ties of bound and depth pop the older first).
    pub seq: u64,
    /// Sensors fixed in, sorted.
    pub fixed: Vec<u32>,
    /// Bit set of the excluded sensors (`k.div_ceil(64)` words).
    pub excluded: Vec<u64>,
    /// The relaxed solution the children are warm-started from (`k` values).
    pub x: Vec<f32>,
}

/// The state of a search ([`BranchAndBound::state`]): enough to continue it, bit for bit, with
/// [`BranchAndBound::resume`] (e.g. after pickling it from Python).
#[derive(Clone, Debug, PartialEq)]
pub struct BnbState {
    pub open: Vec<OpenNode>,
    /// The incumbent's scaled `log det` and its sensors.
    pub best: f64,
    pub best_set: Vec<usize>,
    /// The largest bound of the closed nodes.
    pub max_closed: f64,
    pub nodes: u64,
    pub seq: u64,
    /// Seconds spent so far.
    pub elapsed: f64,
    pub history: Vec<HistoryEntry>,
    pub status: Option<Status>,
    pub next_log: u64,
}

impl BranchAndBound {
    /// Sets up the search: incumbent, root bound.
    pub fn new(p: Problem, opts: BnbOptions) -> Result<BranchAndBound> {
        check_options(&opts)?;
        let start = Instant::now();
        let mut buf = Vec::new();
        let (set, mut evals) = match &opts.initial {
            Some(set) => {
                p.check_subset(set)?;
                let used: f64 = set.iter().map(|&i| p.weights[i]).sum();
                if used > p.budget + 1e-12 {
                    return Err(Error::value(
                        "initial",
                        "the initial set exceeds the budget",
                    ));
                }
                let mut set = set.clone();
                set.sort_unstable();
                (set, 0)
            }
            None => {
                let g = p.greedy(true);
                let mut evals = g.nodes;
                let set = p.iterated_local_search(&g.sensors, opts.ils_rounds, &mut evals);
                (set, evals)
            }
        };
        let best = p.logdet_set(&set, 0.0, p.singular_tol, &mut buf);
        evals += 1;
        let target_logdet = target_logdet(&p, &opts);
        let mut bb = BranchAndBound {
            p,
            opts,
            heap: BinaryHeap::new(),
            best,
            best_set: set,
            max_closed: f64::NEG_INFINITY,
            nodes: 0,
            seq: 0,
            start,
            before: 0.0,
            history: Vec::new(),
            status: None,
            next_log: 1,
            target_logdet,
        };
        let _ = evals;
        let k = bb.p.k;
        let root_x = vec![0.0f32; k];
        let excluded = vec![0u64; k.div_ceil(64)];
        let iters = NodeIters {
            relax: bb.opts.root_iters,
            fischer: bb.opts.root_fischer_iters,
            relax_with_fischer: bb.opts.root_iters,
        };
        let root = Child {
            fixed: Vec::new(),
            excluded,
            depth: 0,
            warm: root_x,
            parent_bound: f64::INFINITY,
            iters,
        };
        if let Some(node) = bb.evaluate_all(vec![root]).pop() {
            bb.round_root(&node.x);
            if node.bound >= bb.level() {
                bb.heap.push(node);
            } else {
                bb.close(node.bound);
            }
        }
        bb.record();
        Ok(bb)
    }

    /// The state of the search, to continue it later with [`BranchAndBound::resume`].
    pub fn state(&self) -> BnbState {
        let mut open: Vec<OpenNode> = self
            .heap
            .iter()
            .map(|n| OpenNode {
                bound: n.bound,
                depth: n.depth,
                seq: n.seq,
                fixed: n.fixed.clone(),
                excluded: n.excluded.clone(),
                x: n.x.clone(),
            })
            .collect();
        open.sort_by_key(|n| n.seq);
        BnbState {
            open,
            best: self.best,
            best_set: self.best_set.clone(),
            max_closed: self.max_closed,
            nodes: self.nodes,
            seq: self.seq,
            elapsed: self.elapsed(),
            history: self.history.clone(),
            status: self.status,
            next_log: self.next_log,
        }
    }

    /// Continues the search `state` of the problem `p` with the options `opts` (those it was
    /// started with, or others: new limits apply from here on, and a search stopped by a limit
    /// they lift goes on). The state is checked against the problem; the search then goes on
    /// exactly as it would have.
    pub fn resume(p: Problem, opts: BnbOptions, state: BnbState) -> Result<BranchAndBound> {
        check_options(&opts)?;
        let k = p.k;
        p.check_subset(&state.best_set)?;
        for (i, n) in state.open.iter().enumerate() {
            let ok = n.excluded.len() == k.div_ceil(64)
                && n.x.len() == k
                && n.fixed.iter().all(|&f| (f as usize) < k)
                && !n.bound.is_nan();
            if !ok {
                return Err(Error::value(
                    "state",
                    format!("open node {i} does not belong to a problem of {k} candidates"),
                ));
            }
        }
        if !(state.elapsed.is_finite() && state.elapsed >= 0.0) {
            return Err(Error::value(
                "state",
                format!("elapsed time {} is not a duration", state.elapsed),
            ));
        }
        let target_logdet = target_logdet(&p, &opts);
        // a search stopped by a limit that the options now lift goes on
        let status = match state.status {
            Some(Status::TimeLimit) if state.elapsed < opts.time_limit => None,
            Some(Status::IterationLimit) if state.nodes < opts.max_nodes => None,
            other => other,
        };
        let heap = state
            .open
            .into_iter()
            .map(|n| Node {
                bound: n.bound,
                depth: n.depth,
                seq: n.seq,
                fixed: n.fixed,
                excluded: n.excluded,
                x: n.x,
            })
            .collect();
        Ok(BranchAndBound {
            p,
            opts,
            heap,
            best: state.best,
            best_set: state.best_set,
            max_closed: state.max_closed,
            nodes: state.nodes,
            seq: state.seq,
            start: Instant::now(),
            before: state.elapsed,
            history: state.history,
            status,
            next_log: state.next_log,
            target_logdet,
        })
    }

    /// The options of the search.
    pub fn options(&self) -> &BnbOptions {
        &self.opts
    }

    fn level(&self) -> f64 {
        match self.target_logdet {
            Some(t) => t,
            None => self.best + self.opts.gap_tol,
        }
    }

    fn target_reached(&self) -> bool {
        self.target_logdet.is_some_and(|t| self.best >= t)
    }

    /// Upper bound on the best scaled `log det` (min over everything still open).
    fn upper_logdet(&self) -> f64 {
        let open = self.heap.peek().map_or(f64::NEG_INFINITY, |n| n.bound);
        self.best.max(self.max_closed).max(open)
    }

    fn record(&mut self) {
        let e = HistoryEntry {
            iteration: self.nodes,
            lower: self.p.to_cost(self.upper_logdet()),
            upper: self.p.to_cost(self.best),
            time: self.elapsed(),
        };
        if self
            .history
            .last()
            .is_none_or(|h| h.lower != e.lower || h.upper != e.upper)
        {
            self.history.push(e);
        }
    }

    fn offer(&mut self, v: f64, set: Vec<usize>, search: bool) {
        if v > self.best {
            let (v, set) = polish(&self.p, v, set, search);
            self.best = v;
            self.best_set = set;
            self.record();
        }
    }

    /// Randomised roundings of the root relaxation `x`: `opts.roundings` sets drawn without
    /// replacement with probabilities proportional to `x + 0.02` (a fixed-seed generator, so the
    /// result is deterministic) until the budget is used, each improved by the swap local
    /// search and offered as incumbent.
    fn round_root(&mut self, x: &[f32]) {
        let k = self.p.k;
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut buf = Vec::new();
        for _ in 0..self.opts.roundings {
            let mut p: Vec<f64> = x.iter().map(|&v| v.max(0.0) as f64 + 0.02).collect();
            let mut set = Vec::new();
            let mut left = self.p.budget;
            loop {
                for (i, pi) in p.iter_mut().enumerate() {
                    if self.p.weights[i] > left + 1e-12 {
                        *pi = 0.0;
                    }
                }
                let total: f64 = p.iter().sum();
                if total <= 0.0 {
                    break;
                }
                let mut u = uniform() * total;
                let mut pick = k - 1;
                for (i, &pi) in p.iter().enumerate() {
                    if u < pi {
                        pick = i;
                        break;
                    }
                    u -= pi;
                }
                if p[pick] == 0.0 {
                    break;
                }
                set.push(pick);
                left -= self.p.weights[pick];
                p[pick] = 0.0;
            }
            let mut evals = 0;
            self.p.local_search(&mut set, &mut evals);
            let v = self.p.logdet_set(&set, 0.0, self.p.singular_tol, &mut buf);
            self.offer(v, set, false);
        }
    }

    fn close(&mut self, v: f64) {
        if v > self.max_closed {
            self.max_closed = v;
        }
    }

    /// Evaluates nodes (in parallel when there are several) against the current incumbent and
    /// merges the results in order: incumbents offered, closed bounds, open nodes numbered.
    fn evaluate_all(&mut self, children: Vec<Child>) -> Vec<Node> {
        let (p, opts, target_logdet, best) = (&self.p, &self.opts, self.target_logdet, self.best);
        let run = |c: &Child| {
            let mut ctx = Ctx {
                p,
                opts,
                target_logdet,
                best,
                out: Eval {
                    nodes: 0,
                    offers: Vec::new(),
                    closed: f64::NEG_INFINITY,
                    node: None,
                },
            };
            let node = ctx.evaluate(
                c.fixed.clone(),
                c.excluded.clone(),
                c.depth,
                &c.warm,
                c.parent_bound,
                c.iters,
            );
            ctx.out.node = node;
            ctx.out
        };
        let outs: Vec<Eval> = if children.len() > 1 {
            children.par_iter().map(run).collect()
        } else {
            children.iter().map(run).collect()
        };
        let mut nodes = Vec::new();
        for e in outs {
            self.nodes += e.nodes;
            for (v, set) in e.offers {
                self.offer(v, set, false);
            }
            self.close(e.closed);
            if let Some(mut n) = e.node {
                self.seq += 1;
                n.seq = self.seq;
                nodes.push(n);
            }
        }
        nodes
    }

    /// Runs for at most `seconds` (and the overall limits); returns `true` when finished.
    pub fn step(&mut self, seconds: f64) -> bool {
        if self.status.is_some() {
            return true;
        }
        let chunk_start = Instant::now();
        loop {
            if self.target_reached() {
                self.finish(Status::Optimal);
                return true;
            }
            let Some(top) = self.heap.peek() else {
                let st = if self.best == f64::NEG_INFINITY {
                    Status::Infeasible
                } else {
                    Status::Optimal
                };
                self.finish(st);
                return true;
            };
            if top.bound < self.level() {
                // Every open node is below the pruning level.
                let b = top.bound;
                self.close(b);
                self.heap.clear();
                continue;
            }
            if self.elapsed() >= self.opts.time_limit {
                self.finish(Status::TimeLimit);
                return true;
            }
            if self.nodes >= self.opts.max_nodes {
                self.finish(Status::IterationLimit);
                return true;
            }
            let level = self.level();
            let mut children = Vec::new();
            while children.len() < 2 * self.opts.batch {
                match self.heap.peek() {
                    Some(n) if n.bound >= level => {}
                    _ => break,
                }
                let node = self.heap.pop().expect("peeked");
                children.extend(self.children(node));
            }
            for ch in self.evaluate_all(children) {
                if ch.bound >= self.level() {
                    self.heap.push(ch);
                } else {
                    self.close(ch.bound);
                }
            }
            if self.nodes >= self.next_log {
                while self.next_log <= self.nodes {
                    self.next_log = self.next_log.saturating_mul(2);
                }
                self.record();
            }
            if chunk_start.elapsed().as_secs_f64() >= seconds {
                self.record();
                return false;
            }
        }
    }

    /// The two children of a node (include / exclude the free sensor with the largest relaxed
    /// value), or the node itself as a leaf when no free sensor fits.
    fn children(&self, node: Node) -> Vec<Child> {
        let p = &self.p;
        let used: f64 = node.fixed.iter().map(|&i| p.weights[i as usize]).sum();
        let b = p.budget - used;
        let mut isfixed = vec![false; p.k];
        for &i in &node.fixed {
            isfixed[i as usize] = true;
        }
        let mut j = usize::MAX;
        let mut xj = f32::NEG_INFINITY;
        for (i, &fx) in isfixed.iter().enumerate() {
            let fits = p.weights[i] <= b + 1e-12;
            if !fx && !bit(&node.excluded, i) && fits && node.x[i] > xj {
                xj = node.x[i];
                j = i;
            }
        }
        let iters = NodeIters {
            relax: self.opts.node_iters,
            fischer: self.opts.fischer_iters,
            relax_with_fischer: self.opts.fischer_relax_iters.min(self.opts.node_iters),
        };
        if j == usize::MAX {
            return vec![Child {
                fixed: node.fixed,
                excluded: node.excluded,
                depth: node.depth,
                warm: node.x,
                parent_bound: node.bound,
                iters,
            }];
        }
        let mut inc = node.fixed.clone();
        inc.push(j as u32);
        inc.sort_unstable();
        let mut wx = node.x.clone();
        wx[j] = 1.0;
        let a = Child {
            fixed: inc,
            excluded: node.excluded.clone(),
            depth: node.depth + 1,
            warm: wx,
            parent_bound: node.bound,
            iters,
        };
        let mut exc = node.excluded;
        exc[j / 64] |= 1 << (j % 64);
        let mut wx = node.x;
        wx[j] = 0.0;
        let c = Child {
            fixed: node.fixed,
            excluded: exc,
            depth: node.depth + 1,
            warm: wx,
            parent_bound: node.bound,
            iters,
        };
        vec![a, c]
    }

    fn finish(&mut self, st: Status) {
        self.status = Some(st);
        self.record();
    }

    /// Nodes evaluated so far.
    pub fn nodes(&self) -> u64 {
        self.nodes
    }

    /// Open nodes.
    pub fn open(&self) -> usize {
        self.heap.len()
    }

    /// Seconds spent by the search (before a resume included).
    pub fn elapsed(&self) -> f64 {
        self.before + self.start.elapsed().as_secs_f64()
    }

    /// Current incumbent cost and certified lower bound (original units).
    pub fn bounds(&self) -> (f64, f64) {
        (
            self.p.to_cost(self.best),
            self.p.to_cost(self.upper_logdet()),
        )
    }

    /// The result so far (status `None` while running is reported as the limit reached).
    pub fn result(&self) -> Placement {
        let (cost, lower) = self.bounds();
        let status = self.status.unwrap_or(Status::IterationLimit);
        let lower = if status == Status::Optimal && self.target_logdet.is_none() {
            lower.min(cost)
        } else {
            lower
        };
        Placement {
            sensors: self.best_set.clone(),
            cost,
            lower_bound: lower,
            status,
            nodes: self.nodes,
            history: self.history.clone(),
        }
    }

    pub fn problem(&self) -> &Problem {
        &self.p
    }
}

impl Problem {
    /// Branch and bound run to completion (or to its limits).
    pub fn branch_and_bound(&self, opts: BnbOptions) -> Result<Placement> {
        let mut bb = BranchAndBound::new(self.clone(), opts)?;
        while !bb.step(f64::INFINITY) {}
        Ok(bb.result())
    }
}
