"""Type stub of the native module ``obsrs._obscore`` (crates/obscore-py, pyo3).

A thin layer over the Rust core, one file per core module (``ode``, ``input``, ``gramian``,
``tape``, ``models``, ``placement``, ``online``): numpy in, numpy out, the GIL released around the
numerics. Array arguments are taken as they are, without conversion: they must be numpy arrays
of the stated dtype (float64 or int64); ``obsrs`` normalises them (C order) before calling in.

Every object pickles: a :class:`Tape` as its arrays, a :class:`Dynamics` as the constructor
call that made it, a :class:`RunSpec` and a :class:`PlacementProblem` as their arguments, a
:class:`PlacementBnb` with its search state, a :class:`PrivacyGraph` as (n, edges). The
tables (``OPCODES``, ``METHODS``, ``INPUT_KINDS``, ``HOLDS``, ``DEFAULTS``) are the Rust
core's, the one place their entries are written.
"""

from collections.abc import Mapping, Sequence
from typing import Any, Final, Self, final

import numpy as np
from numpy.typing import NDArray

__version__: str

#: Operation name -> code of ``obscore::tape::OpCode`` (read-only).
OPCODES: Final[Mapping[str, int]]
#: The integrators, ``("rk4", "dopri5")``.
METHODS: Final[tuple[str, ...]]
#: The input kinds of :class:`RunSpec`: ``("none", "constant", "zoh", "linear", "callback")``.
INPUT_KINDS: Final[tuple[str, ...]]
#: The holds of a sampled input, ``("zoh", "linear")``.
HOLDS: Final[tuple[str, ...]]
#: The defaults shared with the Python functions (read-only): method, rtol, atol, substeps,
#: max_steps, eps, singular_tol, ridge, gap_tol.
DEFAULTS: Final[Mapping[str, Any]]
#: Default singularity tolerance of :class:`PlacementProblem`.
SINGULAR_TOL: Final[float]

