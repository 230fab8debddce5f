//! Thrust allocation: from a demanded planar wrench u = (F_x, F_y, T_z) to the non-negative
//! thrusts of a redundant thruster layout (paper §4.3, eqs. (57)–(60)).
//!
//! This module owns the efficiency matrix A (3 × N), the one-off construction of the
//! allocation matrices A⁺ and A⁻ by the constrained least-norm problem (59), and the
//! allocation-free runtime kernel of eq. (60). It does not know about campaigns, scale
//! factors or files: the scaling layer chooses λ_x and calls
//! [`EfficiencyMatrix::with_lever_arm_scale`], and the simulation loop owns the thrust
//! buffer and adds the clip counts of [`Allocated`] into the run's saturation statistic.
//!
//! Construction happens once per layout and may fail with an [`AllocationError`]; the
//! kernel cannot fail and does not branch on values, so it serves `f64` and lanes alike.

use core::fmt;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::real::Real;

mod scaled;
pub use scaled::ScaledAllocators;

/// Tolerance on the Euclidean norm of a thruster's direction: |‖d‖ − 1| must not exceed it.
pub const UNIT_DIRECTION_TOL: f64 = 1e-9;

/// Singular values below this fraction of the largest count as zero in the rank test.
const RANK_RTOL: f64 = 1e-10;

/// Relative thresholds, tried in turn, that split a QP solution into its support and its
/// active bounds before polishing. Interior-point iterates leave active bounds at roughly
/// 1e-9 of the active entries, so the first threshold nearly always works; the others
/// cover layouts whose optimum has very small but positive thrusts.
const SUPPORT_RTOLS: [f64; 4] = [1e-6, 1e-4, 1e-8, 1e-3];

/// One of the three components of the planar wrench u = (F_x, F_y, T_z), eq. (57).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Force along the body x axis (N).
    Fx,
    /// Force along the body y axis (N).
    Fy,
    /// Torque about the vertical z axis (N·m).
    Tz,
}

impl Axis {
    /// The axes in row order of A.
    pub const ALL: [Axis; 3] = [Axis::Fx, Axis::Fy, Axis::Tz];

    /// Row of A (and column of A⁺, A⁻) that belongs to this axis.
    pub fn index(self) -> usize {
        match self {
            Axis::Fx => 0,
            Axis::Fy => 1,
            Axis::Tz => 2,
        }
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Axis::Fx => "F_x",
            Axis::Fy => "F_y",
            Axis::Tz => "T_z",
        })
    }
}

/// Sign of a unit demand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sign {
    /// +E_i, solved into a column of A⁺.
    Plus,
    /// −E_i, solved into a column of A⁻.
    Minus,
}

/// A unit demand ±E_i: one of the six right-hand sides of problem (59).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Demand {
    /// Which wrench component is demanded.
    pub axis: Axis,
    /// Whether it is demanded positive (A⁺) or negative (A⁻).
    pub sign: Sign,
}

impl Demand {
    /// The six demands in the order the allocator solves them.
    pub const ALL: [Demand; 6] = [
        Demand::new(Axis::Fx, Sign::Plus),
        Demand::new(Axis::Fy, Sign::Plus),
        Demand::new(Axis::Tz, Sign::Plus),
        Demand::new(Axis::Fx, Sign::Minus),
        Demand::new(Axis::Fy, Sign::Minus),
        Demand::new(Axis::Tz, Sign::Minus),
    ];

    /// A demand of `sign` on `axis`.
    pub const fn new(axis: Axis, sign: Sign) -> Self {
        Self { axis, sign }
    }

    /// The right-hand side ±E_i.
    fn rhs(self) -> Vector3<f64> {
        let mut b = Vector3::zeros();
        b[self.axis.index()] = match self.sign {
            Sign::Plus => 1.0,
            Sign::Minus => -1.0,
        };
        b
    }

    /// What to change in a layout that cannot produce this demand.
    fn hint(self) -> &'static str {
        match (self.axis, self.sign) {
            (Axis::Fx, Sign::Plus) => "add a thruster with a positive x-direction component",
            (Axis::Fx, Sign::Minus) => "add a thruster with a negative x-direction component",
            (Axis::Fy, Sign::Plus) => "add a thruster with a positive y-direction component",
            (Axis::Fy, Sign::Minus) => "add a thruster with a negative y-direction component",
            (Axis::Tz, Sign::Plus) => "add a thruster with a positive torque arm p_x·d_y − p_y·d_x",
            (Axis::Tz, Sign::Minus) => {
                "add a thruster with a negative torque arm p_x·d_y − p_y·d_x"
            }
        }
    }
}

impl fmt::Display for Demand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self.sign {
            Sign::Plus => '+',
            Sign::Minus => '-',
        };
        write!(f, "{s}{}", self.axis)
    }
}

