//! Expression tape: a compiled f(x, u, p, t) evaluated over a block of lanes.
//!
//! The tape is in SSA form. Register `r` holds one value per lane, stored contiguously, so every
//! instruction is a loop over contiguous lanes (DESIGN.md, "How data flows"). Registers are laid
//! out as
//!
//! ```text
//! [0, nx)              states x
//! [nx, nx+nu)          inputs u
//! [nx+nu, nx+nu+np)    parameters p
//! nx+nu+np             time t
//! base + i             result of instruction i   (base = nx + nu + np + 1)
//! ```
//!
//! Instruction `i` reads only registers below `base + i`, so one pass in order evaluates the
//! tape. The Python side (`obsrs.tape`) lowers sympy expressions (after common-subexpression
//! elimination) to this form; [`Tape::new`] validates it, so a malformed tape is an error, never
//! a panic.

use crate::error::{Error, Result};
use crate::fastmath;
use crate::lanes;

/// Operation codes. The numbering and the names ([`OpCode::name`]) are the contract with the
/// lowering in `obsrs.tape`, which reads them from the binding's `OPCODES` table (built from
/// [`OpCode::ALL`]); they are written nowhere else.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum OpCode {
    Const = 0,
    Add = 1,
    Sub = 2,
    Mul = 3,
    Div = 4,
    Neg = 5,
    /// a^k with the integer k stored in the constant slot.
    Powi = 6,
    Pow = 7,
    Exp = 8,
    Log = 9,
    Sqrt = 10,
    Sin = 11,
    Cos = 12,
    Tan = 13,
    Tanh = 14,
    Sinh = 15,
    Cosh = 16,
    Asin = 17,
    Acos = 18,
    Atan = 19,
    Atan2 = 20,
    Abs = 21,
    Sign = 22,
    /// Heaviside step with H(0) = 1/2 (sympy's convention).
    Heaviside = 23,
    Max = 24,
    Min = 25,
    /// a + c with the constant c stored in the instruction.
    AddConst = 26,
    /// a · c.
    MulConst = 27,
    /// a + b · c: one term of a weighted sum (the rows of A·tanh(x), Laplacians, ...).
    AddScaled = 28,
}

impl OpCode {
    /// Number of register operands.
    pub fn arity(self) -> usize {
        use OpCode::*;
        match self {
            Const => 0,
            Add | Sub | Mul | Div | Pow | Atan2 | Max | Min | AddScaled => 2,
            _ => 1,
        }
    }

    /// Every operation, in the order of its code (`ALL[k] as u8 == k`).
    pub const ALL: [OpCode; 29] = {
        use OpCode::*;
        [
            Const, Add, Sub, Mul, Div, Neg, Powi, Pow, Exp, Log, Sqrt, Sin, Cos, Tan, Tanh, Sinh,
            Cosh, Asin, Acos, Atan, Atan2, Abs, Sign, Heaviside, Max, Min, AddConst, MulConst,
            AddScaled,
        ]
    };

    /// The operation with code `code`.
    pub fn from_u8(code: u8) -> Option<OpCode> {
        OpCode::ALL.get(code as usize).copied()
    }

    /// The snake-case name of the operation (`"add_scaled"` for [`OpCode::AddScaled`]).
    pub fn name(self) -> &'static str {
        use OpCode::*;
        match self {
            Const => "const",
            Add => "add",
            Sub => "sub",
            Mul => "mul",
            Div => "div",
            Neg => "neg",
            Powi => "powi",
            Pow => "pow",
            Exp => "exp",
            Log => "log",
            Sqrt => "sqrt",
            Sin => "sin",
            Cos => "cos",
            Tan => "tan",
            Tanh => "tanh",
            Sinh => "sinh",
            Cosh => "cosh",
            Asin => "asin",
            Acos => "acos",
            Atan => "atan",
            Atan2 => "atan2",
            Abs => "abs",
            Sign => "sign",
            Heaviside => "heaviside",
            Max => "max",
            Min => "min",
            AddConst => "add_const",
            MulConst => "mul_const",
            AddScaled => "add_scaled",
        }
    }
}

