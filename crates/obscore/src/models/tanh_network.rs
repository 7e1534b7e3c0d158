//! ẋ = A·tanh(x) + B·u, y = C·x: the hyperbolic network emgr uses for its benchmarks.

use super::check_abc;
use crate::dense::gemm;
use crate::dynamics::{Dynamics, Workspace};
use crate::error::Result;

/// ẋ = A tanh(x) + B u, y = C x with dense row-major A (n × n), B (n × m), C (p × n).
#[derive(Debug, Clone)]
pub struct TanhNetwork {
    n: usize,
    m: usize,
    p: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    /// A by rows (start of each row, columns, values) when at most a quarter of it is nonzero:
    /// emgr's tridiagonal networks then cost 3 terms per state instead of n
    sparse: Option<(Vec<usize>, Vec<usize>, Vec<f64>)>,
}

impl TanhNetwork {
    /// `a` is n × n, `b` n × m and `c` p × n, all row-major.
    pub fn new(
        n: usize,
        m: usize,
        p: usize,
        a: Vec<f64>,
        b: Vec<f64>,
        c: Vec<f64>,
    ) -> Result<Self> {
        check_abc((n, m, p), &a, &b, &c)?;
        let nnz = a.iter().filter(|v| **v != 0.0).count();
        let sparse = (nnz * 4 <= n * n).then(|| {
            let (mut start, mut cols, mut vals) = (vec![0], Vec::new(), Vec::new());
            for row in a.chunks_exact(n.max(1)) {
                for (j, &v) in row.iter().enumerate() {
                    if v != 0.0 {
                        cols.push(j);
                        vals.push(v);
                    }
                }
                start.push(cols.len());
            }
            (start, cols, vals)
        });
        Ok(TanhNetwork {
            n,
            m,
            p,
            a,
            b,
            c,
            sparse,
        })
    }
}

impl Dynamics for TanhNetwork {
    fn n_states(&self) -> usize {
        self.n
    }
    fn n_inputs(&self) -> usize {
        self.m
    }
    fn n_outputs(&self) -> usize {
        self.p
    }
    fn workspace(&self, lanes: usize) -> Workspace {
        Workspace {
            bufs: vec![vec![0.0; self.n * lanes]],
        }
    }
    fn scratch_per_lane(&self) -> usize {
        self.n
    }
    fn rhs(&self, _t: f64, x: &[f64], u: &[f64], lanes: usize, dx: &mut [f64], ws: &mut Workspace) {
        let th = &mut ws.bufs[0];
        crate::fastmath::tanh_slice(th, &x[..self.n * lanes]);
        match &self.sparse {
            Some((start, cols, vals)) => {
                for i in 0..self.n {
                    let d = &mut dx[i * lanes..(i + 1) * lanes];
                    d.fill(0.0);
                    for k in start[i]..start[i + 1] {
                        let (v, t) = (vals[k], &th[cols[k] * lanes..(cols[k] + 1) * lanes]);
                        for (o, &tj) in d.iter_mut().zip(t) {
                            *o += v * tj;
                        }
                    }
                }
            }
            None => gemm(dx, &self.a, th, self.n, self.n, lanes, 1.0, false),
        }
        gemm(dx, &self.b, u, self.n, self.m, lanes, 1.0, true);
    }
    fn output(&self, _: f64, x: &[f64], _: &[f64], lanes: usize, y: &mut [f64], _: &mut Workspace) {
        gemm(y, &self.c, x, self.p, self.n, lanes, 1.0, false);
    }
}