/// Why a layout or matrix cannot be allocated over. Raised at construction only.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AllocationError {
    /// An explicit matrix did not have the three rows F_x, F_y, T_z.
    #[error(
        "efficiency matrix has {rows} rows; give exactly 3 rows (F_x, F_y, T_z) with one column per thruster"
    )]
    WrongRowCount {
        /// Number of rows given.
        rows: usize,
    },
    /// The rows of an explicit matrix differ in length.
    #[error(
        "efficiency matrix row {row} has {len} entries but row 0 has {expected}; give every row one entry per thruster"
    )]
    RaggedRows {
        /// Index of the first row whose length differs from row 0.
        row: usize,
        /// Its length.
        len: usize,
        /// Length of row 0.
        expected: usize,
    },
    /// Fewer than four thrusters cannot positively span the three wrench axes.
    #[error(
        "{count} thrusters cannot produce every planar force and torque with non-negative thrusts; use at least 4"
    )]
    TooFewThrusters {
        /// Number of thrusters given.
        count: usize,
    },
    /// An entry of A is NaN or infinite.
    #[error(
        "efficiency matrix entry at row {row}, thruster {thruster} is {value}; every entry must be finite"
    )]
    NonFiniteEntry {
        /// Row of A (0 = F_x, 1 = F_y, 2 = T_z).
        row: usize,
        /// Column of A.
        thruster: usize,
        /// The offending value.
        value: f64,
    },
    /// A thruster's position or direction is NaN or infinite.
    #[error(
        "thruster {thruster} has a non-finite position or direction; give a finite position in metres and a non-zero direction"
    )]
    NonFiniteThruster {
        /// Index of the thruster in the layout.
        thruster: usize,
    },
    /// A thruster's direction is not a unit vector.
    #[error(
        "thruster {thruster} has a direction of norm {norm}; give a unit vector (within 1e-9) or build the thruster with Thruster::normalised"
    )]
    NonUnitDirection {
        /// Index of the thruster in the layout.
        thruster: usize,
        /// Euclidean norm of the direction given.
        norm: f64,
    },
    /// The thrusters cannot produce F_x, F_y and T_z independently.
    #[error(
        "efficiency matrix has rank {rank} (singular values {singular_values:?}); the thrusters cannot produce F_x, F_y and T_z independently, for example because all lines of action meet in one point or are parallel; move or reorient a thruster"
    )]
    RankDeficient {
        /// Numerical rank of A.
        rank: usize,
        /// Singular values of A, descending.
        singular_values: [f64; 3],
    },
    /// The saturation limit is not a positive finite force.
    #[error(
        "maximum thrust {value} N is not positive and finite; give a positive value, or none for no saturation"
    )]
    InvalidMaxThrust {
        /// The value given, in newtons.
        value: f64,
    },
    /// Some unit demand has no non-negative solution: problem (59) is infeasible.
    #[error("{}", unreachable_message(.demands))]
    Unreachable {
        /// Every demand found infeasible, in solve order.
        demands: Vec<Demand>,
    },
    /// The QP solver stopped without a solution or an infeasibility certificate.
    #[error(
        "QP for {demand} stopped with status {status:?} after {iterations} iterations; the layout is probably badly conditioned: express lever arms in metres and check the directions"
    )]
    SolverFailed {
        /// The demand being solved.
        demand: Demand,
        /// Clarabel's final status.
        status: SolverStatus,
        /// Iterations spent.
        iterations: u32,
    },
    /// Clarabel refused the problem data or an update of it.
    #[error(
        "QP solver rejected the allocation problem: {reason}; this is a bug in dfsim, please report it"
    )]
    SolverSetup {
        /// Clarabel's message.
        reason: String,
    },
}

fn unreachable_message(demands: &[Demand]) -> String {
    let parts: Vec<String> = demands
        .iter()
        .map(|d| {
            format!(
                "thruster layout cannot produce {d} with non-negative thrusts; {}",
                d.hint()
            )
        })
        .collect();
    parts.join("; ")
}

/// One thruster of a planar layout, in the body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thruster {
    /// Position of the thruster relative to the centre of mass (m).
    pub position_m: [f64; 2],
    /// Unit direction of the force the thruster exerts on the body (opposite to its exhaust).
    pub direction: [f64; 2],
}

impl Thruster {
    /// A thruster whose direction is `direction` divided by its norm.
    ///
    /// Published layouts print directions rounded (Table 6 gives 0.707 for 1/√2, norm
    /// 0.99985), which [`ThrusterLayout::new`] would reject as non-unit; this constructor
    /// makes the normalisation explicit at the call site. A zero direction becomes NaN and is
    /// then rejected by [`ThrusterLayout::new`].
    pub fn normalised(position_m: [f64; 2], direction: [f64; 2]) -> Self {
        let norm = direction[0].hypot(direction[1]);
        Self {
            position_m,
            direction: [direction[0] / norm, direction[1] / norm],
        }
    }

    /// Column of A for this thruster: (d_x, d_y, p_x·d_y − p_y·d_x), the wrench of one newton.
    pub fn wrench_per_newton(&self) -> [f64; 3] {
        let [px, py] = self.position_m;
        let [dx, dy] = self.direction;
        [dx, dy, px * dy - py * dx]
    }
}

/// A validated planar thruster layout: finite positions and unit directions.
#[derive(Debug, Clone, PartialEq)]
pub struct ThrusterLayout {
    thrusters: Vec<Thruster>,
}

impl ThrusterLayout {
    /// Validate `thrusters`: every position and direction finite, every direction of unit
    /// norm within [`UNIT_DIRECTION_TOL`]. The count and rank are checked when the
    /// [`EfficiencyMatrix`] is built, so both construction paths share one set of checks.
    pub fn new(thrusters: Vec<Thruster>) -> Result<Self, AllocationError> {
        for (j, t) in thrusters.iter().enumerate() {
            let finite = t
                .position_m
                .iter()
                .chain(t.direction.iter())
                .all(|v| v.is_finite());
            if !finite {
                return Err(AllocationError::NonFiniteThruster { thruster: j });
            }
            let norm = t.direction[0].hypot(t.direction[1]);
            if (norm - 1.0).abs() > UNIT_DIRECTION_TOL {
                return Err(AllocationError::NonUnitDirection { thruster: j, norm });
            }
        }
        Ok(Self { thrusters })
    }

    /// The thrusters, in column order of A.
    pub fn thrusters(&self) -> &[Thruster] {
        &self.thrusters
    }
}