/// One tape instruction: `op(a, b)` or a constant `c`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Instr {
    pub op: OpCode,
    pub a: u32,
    pub b: u32,
    pub c: f64,
}

/// Where an evaluation takes the states from.
#[derive(Clone, Copy)]
enum States<'a> {
    /// x itself
    Plain(&'a [f64]),
    /// the Runge–Kutta stage state x + a·k, formed while loading the registers
    Stage { x: &'a [f64], a: f64, k: &'a [f64] },
}

/// A validated tape with its output registers. Two tapes are equal when they have the same
/// sizes, instructions and outputs (then they evaluate alike, bit for bit).
#[derive(Debug, Clone)]
pub struct Tape {
    nx: usize,
    nu: usize,
    np: usize,
    instrs: Vec<Instr>,
    outputs: Vec<u32>,
    /// The instructions on physical registers (see [`allocate`]), constants left out.
    code: Vec<Slotted>,
    /// (physical register, value) of every constant, written once per register file.
    consts: Vec<(u32, f64)>,
    /// Physical register of each output.
    out_slots: Vec<u32>,
    n_physical: usize,
}

impl PartialEq for Tape {
    fn eq(&self, other: &Self) -> bool {
        (self.nx, self.nu, self.np) == (other.nx, other.nu, other.np)
            && self.instrs == other.instrs
            && self.outputs == other.outputs
    }
}

/// An instruction on physical registers: `dst = op(a, b)`, with `dst` distinct from `a`, `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Slotted {
    op: OpCode,
    dst: u32,
    a: u32,
    b: u32,
    c: f64,
}

/// Maps the SSA registers onto physical ones, reusing a register once its value is dead (a
/// linear scan over the tape). Inputs keep their slots and constants get their own; the rest
/// share a pool whose size is the largest number of values alive at once, so the register file
/// of a tape with many instructions stays in cache.
fn allocate(base: usize, instrs: &[Instr], outputs: &[u32]) -> Allocation {
    const FOREVER: usize = usize::MAX;
    const NEVER: usize = usize::MAX - 1;
    let n = instrs.len();
    // the last instruction reading each SSA value (NEVER: not read; FOREVER: an output)
    let mut last_use = vec![NEVER; base + n];
    for (i, ins) in instrs.iter().enumerate() {
        for &r in &[ins.a, ins.b][..ins.op.arity()] {
            last_use[r as usize] = i;
        }
    }
    for &r in outputs {
        last_use[r as usize] = FOREVER;
    }
    let mut phys: Vec<u32> = (0..(base + n) as u32).collect();
    let mut consts = Vec::new();
    let mut next = base as u32;
    for (i, ins) in instrs.iter().enumerate() {
        if ins.op == OpCode::Const {
            phys[base + i] = next;
            consts.push((next, ins.c));
            next += 1;
        }
    }
    let is_temp = |r: usize| r >= base && instrs[r - base].op != OpCode::Const;
    let mut free: Vec<u32> = Vec::new();
    let mut code = Vec::with_capacity(n);
    for (i, ins) in instrs.iter().enumerate() {
        if ins.op == OpCode::Const {
            continue;
        }
        let arity = ins.op.arity();
        let a = phys[ins.a as usize];
        let b = if arity == 2 { phys[ins.b as usize] } else { a };
        // the destination is taken before the operands are released, so it differs from them
        let dst = match free.pop() {
            Some(r) => r,
            None => {
                next += 1;
                next - 1
            }
        };
        phys[base + i] = dst;
        code.push(Slotted {
            op: ins.op,
            dst,
            a,
            b,
            c: ins.c,
        });
        let mut released = [u32::MAX; 2];
        for (k, &r) in [ins.a, ins.b][..arity].iter().enumerate() {
            let r = r as usize;
            if is_temp(r) && last_use[r] == i && !released.contains(&phys[r]) {
                released[k] = phys[r];
                free.push(phys[r]);
            }
        }
        if last_use[base + i] == NEVER {
            free.push(dst);
        }
    }
    Allocation {
        out_slots: outputs.iter().map(|&r| phys[r as usize]).collect(),
        code,
        consts,
        n_physical: next as usize,
    }
}