@final
class Tape:
    """A compiled expression tape (see ``obscore::tape``). Registers: states, inputs,
    parameters, time, then one per instruction. Tapes compare equal when they have the same
    sizes, instructions and outputs."""

    def __new__(
        cls,
        n_states: int,
        n_inputs: int,
        n_params: int,
        ops: NDArray[np.int64],
        consts: NDArray[np.float64],
        outputs: NDArray[np.int64],
    ) -> Self:
        """``ops`` (N, 3) int64 instructions ``[code, a, b]`` (codes from :data:`OPCODES`),
        ``consts`` (N,), ``outputs`` (K,) int64 output registers."""

    @property
    def n_states(self) -> int: ...
    @property
    def n_inputs(self) -> int: ...
    @property
    def n_params(self) -> int: ...
    @property
    def n_instructions(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def n_registers(self) -> int: ...
    def eval(
        self,
        t: NDArray[np.float64],
        x: NDArray[np.float64],
        u: NDArray[np.float64] | None,
        params: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Evaluates the tape on a batch: ``t`` (1,) or (L,), ``x`` (L, n_states), ``u``
        (L, n_inputs) or None, ``params`` (n_params,); returns (L, n_outputs)."""

    def to_arrays(
        self,
    ) -> tuple[int, int, int, NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
        """The constructor arguments that rebuild this tape (unused operands are 0)."""

@final
class Dynamics:
    """A model usable by the integrators and Gramians (the Rust trait ``obscore::Dynamics``),
    made by the static constructors; it pickles as the constructor call that made it."""

    @staticmethod
    def from_tapes(f: Tape, h: Tape, params: NDArray[np.float64]) -> Dynamics:
        """A model from the tapes of f and h and the parameter values."""

    @staticmethod
    def linear(
        a: NDArray[np.float64],
        b: NDArray[np.float64],
        c: NDArray[np.float64],
        d: NDArray[np.float64],
    ) -> Dynamics:
        """ẋ = A x + B u, y = C x + D u."""

    @staticmethod
    def tanh_network(
        a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]
    ) -> Dynamics:
        """ẋ = A tanh(x) + B u, y = C x."""

    @staticmethod
    def sis(
        n: int,
        edges: NDArray[np.int64],
        weights: NDArray[np.float64],
        beta: NDArray[np.float64],
        delta: NDArray[np.float64],
        outputs: NDArray[np.int64],
    ) -> Dynamics:
        """The SIS epidemic network (8.3): graph of ``n`` nodes, ``edges`` (M, 2) int64,
        ``weights`` (M,); ``beta`` and ``delta`` (1 or n values); ``outputs`` (K,) sensed
        nodes."""

    @staticmethod
    def goodwin(
        n: int,
        edges: NDArray[np.int64],
        weights: NDArray[np.float64],
        p: float,
        b: NDArray[np.float64],
        outputs: NDArray[np.int64],
    ) -> Dynamics:
        """The Goodwin-oscillator network (8.28): graph as for :meth:`sis`, cooperativity
        ``p``, rates ``b`` (3,), ``outputs`` (K,) sensed states (node-major 3·i + c)."""

    @staticmethod
    def optic_flow_robot(
        walls: NDArray[np.float64], angles: NDArray[np.float64], rotating: bool
    ) -> Dynamics:
        """The world-frame optic-flow robot (Ch. 7): ``walls`` (W, 4) as (x0, y0, x1, y1),
        sensor ``angles`` (S,) (offsets on the rotating mount when ``rotating``)."""

    @staticmethod
    def consensus_agents(
        n: int,
        edges: NDArray[np.int64],
        weights: NDArray[np.float64],
        agent: Tape,
        params: NDArray[np.float64],
        synchronized: NDArray[np.int64],
        outputs: NDArray[np.int64],
    ) -> Dynamics:
        """Agents ẋᵢ = f(xᵢ) + uᵢ with consensus on the ``synchronized`` states (6.2)–(6.5):
        graph as for :meth:`sis`, the agent's f tape, ``params`` (n_params or n·n_params),
        ``outputs`` (sensed states)."""

    @property
    def n_states(self) -> int: ...
    @property
    def n_inputs(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def kind(self) -> str:
        """The constructor that made the model: ``"from_tapes"``, ``"linear"``, ..."""

    def rhs(
        self, t: float, x: NDArray[np.float64], u: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """f(t, x, u) on a batch: ``x`` (L, n), ``u`` (L, m) or None for u = 0; returns
        (L, n)."""

@final
class RunSpec:
    """What every run needs besides the model and the initial states: the output grid (the
    uniform grid of ``t_final`` and ``dt``, or ``times``), the integrator (a name of
    :data:`METHODS` with its options) and the input (a kind of :data:`INPUT_KINDS` with its
    parts). Validated when made; built by :func:`obsrs.simulation.run_spec`."""

    def __new__(
        cls,
        t_final: float | None = None,
        dt: float | None = None,
        times: Sequence[float] | None = None,
        method: str = ...,
        rtol: float = ...,
        atol: float = ...,
        substeps: int = ...,
        max_steps: int = ...,
        u_kind: str = "none",
        u_times: Sequence[float] | None = None,
        u_values: Sequence[float] | None = None,
        u_callback: Any = None,
    ) -> Self:
        """The integrator options default to :data:`DEFAULTS`; ``u_values`` is the constant
        (m,) or the samples (len(u_times)·m,) row-major; ``u_callback(t, x)`` takes x (L, n)
        float64 and returns (L, m) float64."""

    @property
    def t(self) -> NDArray[np.float64]:
        """The output grid (N,)."""

    @property
    def method(self) -> str: ...
    @property
    def u_kind(self) -> str: ...

@final
class PlacementProblem:
    """A validated, Jacobi-scaled sensor-placement problem (``obscore::placement::Problem``).

    The solvers return a dict with ``sensors`` (list[int]), ``cost`` (float), ``lower_bound``
    (float), ``status`` (str), ``nodes`` (int) and ``history`` (list of (iteration, lower,
    upper, seconds)). A failed solver step raises :class:`obsrs.SolverError`."""

    def __new__(
        cls,
        gramians: NDArray[np.float64],
        r: float,
        weights: NDArray[np.float64] | None = None,
        singular_tol: float = ...,
        ridge: float = ...,
    ) -> Self:
        """``gramians`` (K, s, s) per-sensor Gramians, ``r`` the number of sensors (or the
        budget with ``weights`` (K,)); ``singular_tol`` defaults to :data:`SINGULAR_TOL`,
        ``ridge`` to ``DEFAULTS["ridge"]``."""

    @property
    def k(self) -> int:
        """The number K of candidate sensors."""

    @property
    def s(self) -> int:
        """The size s of the Gramians."""

    @property
    def log_scale(self) -> float: ...
    @property
    def ranks(self) -> list[int]: ...
    def scaled_gramians(self) -> NDArray[np.float64]:
        """The cleaned, Jacobi-scaled Gramians (K, s, s)."""

    def cost(self, sensors: Sequence[int]) -> float:
        """The cost of the sensor set ``sensors``."""

    def cost_gradient(self, beta: NDArray[np.float64]) -> tuple[float, NDArray[np.float64], bool]:
        """(cost, gradient, regularised) of (6.11) at a continuous ``beta`` (K,)."""

    def concavity_bound(self, beta: NDArray[np.float64]) -> float:
        """Certified lower bound on the optimal cost from the linearisation point M(beta)."""

    def greedy(self, swap: bool = True) -> dict[str, Any]:
        """Greedy placement, improved by swaps when ``swap``."""

    def exhaustive(self, max_subsets: int) -> dict[str, Any]:
        """Exhaustive search over at most ``max_subsets`` subsets."""

@final
class PlacementBnb:
    """A resumable branch and bound (``obscore::placement::BranchAndBound``); it pickles with
    its search state, so a search can be saved and continued elsewhere."""

    def __new__(
        cls,
        problem: PlacementProblem,
        gap_tol: float = ...,
        time_limit: float = ...,
        max_nodes: int | None = None,
        target: float | None = None,
        initial: Sequence[int] | None = None,
        strengthened: bool = True,
    ) -> Self:
        """``gap_tol`` defaults to ``DEFAULTS["gap_tol"]``; ``time_limit`` in seconds (default:
        none); ``initial`` an incumbent sensor set; ``strengthened=False`` is the plain search
        (concavity bound only, no fixing, no batches, no roundings: the benchmark baseline)."""

    def step(self, seconds: float) -> bool:
        """Runs for at most ``seconds``; returns True when finished."""

    def progress(self) -> tuple[float, float, int, int, float]:
        """(incumbent cost, certified lower bound, nodes, open nodes, seconds)."""

    def result(self) -> dict[str, Any]:
        """The placement found so far, as the dicts of :class:`PlacementProblem`."""

@final
class PrivacyGraph:
    """The graph of a private network (``obscore::online::PrivacyGraph``, Section 6.3): N
    nodes and M edges (i, j) in incidence-column order. A horizon is (t_start, t_final) with
    t_final = inf for [t_start, ∞); (0, inf) is the infinite horizon. ``gradient`` is
    ``"exact"`` or ``"dissertation"``."""

    def __new__(cls, n: int, edges: NDArray[np.int64]) -> Self:
        """``edges`` (M, 2) int64 node indices."""

    @property
    def n_nodes(self) -> int: ...
    @property
    def n_edges(self) -> int: ...
    def leakage(self, w: NDArray[np.float64], node: int, t_start: float, t_final: float) -> float:
        """tr W_O of ``node`` at the weights ``w`` (M,) (without γ)."""

    def leakage_all(
        self, w: NDArray[np.float64], t_start: float, t_final: float
    ) -> NDArray[np.float64]:
        """tr W_O of every node (N,)."""

    def loss_gradient(
        self,
        w: NDArray[np.float64],
        node: int,
        t_start: float,
        t_final: float,
        gamma: float,
        gradient: str,
    ) -> tuple[float, NDArray[np.float64]]:
        """(tr W_O + γ‖w‖², its gradient (M,))."""

    def total_loss(
        self,
        w: NDArray[np.float64],
        nodes: NDArray[np.int64],
        t_start: NDArray[np.float64],
        t_final: NDArray[np.float64],
        counts: NDArray[np.float64],
        gamma: float,
        gradient: str,
    ) -> tuple[float, NDArray[np.float64]]:
        """Σ counts·(tr W_O + γ‖w‖²) over the terms (node, window) and its gradient."""

    def term_leakages(
        self,
        w: NDArray[np.float64],
        nodes: NDArray[np.int64],
        t_start: NDArray[np.float64],
        t_final: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """tr W_O of every term (node, window) at ``w``."""

    def parameters(
        self,
        w_min: NDArray[np.float64],
        w_max: NDArray[np.float64],
        gamma: float,
        t_start: NDArray[np.float64],
        t_final: NDArray[np.float64],
        gradient_bound: float | None,
        alpha: float | None,
        beta_rule: str,
        beta: float | None,
    ) -> dict[str, Any]:
        """D, G, alpha, beta, eps (floats), G_given, alpha_given, convex, bound_applies
        (bools) for the box, γ and the horizons; ``beta_rule`` is "hak07", "dissertation"
        or "value" (with ``beta``)."""

    def online_newton_step(
        self,
        rounds: int,
        w0: NDArray[np.float64],
        w_min: NDArray[np.float64],
        w_max: NDArray[np.float64],
        gamma: float,
        t_start: NDArray[np.float64],
        t_final: NDArray[np.float64],
        gradient: str,
        beta: float,
        eps: float,
        inverse: str,
        keep_weights: bool,
        adversary: str,
        node: int | None = None,
        schedule: NDArray[np.int64] | None = None,
        callback: Any = None,
    ) -> dict[str, Any]:
        """Algorithm 3 for ``rounds`` rounds (one horizon, or one per round). ``adversary``:
        "fixed" (``node``), "schedule" (``schedule`` (T,)), "most-leaking" or "callback"
        (``callback(s, w) -> node index``, called with the GIL). ``inverse``: "dense" or
        "low-rank". Returns ``weights`` (T, M) or None, ``w_final``, ``attacked``,
        ``losses``, ``leakages``, ``gradient_norms``, ``q``, ``projection_iterations`` and
        ``inverse``."""

def project_box_dense(
    a: NDArray[np.float64],
    y: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
) -> dict[str, Any]:
    """argmin_{lo ≤ x ≤ hi} (y − x)ᵀ a (y − x) for a symmetric positive definite ``a``
    (m, m): ``x``, ``active`` (−1 lower, 0 free, +1 upper), ``iterations``, ``products``,
    ``fallback``."""

def simulate(
    model: Dynamics,
    x0: NDArray[np.float64],
    spec: RunSpec,
    store_states: bool,
    params: NDArray[np.float64] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """Integrates the batch ``x0`` (L, n), with ``params`` (L, q) per lane if given. Returns
    ``t`` (N,) the grid, ``y`` (N, L, p) and, with ``store_states``, ``x`` (N, L, n)."""

def time_grid(t_final: float, dt: float) -> NDArray[np.float64]:
    """The uniform output grid 0, dt, ..., t_final (``obscore::Grid::uniform``)."""

def observability_gramian(
    model: Dynamics,
    x0: NDArray[np.float64],
    directions: Sequence[int] | None,
    eps: Sequence[float],
    split: bool,
    running: bool,
    spec: RunSpec,
) -> dict[str, NDArray[np.float64]]:
    """Empirical observability Gramian at ``x0`` (n,) over the perturbed ``directions`` (all
    states if None), averaged over ``eps``. Returns ``total`` (s, s) and ``t`` (N,) the grid
    the quadrature used; with ``split`` also ``split`` (p, s, s); with ``running`` also
    ``running`` (N, c, s, s), W(t_k) on the grid, with c = p channels if ``split`` else 1."""

def controllability_gramian(
    model: Dynamics,
    x0: NDArray[np.float64],
    eps: Sequence[float],
    split: bool,
    running: bool,
    spec: RunSpec,
) -> dict[str, NDArray[np.float64]]:
    """Empirical controllability Gramian at ``x0`` (n,), averaged over ``eps``. Returns
    ``total`` (n, n) and ``t``; with ``split`` also ``split`` (m, n, n); with ``running`` also
    ``running`` (N, c, n, n), with c = m channels if ``split`` else 1."""

def ray_distances(
    walls: NDArray[np.float64], poses: NDArray[np.float64], angles: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Ray-cast distances (``obscore::models::robot::distances``): ``walls`` (W, 4), ``poses``
    (L, 3) (x, y, θ), sensor ``angles`` (S,); returns the distances (L, S) (∞ for no hit) and
    the walls hit (L, S) (−1 for none)."""

def output_gram(
    model: Dynamics,
    x0: NDArray[np.float64],
    cols: int,
    split: bool,
    running: bool,
    spec: RunSpec,
) -> dict[str, NDArray[np.float64]]:
    """∫ Y(t)ᵀ Y(t) dt along the trajectory from ``x0``, the outputs read as a matrix Y of
    ``cols`` columns (the local Gramian (2.21) for the variational system, Y = HΦ). Returns
    ``total`` (cols, cols) and ``t``; with ``split`` one Gramian per row of Y; with
    ``running`` the values on the grid, as :func:`observability_gramian`."""

def observability_gramian_batch(
    model: Dynamics,
    x0: NDArray[np.float64],
    directions: Sequence[int] | None,
    eps: Sequence[float],
    split: bool,
    running: bool,
    spec: RunSpec,
    params: NDArray[np.float64] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """One observability Gramian per row of ``x0`` (B, n) (and of ``params`` (B, q)), all
    lanes integrated together. Returns ``total`` (B, s, s), ``t``, and as asked ``split``
    (B·c, s, s) and ``running`` (B·N, c, s, s); member b is bitwise the single call's."""

def controllability_gramian_batch(
    model: Dynamics,
    x0: NDArray[np.float64],
    eps: Sequence[float],
    split: bool,
    running: bool,
    spec: RunSpec,
    params: NDArray[np.float64] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """One controllability Gramian per row of ``x0`` (B, n), as
    :func:`observability_gramian_batch`."""

def output_gram_batch(
    model: Dynamics,
    x0: NDArray[np.float64],
    cols: int,
    split: bool,
    running: bool,
    spec: RunSpec,
    params: NDArray[np.float64] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """:func:`output_gram` for each row of ``x0`` (B, n), as
    :func:`observability_gramian_batch`."""

def input_fields(
    model: Dynamics, t: float, x0: NDArray[np.float64], u0: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The input fields gᵢ(x0) as columns of an (n, m) array, by central differences in u
    about ``u0`` (m,)."""

def ukf(
    model: Dynamics,
    x0: NDArray[np.float64],
    p0: NDArray[np.float64],
    y: NDArray[np.float64],
    r: NDArray[np.float64],
    q: NDArray[np.float64] | None,
    spec: RunSpec,
    alpha: float,
    beta: float,
    kappa: float,
) -> dict[str, NDArray[np.float64]]:
    """B unscented Kalman filters (``obscore::estimation::ukf``) from ``x0`` (B, n), ``p0``
    (B, n, n) at ``spec.t[0]`` over the record ``y`` (B, N, p) measured at ``spec.t``, with
    ``r`` (p, p) and ``q`` (n, n, added per interval) or None. Returns ``t``, ``x`` (B, N, n),
    ``P`` (B, N, n, n), ``innovation`` (B, N, p) and ``S`` (B, N, p, p) after each update."""

def ekf(
    model: Dynamics,
    variational: Dynamics | None,
    eps: float,
    x0: NDArray[np.float64],
    p0: NDArray[np.float64],
    y: NDArray[np.float64],
    r: NDArray[np.float64],
    q: NDArray[np.float64] | None,
    spec: RunSpec,
) -> dict[str, NDArray[np.float64]]:
    """B extended Kalman filters, the Jacobians from ``variational`` (states (x, Φ), outputs
    (h, HΦ)) or, when None, central differences of relative step ``eps``. Arguments and
    result as :func:`ukf`."""

def output_sensitivity(
    model: Dynamics, x0: NDArray[np.float64], eps: float, spec: RunSpec
) -> dict[str, NDArray[np.float64]]:
    """∂y(t_k)/∂x0 and ∂x(t_k)/∂x0 on the grid by central differences ±eps. Returns ``t``,
    ``x`` (N, n), ``y`` (N, p), ``dy`` (N, p, n) and ``dx`` (N, n, n)."""

def step_linearization(
    model: Dynamics, x0: NDArray[np.float64], eps: float, spec: RunSpec
) -> dict[str, NDArray[np.float64]]:
    """The transition matrix of every grid interval and the output Jacobian at every grid
    point, by central differences restarted on the nominal trajectory. Returns ``t``, ``x``
    (N, n), ``y`` (N, p), ``phi`` (N − 1, n, n) and ``c`` (N, p, n)."""