/// The efficiency matrix A (3 × N): column j is the wrench (F_x, F_y, T_z) that one newton
/// of thruster j exerts, so the applied wrench of thrusts T is A·T.
///
/// # Scaling between prototype and model
/// A thruster's force scales by λ_F and its lever arm by λ_x. A column of A is the wrench per
/// unit thrust, so its force entries (a unit direction) are dimensionless and unchanged,
/// while its torque entry p_x·d_y − p_y·d_x is a length and scales by λ_x:
/// A_model = diag(1, 1, λ_x)·A′_prototype. Hence
/// `model = prototype.with_lever_arm_scale(λ_x)` and
/// `prototype = model.with_lever_arm_scale(1/λ_x)`.
/// For D = diag(1, 1, s) with s > 0, D·A·a = ±E_i ⇔ A·a = ±D⁻¹E_i, and problem (59) is
/// positively homogeneous in its right-hand side, so (D·A)⁺ = A⁺·D⁻¹ and likewise for A⁻:
/// only the torque columns change, by 1/s. With u_model = (λ_F F′_x, λ_F F′_y, λ_F λ_x T′_z),
/// eq. (60) then gives T_model = λ_F·T′ thruster by thruster, which is what similarity needs.
#[derive(Debug, Clone, PartialEq)]
pub struct EfficiencyMatrix {
    a: DMatrix<f64>,
}

impl EfficiencyMatrix {
    /// Build A from a thruster layout, column j = (d_x, d_y, p_x·d_y − p_y·d_x).
    pub fn from_layout(layout: &ThrusterLayout) -> Result<Self, AllocationError> {
        let n = layout.thrusters.len();
        let a = DMatrix::from_fn(3, n, |i, j| layout.thrusters[j].wrench_per_newton()[i]);
        Self::validated(a)
    }

    /// Take A as given: three rows (F_x, F_y, T_z) of one entry per thruster, as printed in
    /// a paper (eq. (A7)) or exported from another tool.
    pub fn from_rows<R: AsRef<[f64]>>(rows: &[R]) -> Result<Self, AllocationError> {
        if rows.len() != 3 {
            return Err(AllocationError::WrongRowCount { rows: rows.len() });
        }
        let expected = rows[0].as_ref().len();
        for (row, r) in rows.iter().enumerate() {
            let len = r.as_ref().len();
            if len != expected {
                return Err(AllocationError::RaggedRows { row, len, expected });
            }
        }
        let a = DMatrix::from_fn(3, expected, |i, j| rows[i].as_ref()[j]);
        Self::validated(a)
    }

    fn validated(a: DMatrix<f64>) -> Result<Self, AllocationError> {
        for j in 0..a.ncols() {
            for row in 0..3 {
                let value = a[(row, j)];
                if !value.is_finite() {
                    return Err(AllocationError::NonFiniteEntry {
                        row,
                        thruster: j,
                        value,
                    });
                }
            }
        }
        if a.ncols() < 4 {
            return Err(AllocationError::TooFewThrusters { count: a.ncols() });
        }
        let sv = a.clone().svd(false, false).singular_values;
        let singular_values = [sv[0], sv[1], sv[2]];
        let rank = singular_values
            .iter()
            .filter(|&&s| s > RANK_RTOL * singular_values[0])
            .count();
        if rank < 3 {
            return Err(AllocationError::RankDeficient {
                rank,
                singular_values,
            });
        }
        Ok(Self { a })
    }

    /// The same thrusters with every lever arm multiplied by `s`: the torque row times `s`.
    ///
    /// See the type's documentation for why this is the whole scaling law of A.
    ///
    /// # Panics
    /// If `s` is not positive and finite: a negative scale would mirror the layout and a zero
    /// one would lose the torque axis, neither of which is a similarity transformation.
    pub fn with_lever_arm_scale(&self, s: f64) -> Self {
        assert!(
            s.is_finite() && s > 0.0,
            "lever-arm scale must be positive and finite, got {s}"
        );
        let mut a = self.a.clone();
        a.row_mut(2).scale_mut(s);
        Self { a }
    }

    /// A as a 3 × N matrix.
    pub fn as_matrix(&self) -> &DMatrix<f64> {
        &self.a
    }

    /// Number of thrusters N.
    pub fn thruster_count(&self) -> usize {
        self.a.ncols()
    }
}

/// How one column of A⁺ or A⁻ was obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnReport {
    /// The demand ±E_i this column solves.
    pub demand: Demand,
    /// Clarabel's final status (`Solved`, or `AlmostSolved` which is accepted with this note).
    pub status: SolverStatus,
    /// Interior-point iterations spent on this column.
    pub iterations: u32,
    /// Thrusters with non-zero coefficient, ascending.
    pub support: Vec<usize>,
    /// Multipliers ν of the equality A·a = ±E_i, with a = Aᵀν + μ, μ ≥ 0 at the optimum.
    pub multipliers: [f64; 3],
    /// True when the column is the exact least-norm solution on its support and passed the
    /// KKT check; false when the clarabel iterate (clipped at zero) is used instead, in which
    /// case A·a = ±E_i holds only to the solver's tolerance (about 1e-8).
    pub polished: bool,
}

/// Effort spent building A⁺ and A⁻, kept beside the result so that a change shows in review.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpStats {
    /// QP solves (six for a feasible layout).
    pub solves: u32,
    /// Interior-point iterations over all solves.
    pub iterations: u32,
    /// Wall time to set up the solver once (factorisation structures, equilibration).
    pub setup_time: Duration,
    /// Wall time inside `solve()`, summed over the solves, measured here because
    /// clarabel's own `solve_time` accumulates across data updates.
    pub solve_time: Duration,
    /// Columns on which the polish failed and the clarabel iterate was kept.
    pub polish_fallbacks: u32,
    /// Solves that ended `AlmostSolved` rather than `Solved`.
    pub almost_solved: u32,
}

/// The allocation matrices A⁺ and A⁻ of one layout (eqs. (58)–(59)), built once.
#[derive(Debug, Clone)]
pub struct Allocator {
    a: DMatrix<f64>,
    a_plus: DMatrix<f64>,
    a_minus: DMatrix<f64>,
    max_thrust_n: Option<f64>,
    /// Shared: every scaled copy of a layout reports the same solves.
    columns: Arc<[ColumnReport]>,
    stats: QpStats,
}