struct Allocation {
    code: Vec<Slotted>,
    consts: Vec<(u32, f64)>,
    out_slots: Vec<u32>,
    n_physical: usize,
}

impl Tape {
    /// Builds and validates a tape. `outputs[k]` is the register holding output `k`.
    pub fn new(
        nx: usize,
        nu: usize,
        np: usize,
        instrs: Vec<Instr>,
        outputs: Vec<u32>,
    ) -> Result<Tape> {
        let base = nx + nu + np + 1;
        for (i, ins) in instrs.iter().enumerate() {
            let limit = base + i;
            let operands = [ins.a, ins.b];
            for &r in &operands[..ins.op.arity()] {
                if r as usize >= limit {
                    return Err(Error::value(
                        "tape",
                        format!(
                            "instruction {i} ({:?}) reads register {r}, which is not yet defined",
                            ins.op
                        ),
                    ));
                }
            }
            if !ins.c.is_finite() {
                return Err(Error::value(
                    "tape",
                    format!("instruction {i} has the non-finite constant {}", ins.c),
                ));
            }
            if ins.op == OpCode::Powi && (ins.c.fract() != 0.0 || ins.c.abs() > i32::MAX as f64) {
                return Err(Error::value(
                    "tape",
                    format!("instruction {i}: integer power {} is not an integer", ins.c),
                ));
            }
        }
        // unused operands are not part of an instruction: store them as 0 (canonical form)
        let instrs: Vec<Instr> = instrs
            .into_iter()
            .map(|ins| {
                let arity = ins.op.arity();
                Instr {
                    a: if arity >= 1 { ins.a } else { 0 },
                    b: if arity == 2 { ins.b } else { 0 },
                    ..ins
                }
            })
            .collect();
        let n_regs = base + instrs.len();
        if let Some(&r) = outputs.iter().find(|&&r| r as usize >= n_regs) {
            return Err(Error::value(
                "tape",
                format!("output register {r} does not exist ({n_regs} registers)"),
            ));
        }
        let Allocation {
            code,
            consts,
            out_slots,
            n_physical,
        } = allocate(base, &instrs, &outputs);
        Ok(Tape {
            nx,
            nu,
            np,
            instrs,
            outputs,
            code,
            consts,
            out_slots,
            n_physical,
        })
    }

    /// Builds a tape from the flat arrays the Python compiler produces: `ops[i] = [code, a, b]`.
    pub fn from_arrays(
        nx: usize,
        nu: usize,
        np: usize,
        ops: &[[i64; 3]],
        consts: &[f64],
        outputs: &[i64],
    ) -> Result<Tape> {
        if ops.len() != consts.len() {
            return Err(Error::shape(
                "tape constants",
                format!("({},)", ops.len()),
                format!("({},)", consts.len()),
            ));
        }
        let reg = |v: i64, what: &str| -> Result<u32> {
            u32::try_from(v)
                .map_err(|_| Error::value("tape", format!("{what} register {v} is out of range")))
        };
        let mut instrs = Vec::with_capacity(ops.len());
        for (i, (o, &c)) in ops.iter().zip(consts).enumerate() {
            let op = u8::try_from(o[0])
                .ok()
                .and_then(OpCode::from_u8)
                .ok_or_else(|| {
                    Error::value(
                        "tape",
                        format!("instruction {i} has unknown operation code {}", o[0]),
                    )
                })?;
            let (a, b) = match op.arity() {
                0 => (0, 0),
                1 => (reg(o[1], "operand")?, 0),
                _ => (reg(o[1], "operand")?, reg(o[2], "operand")?),
            };
            instrs.push(Instr { op, a, b, c });
        }
        let outputs = outputs
            .iter()
            .map(|&r| reg(r, "output"))
            .collect::<Result<Vec<_>>>()?;
        Tape::new(nx, nu, np, instrs, outputs)
    }