impl Allocator {
    /// Solve problem (59) for each of the six demands ±E_i and polish each solution.
    ///
    /// Column i of A⁺ is argmin ½‖a‖² subject to A·a = E_i, a ≥ 0; column i of A⁻ uses −E_i.
    /// Clarabel finds the support; the column is then recomputed exactly on that support as
    /// a_S = A_Sᵀ(A_S A_Sᵀ)⁻¹E_i and accepted when it passes the KKT conditions of (59), so that
    /// A·A⁺ = E holds to round-off and prototype and model agree to round-off.
    ///
    /// `max_thrust_n` is the per-thruster saturation (N) applied by the kernel, or `None`.
    pub fn new(
        matrix: &EfficiencyMatrix,
        max_thrust_n: Option<f64>,
    ) -> Result<Self, AllocationError> {
        if let Some(value) = max_thrust_n
            && !(value.is_finite() && value > 0.0)
        {
            return Err(AllocationError::InvalidMaxThrust { value });
        }
        let a = matrix.a.clone();
        let n = a.ncols();
        let mut qp = LeastNormQp::new(&a, Demand::ALL[0])?;
        let mut a_plus = DMatrix::zeros(n, 3);
        let mut a_minus = DMatrix::zeros(n, 3);
        let mut columns = Vec::with_capacity(6);
        let mut unreachable = Vec::new();
        for demand in Demand::ALL {
            let solved = qp.solve(demand)?;
            match solved.status {
                SolverStatus::Solved | SolverStatus::AlmostSolved => {}
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                    unreachable.push(demand);
                    continue;
                }
                status => {
                    return Err(AllocationError::SolverFailed {
                        demand,
                        status,
                        iterations: solved.iterations,
                    });
                }
            }
            let b = demand.rhs();
            let (x, nu, polished) = match polish(&a, &solved.x, &b) {
                Some((x, nu)) => (x, nu, true),
                None => {
                    let x = solved.x.map(|v| v.max(0.0));
                    (x, solved.nu, false)
                }
            };
            if !polished {
                qp.stats.polish_fallbacks += 1;
            }
            if solved.status == SolverStatus::AlmostSolved {
                qp.stats.almost_solved += 1;
            }
            let target = match demand.sign {
                Sign::Plus => &mut a_plus,
                Sign::Minus => &mut a_minus,
            };
            target.set_column(demand.axis.index(), &x);
            columns.push(ColumnReport {
                demand,
                status: solved.status,
                iterations: solved.iterations,
                support: (0..n).filter(|&j| x[j] > 0.0).collect(),
                multipliers: [nu[0], nu[1], nu[2]],
                polished,
            });
        }
        if !unreachable.is_empty() {
            return Err(AllocationError::Unreachable {
                demands: unreachable,
            });
        }
        Ok(Self {
            a,
            a_plus,
            a_minus,
            max_thrust_n,
            columns: columns.into(),
            stats: qp.stats,
        })
    }

    /// The efficiency matrix A (3 × N).
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }

    /// A⁺ (N × 3): thrusts per unit positive demand, A·A⁺ = E.
    pub fn a_plus(&self) -> &DMatrix<f64> {
        &self.a_plus
    }

    /// A⁻ (N × 3): thrusts per unit negative demand, A·A⁻ = −E.
    pub fn a_minus(&self) -> &DMatrix<f64> {
        &self.a_minus
    }

    /// Number of thrusters N.
    pub fn thruster_count(&self) -> usize {
        self.a.ncols()
    }

    /// Per-thruster saturation (N), if any.
    pub fn max_thrust_n(&self) -> Option<f64> {
        self.max_thrust_n
    }

    /// Appends the bits of what the kernel reads (A, A⁺, A⁻ and the saturation) to `out`:
    /// two allocators with the same fingerprint allocate the same thrusts, bit for bit.
    pub fn fingerprint(&self, out: &mut Vec<u64>) {
        out.push(self.thruster_count() as u64);
        for m in [&self.a, &self.a_plus, &self.a_minus] {
            out.extend(m.iter().map(|v| v.to_bits()));
        }
        out.push(self.max_thrust_n.map_or(u64::MAX, f64::to_bits));
        out.push(u64::from(self.max_thrust_n.is_some()));
    }

    /// How each column was obtained, in [`Demand::ALL`] order.
    pub fn columns(&self) -> &[ColumnReport] {
        &self.columns
    }

    /// QP effort spent in [`Allocator::new`].
    pub fn stats(&self) -> &QpStats {
        &self.stats
    }

    /// The allocator of the same layout seen through the scaling laws, without a new QP.
    ///
    /// Scaling every lever arm by `s` scales the torque row of A by `s`: A' = S·A with
    /// S = diag(1, 1, s). Then A'·a = E_i ⟺ A·a = E_i/S_ii, and because problem (59) is
    /// strictly convex with a positively homogeneous solution, column i of A'^± is column i
    /// of A^± divided by S_ii. So the force columns stay, and the torque column is divided
    /// by `s`: the exact image of the solved problem, where a second QP solve would only
    /// agree to its tolerance. `max_thrust_n` is the other side's saturation (N).
    pub fn scaled(&self, s: f64, max_thrust_n: Option<f64>) -> Self {
        let mut a = self.a.clone();
        let mut a_plus = self.a_plus.clone();
        let mut a_minus = self.a_minus.clone();
        for j in 0..a.ncols() {
            a[(2, j)] *= s;
            a_plus[(j, 2)] /= s;
            a_minus[(j, 2)] /= s;
        }
        Self {
            a,
            a_plus,
            a_minus,
            max_thrust_n,
            columns: self.columns.clone(),
            stats: self.stats,
        }
    }
}

/// Outcome of one clarabel solve.
struct QpSolution {
    status: SolverStatus,
    iterations: u32,
    x: DVector<f64>,
    nu: Vector3<f64>,
}