    /// Number of states (registers `0..nx`).
    pub fn n_states(&self) -> usize {
        self.nx
    }
    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.nu
    }
    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.np
    }
    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }
    /// Number of SSA instructions (constants included).
    pub fn n_instructions(&self) -> usize {
        self.instrs.len()
    }
    /// The SSA instructions, as given to [`Tape::new`].
    pub fn instructions(&self) -> &[Instr] {
        &self.instrs
    }
    /// The register of each output, as given to [`Tape::new`].
    pub fn output_registers(&self) -> &[u32] {
        &self.outputs
    }

    /// The flat arrays of [`Tape::from_arrays`] that rebuild this tape: `ops[i] = [code, a, b]`
    /// (unused operands are 0), the constants, the output registers.
    pub fn to_arrays(&self) -> (Vec<[i64; 3]>, Vec<f64>, Vec<i64>) {
        let ops = self
            .instrs
            .iter()
            .map(|ins| [ins.op as i64, ins.a as i64, ins.b as i64])
            .collect();
        let consts = self.instrs.iter().map(|ins| ins.c).collect();
        let outputs = self.outputs.iter().map(|&r| r as i64).collect();
        (ops, consts, outputs)
    }
    /// Registers per lane after allocation: inputs, parameters, time, constants and the largest
    /// number of intermediate values alive at once.
    pub fn n_registers(&self) -> usize {
        self.n_physical
    }

    /// Prepares a register file for `lanes` lanes: constants and parameters are written once
    /// here, not at every evaluation.
    pub fn registers(&self, lanes: usize, params: &[f64]) -> Result<Vec<f64>> {
        crate::error::check_len("parameters", params.len(), self.np)?;
        let mut regs = vec![0.0; self.n_registers() * lanes];
        for (k, &p) in params.iter().enumerate() {
            let r = self.nx + self.nu + k;
            regs[r * lanes..(r + 1) * lanes].fill(p);
        }
        for &(r, c) in &self.consts {
            let r = r as usize;
            regs[r * lanes..(r + 1) * lanes].fill(c);
        }
        Ok(regs)
    }

    /// Evaluates the tape on `lanes` lanes. `x` is `nx × lanes` and `u` is `nu × lanes`
    /// (state-major); `out` receives `n_outputs × lanes`. `regs` comes from [`Tape::registers`].
    pub fn eval(
        &self,
        t: f64,
        x: &[f64],
        u: &[f64],
        lanes: usize,
        regs: &mut [f64],
        out: &mut [f64],
    ) {
        let tr = self.nx + self.nu + self.np;
        regs[tr * lanes..(tr + 1) * lanes].fill(t);
        self.run(States::Plain(x), u, lanes, regs, out);
    }

    /// As [`Tape::eval`] at the state x + a·k (a Runge–Kutta stage), without forming it in a
    /// buffer of its own: the sum is written straight into the register file.
    #[allow(clippy::too_many_arguments)]
    pub fn eval_stage(
        &self,
        t: f64,
        x: &[f64],
        a: f64,
        k: &[f64],
        u: &[f64],
        lanes: usize,
        regs: &mut [f64],
        out: &mut [f64],
    ) {
        let tr = self.nx + self.nu + self.np;
        regs[tr * lanes..(tr + 1) * lanes].fill(t);
        self.run(States::Stage { x, a, k }, u, lanes, regs, out);
    }

    /// As [`Tape::eval`] with one time per lane.
    pub fn eval_times(
        &self,
        t: &[f64],
        x: &[f64],
        u: &[f64],
        lanes: usize,
        regs: &mut [f64],
        out: &mut [f64],
    ) {
        let tr = self.nx + self.nu + self.np;
        regs[tr * lanes..(tr + 1) * lanes].copy_from_slice(&t[..lanes]);
        self.run(States::Plain(x), u, lanes, regs, out);
    }

    fn run(&self, x: States<'_>, u: &[f64], lanes: usize, regs: &mut [f64], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if crate::fastmath::has_avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA.
            unsafe { self.run_avx2(x, u, lanes, regs, out) };
            return;
        }
        self.run_portable::<false>(x, u, lanes, regs, out);
    }

    /// The same loop compiled for AVX2 + FMA (4 lanes per instruction instead of 2).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(
        &self,
        x: States<'_>,
        u: &[f64],
        lanes: usize,
        regs: &mut [f64],
        out: &mut [f64],
    ) {
        self.run_portable::<true>(x, u, lanes, regs, out);
    }

    /// The evaluation loop; `F` selects fused multiply-adds (only where FMA is compiled in).
    #[inline(always)]
    fn run_portable<const F: bool>(
        &self,
        x: States<'_>,
        u: &[f64],
        lanes: usize,
        regs: &mut [f64],
        out: &mut [f64],
    ) {
        let (nx, nu) = (self.nx, self.nu);
        match x {
            States::Plain(x) => regs[..nx * lanes].copy_from_slice(&x[..nx * lanes]),
            States::Stage { x, a, k } => {
                // the same (unfused) arithmetic as a separately formed stage state
                for ((r, &xi), &ki) in regs[..nx * lanes].iter_mut().zip(x).zip(k) {
                    *r = xi + a * ki;
                }
            }
        }
        regs[nx * lanes..(nx + nu) * lanes].copy_from_slice(&u[..nu * lanes]);
        for ins in &self.code {
            let r = |k: u32| k as usize * lanes..(k as usize + 1) * lanes;
            // `allocate` makes dst distinct from both operands, so the ranges are disjoint
            if ins.a == ins.b {
                if let Ok([dst, a]) = regs.get_disjoint_mut([r(ins.dst), r(ins.a)]) {
                    apply::<F>(ins.op, ins.c, dst, a, a);
                }
            } else if let Ok([dst, a, b]) = regs.get_disjoint_mut([r(ins.dst), r(ins.a), r(ins.b)])
            {
                apply::<F>(ins.op, ins.c, dst, a, b);
            }
        }
        for (k, &r) in self.out_slots.iter().enumerate() {
            let r = r as usize;
            out[k * lanes..(k + 1) * lanes].copy_from_slice(&regs[r * lanes..(r + 1) * lanes]);
        }
    }
}