/// min ½‖a‖² s.t. A a = b, a ≥ 0, set up once and re-solved with new b.
///
/// Clarabel's form is min ½xᵀPx + qᵀx s.t. Gx + s = h, s ∈ K, here with P = I, q = 0,
/// G = [A; −I], h = [b; 0] and K = {0}³ × ℝ₊ᴺ.
struct LeastNormQp {
    solver: DefaultSolver<f64>,
    h: Vec<f64>,
    stats: QpStats,
}

impl LeastNormQp {
    fn new(a: &DMatrix<f64>, first: Demand) -> Result<Self, AllocationError> {
        let n = a.ncols();
        let p = CscMatrix::identity(n);
        let q = vec![0.0; n];
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::with_capacity(4 * n);
        let mut nzval = Vec::with_capacity(4 * n);
        colptr.push(0);
        for j in 0..n {
            for i in 0..3 {
                if a[(i, j)] != 0.0 {
                    rowval.push(i);
                    nzval.push(a[(i, j)]);
                }
            }
            rowval.push(3 + j);
            nzval.push(-1.0);
            colptr.push(rowval.len());
        }
        let g = CscMatrix::new(3 + n, n, colptr, rowval, nzval);
        let mut h = vec![0.0; 3 + n];
        h[..3].copy_from_slice(first.rhs().as_slice());
        let cones = [ZeroConeT(3), NonnegativeConeT(n)];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            // Presolve off keeps `update_b` legal, so one solver serves all six demands.
            .presolve_enable(false)
            .build()
            .map_err(|e| AllocationError::SolverSetup {
                reason: e.to_string(),
            })?;
        let start = Instant::now();
        let solver = DefaultSolver::new(&p, &q, &g, &h, &cones, settings).map_err(|e| {
            AllocationError::SolverSetup {
                reason: e.to_string(),
            }
        })?;
        let stats = QpStats {
            setup_time: start.elapsed(),
            ..QpStats::default()
        };
        Ok(Self { solver, h, stats })
    }

    fn solve(&mut self, demand: Demand) -> Result<QpSolution, AllocationError> {
        self.h[..3].copy_from_slice(demand.rhs().as_slice());
        self.solver
            .update_b(&self.h)
            .map_err(|e| AllocationError::SolverSetup {
                reason: e.to_string(),
            })?;
        let start = Instant::now();
        self.solver.solve();
        self.stats.solve_time += start.elapsed();
        let sol = &self.solver.solution;
        self.stats.solves += 1;
        self.stats.iterations += sol.iterations;
        // Stationarity of clarabel's Lagrangian: x = −Gᵀz = −Aᵀz_eq + z_nonneg, so ν = −z_eq.
        Ok(QpSolution {
            status: sol.status,
            iterations: sol.iterations,
            x: DVector::from_column_slice(&sol.x),
            nu: Vector3::new(-sol.z[0], -sol.z[1], -sol.z[2]),
        })
    }
}

/// Least-norm solution of A_S a_S = b on the columns `support` of `a`: a_S = A_Sᵀν with
/// (A_S A_Sᵀ)ν = b. Returns (a_S, ν), or `None` when b is not reachable on the support.
///
/// Cholesky with one step of iterative refinement brings A_S a_S − b to round-off; a support
/// of rank < 3 (a degenerate optimum) falls back to the pseudo-inverse of A_S A_Sᵀ.
fn least_norm_on_support(
    a: &DMatrix<f64>,
    support: &[usize],
    b: &Vector3<f64>,
) -> Option<(DVector<f64>, Vector3<f64>)> {
    let a_s = DMatrix::from_fn(3, support.len(), |i, k| a[(i, support[k])]);
    let g: Matrix3<f64> = Matrix3::from_fn(|i, k| a_s.row(i).dot(&a_s.row(k)));
    let nu = match g.cholesky() {
        Some(chol) => {
            let mut nu = chol.solve(b);
            let r = b - &a_s * (a_s.transpose() * nu);
            nu += chol.solve(&r);
            nu
        }
        None => g.pseudo_inverse(RANK_RTOL * g.norm()).ok()? * b,
    };
    let x_s = a_s.transpose() * nu;
    let residual = (&a_s * &x_s - b).amax();
    let scale = a_s.amax().max(1.0) * x_s.amax().max(1.0);
    (residual <= 1e-12 * scale).then_some((x_s, nu))
}

/// Turn an approximate solution of (59) into the exact one, or `None` if it does not check.
///
/// With S the support guessed from `x_qp`, the candidate a (a_S from
/// [`least_norm_on_support`], zero elsewhere) is optimal for the strictly convex problem (59)
/// exactly when the KKT conditions hold: A a = b, a ≥ 0, and a = Aᵀν + μ with μ ≥ 0 and
/// μ_j a_j = 0. On S, a_S = A_Sᵀν gives μ_S = 0; off S, a_j = 0 so μ_j = −(Aᵀν)_j must be
/// non-negative, i.e. no inactive thruster would lower the norm if switched on.
fn polish(
    a: &DMatrix<f64>,
    x_qp: &DVector<f64>,
    b: &Vector3<f64>,
) -> Option<(DVector<f64>, Vector3<f64>)> {
    let n = a.ncols();
    let peak = x_qp.amax();
    let mut tried: Vec<Vec<usize>> = Vec::new();
    for rtol in SUPPORT_RTOLS {
        let support: Vec<usize> = (0..n).filter(|&j| x_qp[j] > rtol * peak).collect();
        if support.is_empty() || tried.contains(&support) {
            continue;
        }
        if let Some(x) = kkt_checked(a, &support, b) {
            return Some(x);
        }
        tried.push(support);
    }
    None
}