#[inline(always)]
fn unary(dst: &mut [f64], a: &[f64], f: impl Fn(f64) -> f64) {
    for (d, &x) in dst.iter_mut().zip(a) {
        *d = f(x);
    }
}

#[inline(always)]
fn binary(dst: &mut [f64], a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> f64) {
    for ((d, &x), &y) in dst.iter_mut().zip(a).zip(b) {
        *d = f(x, y);
    }
}

#[inline(always)]
fn apply<const F: bool>(op: OpCode, c: f64, dst: &mut [f64], a: &[f64], b: &[f64]) {
    use OpCode::*;
    match op {
        Const => dst.fill(c),
        Add => binary(dst, a, b, |x, y| x + y),
        Sub => binary(dst, a, b, |x, y| x - y),
        Mul => binary(dst, a, b, |x, y| x * y),
        Div => binary(dst, a, b, |x, y| x / y),
        Neg => unary(dst, a, |x| -x),
        Powi => {
            let k = c as i32;
            match k {
                2 => unary(dst, a, |x| x * x),
                3 => unary(dst, a, |x| x * x * x),
                -1 => unary(dst, a, |x| 1.0 / x),
                -2 => unary(dst, a, |x| 1.0 / (x * x)),
                _ => unary(dst, a, |x| x.powi(k)),
            }
        }
        Pow => binary(dst, a, b, f64::powf),
        Exp => unary(dst, a, fastmath::exp_impl::<F>),
        Log => unary(dst, a, f64::ln),
        Sqrt => unary(dst, a, f64::sqrt),
        Sin => fastmath::sin_into::<F>(dst, a),
        Cos => fastmath::cos_into::<F>(dst, a),
        Tan => unary(dst, a, f64::tan),
        Tanh => unary(dst, a, fastmath::tanh_impl::<F>),
        Sinh => unary(dst, a, f64::sinh),
        Cosh => unary(dst, a, f64::cosh),
        Asin => unary(dst, a, f64::asin),
        Acos => unary(dst, a, f64::acos),
        Atan => unary(dst, a, f64::atan),
        Atan2 => binary(dst, a, b, f64::atan2),
        Abs => unary(dst, a, f64::abs),
        Sign => unary(dst, a, |x| {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        }),
        Heaviside => unary(dst, a, |x| {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                0.0
            } else {
                0.5
            }
        }),
        Max => binary(dst, a, b, f64::max),
        Min => binary(dst, a, b, f64::min),
        AddConst => unary(dst, a, |x| x + c),
        MulConst => unary(dst, a, |x| x * c),
        AddScaled => binary(
            dst,
            a,
            b,
            |x, y| if F { y.mul_add(c, x) } else { x + y * c },
        ),
    }
}