fn kkt_checked(
    a: &DMatrix<f64>,
    support: &[usize],
    b: &Vector3<f64>,
) -> Option<(DVector<f64>, Vector3<f64>)> {
    let (x_s, nu) = least_norm_on_support(a, support, b)?;
    let peak = x_s.amax();
    // Primal feasibility a_S ≥ 0; entries at round-off below zero belong to the bound.
    if x_s.iter().any(|&v| v < -1e-12 * peak) {
        return None;
    }
    // Dual feasibility μ_j = −(Aᵀν)_j ≥ 0 for every thruster off the support.
    let nu_norm = nu.norm();
    for j in (0..a.ncols()).filter(|j| !support.contains(j)) {
        let col = a.column(j);
        if col.dot(&nu) > 1e-9 * col.norm() * nu_norm {
            return None;
        }
    }
    let mut x = DVector::zeros(a.ncols());
    for (k, &j) in support.iter().enumerate() {
        x[j] = x_s[k].max(0.0);
    }
    Some((x, nu))
}

/// Coefficients of one thruster, laid out for the kernel's inner loop.
#[derive(Debug, Clone, Copy)]
struct ThrusterCoeffs<T> {
    /// Row j of A⁺.
    plus: [T; 3],
    /// Row j of A⁻.
    minus: [T; 3],
    /// Column j of A.
    wrench: [T; 3],
}

/// Result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocated<T> {
    /// Applied wrench A·T after saturation: (F_x (N), F_y (N), T_z (N·m)).
    pub applied: [T; 3],
    /// Thrusters clipped at the maximum, per lane (0 without saturation). Sum it over the
    /// run's steps into the run's saturation statistic.
    pub clipped: T,
}

/// The runtime side of eq. (60), generic over the scalar or lane type `T`.
///
/// Built once from an [`Allocator`]; [`AllocationKernel::allocate`] allocates nothing and
/// selects lane-wise instead of branching on values.
#[derive(Debug, Clone)]
pub struct AllocationKernel<T: Real> {
    coeffs: Vec<ThrusterCoeffs<T>>,
    max_thrust: Option<T>,
}

impl<T: Real> AllocationKernel<T> {
    /// Copy A, A⁺, A⁻ and the saturation out of `allocator` into per-thruster coefficients.
    pub fn new(allocator: &Allocator) -> Self {
        let coeffs = (0..allocator.thruster_count())
            .map(|j| ThrusterCoeffs {
                plus: core::array::from_fn(|i| T::splat(allocator.a_plus[(j, i)])),
                minus: core::array::from_fn(|i| T::splat(allocator.a_minus[(j, i)])),
                wrench: core::array::from_fn(|i| T::splat(allocator.a[(i, j)])),
            })
            .collect();
        Self {
            coeffs,
            max_thrust: allocator.max_thrust_n.map(T::splat),
        }
    }

    /// Lane `l` allocates with `allocators[l]`, so runs whose layouts differ (e.g. by the
    /// lever-arm scale) share one lane value. All must have the same thruster count. A lane
    /// without saturation gets T_max = +∞, which clips nothing: min(T, ∞) = T and T > ∞ is
    /// false, bit for bit what skipping the clip gives.
    ///
    /// # Panics
    /// If `allocators.len()` is not `T::LANES` or the thruster counts differ.
    // `always`: see [`crate::discretize::StepMap::from_lanes`].
    #[inline(always)]
    pub fn from_lanes(allocators: &[&Allocator]) -> Self {
        assert_eq!(allocators.len(), T::LANES, "one allocator per lane");
        let n = allocators[0].thruster_count();
        assert!(
            allocators.iter().all(|a| a.thruster_count() == n),
            "lanes must have the same thruster count"
        );
        // Column-major storage read as slices: A⁺ and A⁻ are N × 3, A is 3 × N. Indexing
        // the matrices by (row, column) cost some 20 instructions a coefficient, a few
        // thousand per lane group.
        // Lanes of one campaign side usually share one allocator (`ScaledAllocators`):
        // then each coefficient is read once and splat. A function and plain loops, not
        // closures, so that the lane operations are inlined with the caller's instruction
        // set.
        #[inline(always)]
        fn lane_coeff<T: Real>(
            allocators: &[&Allocator],
            shared: bool,
            m: fn(&Allocator) -> &DMatrix<f64>,
            k: usize,
        ) -> T {
            if shared {
                T::splat(m(allocators[0]).as_slice()[k])
            } else {
                T::from_fn(|l| m(allocators[l]).as_slice()[k])
            }
        }
        let first = allocators[0];
        let shared = allocators.iter().all(|a| core::ptr::eq(*a, first));
        let mut coeffs = Vec::with_capacity(n);
        for j in 0..n {
            let mut c = ThrusterCoeffs {
                plus: [T::zero(); 3],
                minus: [T::zero(); 3],
                wrench: [T::zero(); 3],
            };
            for i in 0..3 {
                c.plus[i] = lane_coeff(allocators, shared, Allocator::a_plus, i * n + j);
                c.minus[i] = lane_coeff(allocators, shared, Allocator::a_minus, i * n + j);
                c.wrench[i] = lane_coeff(allocators, shared, Allocator::a, j * 3 + i);
            }
            coeffs.push(c);
        }
        let any_max = allocators.iter().any(|a| a.max_thrust_n.is_some());
        Self {
            coeffs,
            max_thrust: if any_max {
                Some(T::from_fn(|l| {
                    allocators[l].max_thrust_n.unwrap_or(f64::INFINITY)
                }))
            } else {
                None
            },
        }
    }

    /// Number of thrusters N, the length `allocate` expects of its buffer.
    pub fn thruster_count(&self) -> usize {
        self.coeffs.len()
    }

    /// Column j of A: the wrench of a unit thrust of thruster j.
    pub fn wrench_column(&self, j: usize) -> [T; 3] {
        self.coeffs[j].wrench
    }

    /// Thrusts for the demand `u` = (F_x (N), F_y (N), T_z (N·m)) into `thrust_n` (N), and
    /// the wrench they apply.
    ///
    /// eq. (57): u = u⁺ + u⁻ with u⁺ = max(u, 0), u⁻ = min(u, 0);
    /// eq. (60): T = A⁺u⁺ − A⁻u⁻, a sum of products of non-negative factors, so T ≥ 0;
    /// then T_j ← min(T_j, T_max) when a maximum is set, and the applied wrench is A·T.
    /// A NaN component of `u` yields zero thrust on that component (IEEE maxNum/minNum).
    ///
    /// # Panics
    /// If `thrust_n.len()` differs from [`AllocationKernel::thruster_count`].
    // `always`: the lane kernel runs inside `#[target_feature]` functions, and only inlined
    // code inherits their instruction set.
    #[inline(always)]
    pub fn allocate(&self, u: [T; 3], thrust_n: &mut [T]) -> Allocated<T> {
        assert_eq!(
            thrust_n.len(),
            self.coeffs.len(),
            "thrust buffer must have one slot per thruster"
        );
        let zero = T::zero();
        let u_pos = [u[0].max(zero), u[1].max(zero), u[2].max(zero)];
        // −u⁻ = max(−u, 0), so that −A⁻u⁻ is written as a product of non-negatives.
        let u_neg = [(-u[0]).max(zero), (-u[1]).max(zero), (-u[2]).max(zero)];
        let mut applied = [zero; 3];
        let mut clipped = zero;
        for (c, t) in self.coeffs.iter().zip(thrust_n.iter_mut()) {
            // eq. (60): T_j = (A⁺u⁺)_j + (A⁻(−u⁻))_j
            let plus =
                c.plus[2].mul_add(u_pos[2], c.plus[1].mul_add(u_pos[1], c.plus[0] * u_pos[0]));
            let mut tj = c.minus[2].mul_add(
                u_neg[2],
                c.minus[1].mul_add(u_neg[1], c.minus[0].mul_add(u_neg[0], plus)),
            );
            if let Some(max) = self.max_thrust {
                clipped += tj.select_gt(max, T::one(), zero);
                tj = tj.min(max);
            }
            *t = tj;
            applied[0] = c.wrench[0].mul_add(tj, applied[0]);
            applied[1] = c.wrench[1].mul_add(tj, applied[1]);
            applied[2] = c.wrench[2].mul_add(tj, applied[2]);
        }
        Allocated { applied, clipped }
    }
}

/// The paper's thruster data, shared by tests and benches as reference models.
#[allow(
    clippy::approx_constant,
    reason = "the paper prints 0.7071 to four digits; it is data, not 1/√2"
)]
pub mod reference {
    use super::{AllocationError, EfficiencyMatrix, Thruster, ThrusterLayout};

    /// Rows (F_x, F_y, T_z) of the efficiency matrix A as printed in eq. (A7).
    pub const A7_ROWS: [[f64; 8]; 3] = [
        [
            -0.7071, -0.7071, -0.7071, 0.7071, 0.7071, 0.7071, 0.7071, -0.7071,
        ],
        [
            0.7071, -0.7071, -0.7071, -0.7071, -0.7071, 0.7071, 0.7071, 0.7071,
        ],
        [
            0.2510, -0.2510, 0.2510, -0.2510, 0.2510, -0.2510, 0.2510, -0.2510,
        ],
    ];