/// Evaluates a tape on a lane-major batch: `x` is `lanes × nx`, `u` is `lanes × nu` (or empty
/// for u = 0) and `t` one time or one per lane; returns `lanes × n_outputs`. Used for Jacobian
/// tapes and pointwise evaluation; the lanes are processed in chunks so the register file stays
/// small.
pub fn eval_batch(
    tape: &Tape,
    t: &[f64],
    x: &[f64],
    u: &[f64],
    params: &[f64],
    lanes: usize,
) -> Result<Vec<f64>> {
    let (nx, nu, no) = (tape.n_states(), tape.n_inputs(), tape.n_outputs());
    crate::error::check_len("x", x.len(), lanes * nx)?;
    if !u.is_empty() {
        crate::error::check_len("u", u.len(), lanes * nu)?;
    }
    if t.len() != 1 {
        crate::error::check_len("t", t.len(), lanes)?;
    }
    let mut ts = vec![t[0]; lanes.clamp(1, 256)];
    let chunk = lanes.clamp(1, 256);
    let mut regs = tape.registers(chunk, params)?;
    let mut xs = vec![0.0; nx * chunk];
    let mut us = vec![0.0; nu * chunk];
    let mut out = vec![0.0; no * chunk];
    let mut result = vec![0.0; lanes * no];
    for start in (0..lanes).step_by(chunk) {
        let c = chunk.min(lanes - start);
        if c < chunk {
            regs = tape.registers(c, params)?;
        }
        lanes::to_state_major_into(&x[start * nx..(start + c) * nx], c, nx, &mut xs);
        if !u.is_empty() {
            lanes::to_state_major_into(&u[start * nu..(start + c) * nu], c, nu, &mut us);
        }
        if t.len() > 1 {
            ts[..c].copy_from_slice(&t[start..start + c]);
        }
        tape.eval_times(&ts, &xs, &us, c, &mut regs, &mut out);
        lanes::to_lane_major_into(&out, c, no, &mut result[start * no..(start + c) * no]);
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ins(op: OpCode, a: u32, b: u32, c: f64) -> Instr {
        Instr { op, a, b, c }
    }

    #[test]
    fn evaluates_polynomial_and_functions_per_lane() {
        // nx = 2, nu = 1, np = 1: registers x0=0, x1=1, u=2, p=3, t=4, base=5
        // r5 = x0 * x1 ; r6 = r5 + u ; r7 = exp(t) ; r8 = p * r7 ; r9 = x0^2
        let tape = Tape::new(
            2,
            1,
            1,
            vec![
                ins(OpCode::Mul, 0, 1, 0.0),
                ins(OpCode::Add, 5, 2, 0.0),
                ins(OpCode::Exp, 4, 0, 0.0),
                ins(OpCode::Mul, 3, 7, 0.0),
                ins(OpCode::Powi, 0, 0, 2.0),
            ],
            vec![6, 8, 9],
        )
        .unwrap();
        let lanes = 3;
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let u = [0.5, 0.5, -1.0];
        let mut regs = tape.registers(lanes, &[2.0]).unwrap();
        let mut out = vec![0.0; 9];
        tape.eval(0.5, &x, &u, lanes, &mut regs, &mut out);
        for l in 0..lanes {
            let (x0, x1) = (x[l], x[3 + l]);
            assert_eq!(out[l], x0 * x1 + u[l]);
            assert!((out[3 + l] - 2.0 * 0.5f64.exp()).abs() < 1e-15);
            assert_eq!(out[6 + l], x0 * x0);
        }
    }

    /// A plain SSA interpreter (one lane, one register per instruction) as the reference for
    /// the register-allocated evaluation.
    fn reference(tape: &Tape, x: &[f64], u: &[f64], p: &[f64], t: f64) -> Vec<f64> {
        let mut r: Vec<f64> = x.iter().chain(u).chain(p).copied().collect();
        r.push(t);
        for ins in &tape.instrs {
            let mut out = [0.0];
            let a = [r[ins.a as usize]];
            let b = [r[ins.b as usize]];
            // the same arithmetic as the dispatched evaluation (libm's fma rounds like vfmadd)
            #[cfg(target_arch = "x86_64")]
            let fused = fastmath::has_avx2_fma();
            #[cfg(not(target_arch = "x86_64"))]
            let fused = false;
            if fused {
                apply::<true>(ins.op, ins.c, &mut out, &a, &b);
            } else {
                apply::<false>(ins.op, ins.c, &mut out, &a, &b);
            }
            r.push(out[0]);
        }
        tape.outputs.iter().map(|&k| r[k as usize]).collect()
    }

    #[test]
    fn register_allocation_preserves_values_on_random_tapes() {
        // a small linear congruential generator keeps the test deterministic
        let mut seed = 12345u64;
        let mut next = |m: u64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) % m
        };
        let ops = [
            OpCode::Add,
            OpCode::Sub,
            OpCode::Mul,
            OpCode::Sin,
            OpCode::Tanh,
            OpCode::Neg,
            OpCode::Powi,
            OpCode::Max,
            OpCode::AddConst,
            OpCode::MulConst,
            OpCode::AddScaled,
            OpCode::Exp,
        ];
        for _ in 0..50 {
            let (nx, nu, np) = (3, 1, 2);
            let base = nx + nu + np + 1;
            let mut instrs = Vec::new();
            for i in 0..60 {
                let limit = (base + i) as u64;
                let op = if next(6) == 0 {
                    OpCode::Const
                } else {
                    ops[next(ops.len() as u64) as usize]
                };
                let a = next(limit) as u32;
                let b = if next(4) == 0 { a } else { next(limit) as u32 };
                let c = if op == OpCode::Powi {
                    2.0
                } else {
                    next(100) as f64 / 10.0 - 5.0
                };
                instrs.push(Instr { op, a, b, c });
            }
            let n_regs = (base + 60) as u64;
            let outputs: Vec<u32> = (0..5).map(|_| next(n_regs) as u32).collect();
            let tape = Tape::new(nx, nu, np, instrs, outputs).unwrap();
            assert!(tape.n_registers() <= base + 60);
            let lanes = 3;
            let xs = [0.3, -0.7, 1.1, 0.2, 0.5, -0.4, 0.9, 0.1, -1.3];
            let us = [0.25, -0.5, 0.75];
            let params = [1.5, -0.5];
            let mut regs = tape.registers(lanes, &params).unwrap();
            let mut out = vec![0.0; 5 * lanes];
            tape.eval(0.7, &xs, &us, lanes, &mut regs, &mut out);
            for l in 0..lanes {
                let x: Vec<f64> = (0..nx).map(|i| xs[i * lanes + l]).collect();
                let want = reference(&tape, &x, &[us[l]], &params, 0.7);
                for k in 0..5 {
                    let got = out[k * lanes + l];
                    assert!(
                        got == want[k] || (got.is_nan() && want[k].is_nan()),
                        "{got} vs {}",
                        want[k]
                    );
                }
            }
        }
    }

    #[test]
    fn stage_evaluation_equals_forming_the_stage_state() {
        // f = [x0 * x1, tanh(x0)]
        let tape = Tape::new(
            2,
            0,
            0,
            vec![
                Instr {
                    op: OpCode::Mul,
                    a: 0,
                    b: 1,
                    c: 0.0,
                },
                Instr {
                    op: OpCode::Tanh,
                    a: 0,
                    b: 0,
                    c: 0.0,
                },
            ],
            vec![3, 4],
        )
        .unwrap();
        let lanes = 5;
        let x: Vec<f64> = (0..10).map(|i| 0.1 * i as f64 - 0.3).collect();
        let k: Vec<f64> = (0..10).map(|i| (i as f64).sin()).collect();
        let a = 0.37;
        let xs: Vec<f64> = x.iter().zip(&k).map(|(xi, ki)| xi + a * ki).collect();
        let mut regs = tape.registers(lanes, &[]).unwrap();
        let (mut o1, mut o2) = (vec![0.0; 10], vec![0.0; 10]);
        tape.eval(0.0, &xs, &[], lanes, &mut regs, &mut o1);
        tape.eval_stage(0.0, &x, a, &k, &[], lanes, &mut regs, &mut o2);
        assert_eq!(o1, o2);
    }

    #[test]
    fn allocation_shrinks_a_chain() {
        // y = x + x + ... : every intermediate dies at once, two registers suffice
        let mut instrs = vec![Instr {
            op: OpCode::Add,
            a: 0,
            b: 0,
            c: 0.0,
        }];
        for i in 0..100 {
            instrs.push(Instr {
                op: OpCode::Add,
                a: 2 + i,
                b: 0,
                c: 0.0,
            });
        }
        let tape = Tape::new(1, 0, 0, instrs, vec![102]).unwrap();
        assert!(tape.n_registers() <= 4, "{}", tape.n_registers());
        let mut regs = tape.registers(1, &[]).unwrap();
        let mut out = [0.0];
        tape.eval(0.0, &[1.5], &[], 1, &mut regs, &mut out);
        assert_eq!(out[0], 1.5 * 102.0);
    }

    #[test]
    fn opcode_table_is_indexed_by_code_with_unique_names() {
        for (k, op) in OpCode::ALL.iter().enumerate() {
            assert_eq!(*op as usize, k);
            assert_eq!(OpCode::from_u8(k as u8), Some(*op));
        }
        let mut names: Vec<&str> = OpCode::ALL.iter().map(|o| o.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), OpCode::ALL.len());
        assert_eq!(OpCode::from_u8(OpCode::ALL.len() as u8), None);
    }

    #[test]
    fn arrays_rebuild_an_equal_tape() {
        // x0·p + sin(t) and x0 + 3: registers x0 = 0, p = 1, t = 2, instructions from 3; the
        // sine's second operand (7) is unused and stored as 0
        let c = |op: OpCode| op as i64;
        let ops = [
            [c(OpCode::Mul), 0, 1],
            [c(OpCode::Sin), 2, 7],
            [c(OpCode::Add), 3, 4],
            [c(OpCode::AddConst), 0, 0],
        ];
        let tape = Tape::from_arrays(1, 0, 1, &ops, &[0.0, 0.0, 0.0, 3.0], &[5, 6]).unwrap();
        let (ops2, consts, outputs) = tape.to_arrays();
        assert_eq!(ops2[1], [c(OpCode::Sin), 2, 0]);
        let back = Tape::from_arrays(1, 0, 1, &ops2, &consts, &outputs).unwrap();
        assert_eq!(back, tape);
        assert_eq!(back.output_registers(), &[5, 6]);
        assert_ne!(
            Tape::from_arrays(1, 0, 1, &ops2, &consts, &[5]).unwrap(),
            tape
        );
    }

    #[test]
    fn rejects_forward_references_and_bad_codes() {
        let bad = Tape::new(1, 0, 0, vec![ins(OpCode::Add, 0, 2, 0.0)], vec![2]);
        assert!(matches!(bad, Err(Error::Value { .. })));
        let bad = Tape::from_arrays(1, 0, 0, &[[99, 0, 0]], &[0.0], &[0]);
        assert!(bad
            .unwrap_err()
            .to_string()
            .contains("unknown operation code 99"));
        let bad = Tape::new(1, 0, 0, vec![], vec![5]);
        assert!(bad.is_err());
        let bad = Tape::new(1, 0, 0, vec![ins(OpCode::Const, 0, 0, f64::NAN)], vec![2]);
        assert!(bad.is_err());
    }
}