    /// A⁺ (8 × 3, row per thruster) as printed in eq. (A7), four digits.
    pub const A7_A_PLUS: [[f64; 3]; 8] = [
        [0.0, 0.3535, 0.9959],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.9959],
        [0.3535, 0.0, 0.0],
        [0.3535, 0.0, 0.9959],
        [0.3535, 0.3535, 0.0],
        [0.3535, 0.3535, 0.9959],
        [0.0, 0.3535, 0.0],
    ];

    /// A⁻ (8 × 3, row per thruster) as printed in eq. (A7), four digits.
    pub const A7_A_MINUS: [[f64; 3]; 8] = [
        [0.3535, 0.0, 0.0],
        [0.3535, 0.3535, 0.9959],
        [0.3535, 0.3535, 0.0],
        [0.0, 0.3535, 0.9959],
        [0.0, 0.3535, 0.0],
        [0.0, 0.0, 0.9959],
        [0.0, 0.0, 0.0],
        [0.3535, 0.0, 0.9959],
    ];

    /// Installation positions of Table 6 (m), one per thruster pair.
    pub const TABLE6_POSITIONS_M: [[f64; 2]; 4] =
        [[0.4, 0.0], [0.0, 0.4], [-0.4, 0.0], [0.0, -0.4]];

    /// Orientation vectors τ₁…τ₈ of Table 6, as printed (0.707 for 1/√2).
    pub const TABLE6_ORIENTATIONS: [[f64; 2]; 8] = [
        [0.707, -0.707],
        [0.707, 0.707],
        [0.707, 0.707],
        [-0.707, 0.707],
        [-0.707, 0.707],
        [-0.707, -0.707],
        [-0.707, -0.707],
        [0.707, -0.707],
    ];

    /// The matrix A of eq. (A7).
    pub fn a7() -> EfficiencyMatrix {
        EfficiencyMatrix::from_rows(&A7_ROWS).expect("eq. (A7) is a valid efficiency matrix")
    }

    /// The layout of Table 6, thrusters 2k and 2k+1 at position k.
    ///
    /// The force on the body is taken opposite to the printed orientation vector (τ read as
    /// the exhaust direction): that is the reading under which the force rows and every sign
    /// of (A7) are reproduced. Directions are normalised, since 0.707 is not 1/√2.
    pub fn table6_layout() -> Result<ThrusterLayout, AllocationError> {
        let thrusters = TABLE6_ORIENTATIONS
            .iter()
            .enumerate()
            .map(|(j, tau)| Thruster::normalised(TABLE6_POSITIONS_M[j / 2], [-tau[0], -tau[1]]))
            .collect();
        ThrusterLayout::new(thrusters)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_layout() -> EfficiencyMatrix {
        EfficiencyMatrix::from_layout(&reference::table6_layout().unwrap()).unwrap()
    }

    #[test]
    fn demands_display_in_paper_notation() {
        assert_eq!(Demand::new(Axis::Fx, Sign::Plus).to_string(), "+F_x");
        assert_eq!(Demand::new(Axis::Tz, Sign::Minus).to_string(), "-T_z");
        let idx: Vec<usize> = Axis::ALL.iter().map(|a| a.index()).collect();
        assert_eq!(idx, [0, 1, 2]);
    }

    #[test]
    fn unreachable_message_says_what_to_add() {
        let e = AllocationError::Unreachable {
            demands: vec![Demand::new(Axis::Fx, Sign::Plus)],
        };
        assert_eq!(
            e.to_string(),
            "thruster layout cannot produce +F_x with non-negative thrusts; \
             add a thruster with a positive x-direction component"
        );
    }

    #[test]
    fn wrench_per_newton_is_direction_and_moment_arm() {
        let t = Thruster {
            position_m: [0.5, -0.25],
            direction: [0.6, 0.8],
        };
        // p_x·d_y − p_y·d_x = 0.5·0.8 + 0.25·0.6
        assert_eq!(t.wrench_per_newton(), [0.6, 0.8, 0.4 + 0.15]);
    }

    #[test]
    fn normalised_direction_has_unit_norm() {
        let t = Thruster::normalised([0.0, 0.0], [0.707, -0.707]);
        let norm = t.direction[0].hypot(t.direction[1]);
        assert!((norm - 1.0).abs() <= 1e-15);
        assert!(ThrusterLayout::new(vec![t]).is_ok());
        let zero = Thruster::normalised([0.0, 0.0], [0.0, 0.0]);
        assert_eq!(
            ThrusterLayout::new(vec![zero]),
            Err(AllocationError::NonFiniteThruster { thruster: 0 })
        );
    }

    #[test]
    fn lever_arm_scale_multiplies_only_the_torque_row() {
        let a = reference::a7();
        let s = a.with_lever_arm_scale(4.0);
        for j in 0..8 {
            assert_eq!(s.as_matrix()[(0, j)], a.as_matrix()[(0, j)]);
            assert_eq!(s.as_matrix()[(1, j)], a.as_matrix()[(1, j)]);
            assert_eq!(s.as_matrix()[(2, j)], 4.0 * a.as_matrix()[(2, j)]);
        }
    }

    #[test]
    #[should_panic(expected = "lever-arm scale must be positive")]
    fn negative_lever_arm_scale_is_a_contract_breach() {
        let _ = reference::a7().with_lever_arm_scale(-1.0);
    }

    #[test]
    fn least_norm_on_full_support_is_pseudo_inverse() {
        let a = square_layout();
        let b = Vector3::new(0.3, -0.2, 0.1);
        let all: Vec<usize> = (0..8).collect();
        let (x, _) = least_norm_on_support(a.as_matrix(), &all, &b).unwrap();
        let pinv = a.as_matrix().clone().pseudo_inverse(1e-14).unwrap();
        assert!((x - pinv * b).amax() < 1e-14);
    }

    #[test]
    fn polish_rejects_a_support_that_violates_kkt() {
        // +F_x of (A7) on thrusters 0..4 (its optimum is 3..7): not feasible with a ≥ 0.
        let a = reference::a7();
        let wrong = DVector::from_column_slice(&[1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(polish(a.as_matrix(), &wrong, &Vector3::x()).is_none());
        // Its optimal support, but missing one thruster: the KKT check must catch it.
        let short = DVector::from_column_slice(&[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0]);
        assert!(polish(a.as_matrix(), &short, &Vector3::x()).is_none());
    }

    #[test]
    fn degenerate_support_of_rank_one_is_polished() {
        // +F_x and -F_x each come from a single thruster: A_S A_Sᵀ is singular there.
        let rows = [
            [1.0, -1.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 1.0, -1.0, -1.0],
            [0.0, 0.0, 1.0, -1.0, 1.0, -1.0],
        ];
        let alloc = Allocator::new(&EfficiencyMatrix::from_rows(&rows).unwrap(), None).unwrap();
        assert!(alloc.columns().iter().all(|c| c.polished));
        assert_eq!(alloc.columns()[0].support, [0]);
        assert_eq!(
            alloc.a_plus().column(0).as_slice(),
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        );
        let e = DMatrix::<f64>::identity(3, 3);
        assert!((alloc.a() * alloc.a_plus() - &e).amax() <= 1e-15);
        assert!((alloc.a() * alloc.a_minus() + &e).amax() <= 1e-15);
    }

    #[test]
    fn kernel_without_saturation_never_clips() {
        let alloc = Allocator::new(&square_layout(), None).unwrap();
        let kernel = AllocationKernel::<f64>::new(&alloc);
        let mut t = vec![0.0; kernel.thruster_count()];
        let out = kernel.allocate([1e3, -2e3, 5e2], &mut t);
        assert_eq!(out.clipped, 0.0);
        assert!(t.iter().all(|&v| v >= 0.0));
    }

    #[test]
    fn kernel_maps_nan_demand_to_zero_thrust() {
        let alloc = Allocator::new(&square_layout(), None).unwrap();
        let kernel = AllocationKernel::<f64>::new(&alloc);
        let mut t = vec![1.0; 8];
        kernel.allocate([f64::NAN, 0.0, 0.0], &mut t);
        assert!(t.iter().all(|&v| v == 0.0));
    }

    #[test]
    #[should_panic(expected = "one slot per thruster")]
    fn kernel_rejects_a_short_buffer() {
        let alloc = Allocator::new(&square_layout(), None).unwrap();
        let kernel = AllocationKernel::<f64>::new(&alloc);
        kernel.allocate([0.0; 3], &mut [0.0; 7]);
    }
}
