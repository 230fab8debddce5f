//! The governing equations as data, and their term-by-term homogeneity check.
//!
//! Every equation is a sum of terms, each a product of registry variables raised to
//! rational powers, optionally times `cos` or `sin` of a variable (which must then be
//! dimensionless). Derivatives are variables of their own (`ẍ'` has dimension
//! `L_sc T^-2`).
//!
//! A physically meaningful sum needs every term to share one dimension. When two terms
//! differ only by `a^k b^-k` with `a`, `b` base dimensions of one [`Kind`] (here `L_tm` and
//! `L_sc`), the equation is homogeneous only if the split between `a` and `b` is undone:
//! the model must scale them alike. In scale factors this is `λ(a/b) = 1`, expressed over
//! the basics by the analysis. Section 4.2 reaches `λ_x1 = λ_x` from the control
//! strategy; here it falls out of eq. (7) itself, which adds `ẍ'_1` to `cos φ'_1·ẍ'`.

use core::fmt;

use num_rational::Rational64;
use serde::Serialize;

use super::DimensionError;
use super::analysis::{Analysis, ScaleLaw};
use super::dimension::{BaseDim, Dimension, ONE, ZERO, write_power};

/// A transcendental coefficient of a term; its argument must be dimensionless.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Func {
    /// `cos`.
    Cos,
    /// `sin`.
    Sin,
}

impl Func {
    fn name(self) -> &'static str {
        match self {
            Func::Cos => "cos",
            Func::Sin => "sin",
        }
    }
}

/// One term of a sum: `±[f(arg)]·Π v^p`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Term {
    /// True for a term subtracted in the printed equation.
    pub negative: bool,
    /// Optional `cos`/`sin` of a variable, dimensionless by requirement.
    pub coefficient: Option<(Func, &'static str)>,
    /// Variable ids with their exponents.
    pub factors: Vec<(&'static str, Rational64)>,
}

impl Term {
    /// The term `v`.
    pub fn of(id: &'static str) -> Self {
        Term {
            negative: false,
            coefficient: None,
            factors: vec![(id, ONE)],
        }
    }

    /// The term `cos(arg)`, to be multiplied by [`Term::times`].
    pub fn cos(arg: &'static str) -> Self {
        Term {
            negative: false,
            coefficient: Some((Func::Cos, arg)),
            factors: Vec::new(),
        }
    }

    /// The term `sin(arg)`, to be multiplied by [`Term::times`].
    pub fn sin(arg: &'static str) -> Self {
        Term {
            coefficient: Some((Func::Sin, arg)),
            ..Term::cos(arg)
        }
    }

    /// `self · v`.
    pub fn times(self, id: &'static str) -> Self {
        self.pow(id, ONE)
    }

    /// `self / v`.
    pub fn over(self, id: &'static str) -> Self {
        self.pow(id, -ONE)
    }

    /// `self · v^p`.
    pub fn pow(mut self, id: &'static str, p: Rational64) -> Self {
        self.factors.push((id, p));
        self
    }

    /// True when the term has `id` as a factor.
    pub fn contains(&self, id: &str) -> bool {
        self.factors.iter().any(|(v, _)| *v == id)
    }

    /// The term's dimension: `Π dim(v)^p` (the coefficient is dimensionless).
    pub fn dimension(&self, analysis: &Analysis) -> Result<Dimension, DimensionError> {
        self.factors
            .iter()
            .try_fold(Dimension::ONE, |acc, (id, p)| {
                Ok(acc * dim_of(analysis, id)?.pow(*p))
            })
    }

    /// The term in the paper's notation, without its sign: `cos φ'_1·ẍ'`, `f'_1x/m'_1`.
    pub fn render(&self, analysis: &Analysis) -> Result<String, DimensionError> {
        let mut num = Vec::new();
        if let Some((f, arg)) = self.coefficient {
            num.push(format!("{} {}", f.name(), symbol_of(analysis, arg)?));
        }
        let mut den = Vec::new();
        for (id, p) in &self.factors {
            let mut s = String::new();
            if *p > ZERO {
                write_power(&mut s, symbol_of(analysis, id)?, *p);
                num.push(s);
            } else if *p < ZERO {
                write_power(&mut s, symbol_of(analysis, id)?, -*p);
                den.push(s);
            }
        }
        let mut out = if num.is_empty() {
            "1".to_string()
        } else {
            num.join("·")
        };
        if !den.is_empty() {
            out.push('/');
            out.push_str(&den.join("·"));
        }
        Ok(out)
    }
}

impl core::ops::Neg for Term {
    type Output = Term;
    /// `−self`: flips the printed sign, which homogeneity ignores.
    fn neg(mut self) -> Term {
        self.negative = !self.negative;
        self
    }
}

fn dim_of(analysis: &Analysis, id: &str) -> Result<Dimension, DimensionError> {
    Ok(lookup(analysis, id)?.dimension)
}

fn symbol_of(analysis: &Analysis, id: &str) -> Result<&'static str, DimensionError> {
    Ok(lookup(analysis, id)?.symbol)
}

fn lookup<'a>(
    analysis: &'a Analysis,
    id: &str,
) -> Result<&'a super::registry::Variable, DimensionError> {
    analysis
        .variable(id)
        .ok_or_else(|| DimensionError::UnknownVariable {
            id: id.to_string(),
            known: analysis
                .variables()
                .iter()
                .map(|v| v.id)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// One scalar equation `Σ lhs = Σ rhs`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Equation {
    /// Which row, e.g. `eq. (7), test mass 1`.
    pub label: &'static str,
    /// Left-hand terms.
    pub lhs: Vec<Term>,
    /// Right-hand terms.
    pub rhs: Vec<Term>,
}

impl Equation {
    /// All terms, left side first; the first is the reference for the check.
    pub fn terms(&self) -> impl Iterator<Item = &Term> {
        self.lhs.iter().chain(&self.rhs)
    }

    /// The equation in the paper's notation, e.g. `ẍ' = F'_x/M'`.
    pub fn render(&self, analysis: &Analysis) -> Result<String, DimensionError> {
        let side = |terms: &[Term]| -> Result<String, DimensionError> {
            let mut out = String::new();
            for (i, t) in terms.iter().enumerate() {
                match (i, t.negative) {
                    (0, true) => out.push('−'),
                    (0, false) => {}
                    (_, true) => out.push_str(" − "),
                    (_, false) => out.push_str(" + "),
                }
                out.push_str(&t.render(analysis)?);
            }
            Ok(out)
        };
        Ok(format!("{} = {}", side(&self.lhs)?, side(&self.rhs)?))
    }

    /// The dimension `unknown` must have for this equation to be homogeneous.
    ///
    /// Takes the first term free of `unknown` as reference and the first term holding it
    /// as `R·u^k`, and returns `(dim(reference)/dim(R))^(1/k)`; the registry's own
    /// dimension of `unknown` is ignored. This is how Table 2 follows from eq. (54).
    pub fn solve_dimension(&self, unknown: &str, analysis: &Analysis) -> Option<Dimension> {
        let reference = self.terms().find(|t| !t.contains(unknown))?;
        let term = self.terms().find(|t| t.contains(unknown))?;
        let mut k = ZERO;
        let mut rest = Dimension::ONE;
        for (id, p) in &term.factors {
            if *id == unknown {
                k += *p;
            } else {
                rest = rest * dim_of(analysis, id).ok()?.pow(*p);
            }
        }
        if k == ZERO {
            return None;
        }
        Some((reference.dimension(analysis).ok()? / rest).pow(ONE / k))
    }
}

/// A numbered equation of the paper, possibly vector-valued (one row per component).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EquationSet {
    /// The paper's number, e.g. `eq. (7)`.
    pub label: &'static str,
    /// What it governs.
    pub title: &'static str,
    /// Its scalar rows.
    pub rows: Vec<Equation>,
}

/// The dimension of one term, as found by the check.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct TermDimension {
    /// Row label.
    pub row: &'static str,
    /// The term in the paper's notation.
    pub term: String,
    /// Its dimension.
    pub dimension: Dimension,
}

/// A pair of terms that forces a constraint.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Witness {
    /// Row label.
    pub row: &'static str,
    /// The row's reference term (its first).
    pub reference: String,
    /// The term whose dimension differs from it.
    pub term: String,
}

/// A tie between scale factors that an equation's homogeneity forces.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Constraint {
    /// The equation, e.g. `eq. (7)`.
    pub equation: &'static str,
    /// The two base dimensions the equation identifies: reference side first.
    pub identified: [BaseDim; 2],
    /// The constraint is `law = 1`; e.g. `λ_x1·λ_x^-1`.
    pub law: ScaleLaw,
    /// Every pair of terms that forces it, in order of discovery.
    pub witnesses: Vec<Witness>,
}

impl Constraint {
    /// The constraint as an equality of positive powers, e.g. `λ_x1 = λ_x`.
    pub fn statement(&self) -> String {
        let (l, r) = self.law.as_equality();
        format!("{} = {}", l.formula(), r.formula())
    }

    /// Both sides of [`Constraint::statement`] evaluated at these factor values.
    pub fn sides(&self, values: &[f64]) -> (f64, f64) {
        let (l, r) = self.law.as_equality();
        (l.eval(values), r.eval(values))
    }

    /// True when the two sides agree to the relative tolerance `rel_tol`.
    pub fn holds(&self, values: &[f64], rel_tol: f64) -> bool {
        (self.law.eval(values) - 1.0).abs() <= rel_tol
    }

    /// Where it comes from: `eq. (7) term cos φ'_1·ẍ' vs ẍ'_1`.
    pub fn source(&self) -> String {
        let w = &self.witnesses[0];
        format!("{} term {} vs {}", self.equation, w.term, w.reference)
    }
}

impl fmt::Display for Constraint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}, forced by {}", self.statement(), self.source())
    }
}

/// A dimensional defect that no identification of base dimensions removes.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub enum Issue {
    /// Two terms of one row with irreconcilable dimensions.
    Mismatch {
        /// Row label.
        row: &'static str,
        /// The row's reference term.
        reference: String,
        /// The offending term.
        term: String,
        /// Dimension of the reference.
        reference_dimension: Dimension,
        /// Dimension of the offending term.
        term_dimension: Dimension,
    },
    /// A `cos`/`sin` whose argument carries a dimension.
    NonDimensionlessArgument {
        /// Row label.
        row: &'static str,
        /// The term.
        term: String,
        /// Dimension of the argument.
        dimension: Dimension,
    },
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Issue::Mismatch {
                row,
                reference,
                term,
                reference_dimension,
                term_dimension,
            } => write!(
                f,
                "{row}: term {term} [{term_dimension}] cannot be added to {reference} \
                 [{reference_dimension}]"
            ),
            Issue::NonDimensionlessArgument {
                row,
                term,
                dimension,
            } => write!(
                f,
                "{row}: term {term} takes a function of a [{dimension}] argument"
            ),
        }
    }
}

/// What the check found in one equation set.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HomogeneityReport {
    /// The equation checked.
    pub equation: &'static str,
    /// Every term with its dimension.
    pub terms: Vec<TermDimension>,
    /// Distinct scale-factor ties, one per identified pair of base dimensions.
    pub constraints: Vec<Constraint>,
    /// Defects no tie can remove (a misprint or a modelling error).
    pub issues: Vec<Issue>,
}

impl HomogeneityReport {
    /// True when every row is homogeneous as it stands.
    pub fn is_homogeneous(&self) -> bool {
        self.constraints.is_empty() && self.issues.is_empty()
    }
}

/// If `diff = a^k b^-k` for base dimensions `a ≠ b` of one kind, returns `(a, b, k)`.
fn identification(diff: &Dimension) -> Option<(BaseDim, BaseDim, Rational64)> {
    let nz: Vec<BaseDim> = BaseDim::ALL
        .into_iter()
        .filter(|b| diff.exponent(*b) != ZERO)
        .collect();
    let [a, b] = nz[..] else { return None };
    let (ka, kb) = (diff.exponent(a), diff.exponent(b));
    if ka + kb != ZERO || a.kind() != b.kind() {
        return None;
    }
    Some(if ka > ZERO { (a, b, ka) } else { (b, a, kb) })
}

impl EquationSet {
    /// Checks every row term by term against its first term.
    ///
    /// Terms are grouped by dimension; each group other than the reference's is compared
    /// with it once. A difference `a^k b^-k` between base dimensions of one kind becomes a
    /// [`Constraint`] `λ(a/b) = 1` over the analysis' basics (merged across rows); any
    /// other difference is an [`Issue`]. Errors only on an unknown variable id.
    pub fn check(&self, analysis: &Analysis) -> Result<HomogeneityReport, DimensionError> {
        let mut report = HomogeneityReport {
            equation: self.label,
            terms: Vec::new(),
            constraints: Vec::new(),
            issues: Vec::new(),
        };
        for row in &self.rows {
            // (dimension, rendered first term) per class, in order of appearance.
            let mut classes: Vec<(Dimension, String)> = Vec::new();
            for term in row.terms() {
                let text = term.render(analysis)?;
                if let Some((_, arg)) = term.coefficient {
                    let d = dim_of(analysis, arg)?;
                    if !d.is_dimensionless() {
                        report.issues.push(Issue::NonDimensionlessArgument {
                            row: row.label,
                            term: text.clone(),
                            dimension: d,
                        });
                    }
                }
                let dimension = term.dimension(analysis)?;
                if !classes.iter().any(|(d, _)| *d == dimension) {
                    classes.push((dimension, text.clone()));
                }
                report.terms.push(TermDimension {
                    row: row.label,
                    term: text,
                    dimension,
                });
            }
            let Some(((ref_dim, ref_term), others)) = classes.split_first() else {
                continue;
            };
            for (dim, term) in others {
                let diff = *ref_dim / *dim;
                let witness = Witness {
                    row: row.label,
                    reference: ref_term.clone(),
                    term: term.clone(),
                };
                let Some((a, b, k)) = identification(&diff) else {
                    report.issues.push(Issue::Mismatch {
                        row: row.label,
                        reference: ref_term.clone(),
                        term: term.clone(),
                        reference_dimension: *ref_dim,
                        term_dimension: *dim,
                    });
                    continue;
                };
                let same_pair =
                    |c: &&mut Constraint| c.identified == [a, b] || c.identified == [b, a];
                match report.constraints.iter_mut().find(same_pair) {
                    Some(c) => c.witnesses.push(witness),
                    None => {
                        // λ(a/b) = 1; a^k b^-k is a quotient of variables, so the basics span it.
                        let law = analysis
                            .law_of(&diff)
                            .expect("a quotient of analysed variables lies in the basics' span")
                            .pow(ONE / k);
                        report.constraints.push(Constraint {
                            equation: self.label,
                            identified: [a, b],
                            law,
                            witnesses: vec![witness],
                        });
                    }
                }
            }
        }
        Ok(report)
    }
}

/// Eq. (5): planar dynamics of the satellite, eq. (14) on the ground.
///
/// `ẍ' = F'_x/M'`, `ÿ' = F'_y/M'`, `φ̈' = T'_z/I'_z`.
pub fn eq5() -> EquationSet {
    EquationSet {
        label: "eq. (5)",
        title: "planar dynamics of the satellite (eq. (14) for the testbed)",
        rows: vec![
            Equation {
                label: "eq. (5), x",
                lhs: vec![Term::of("acc_sc_x_m_per_s2")],
                rhs: vec![Term::of("force_sc_x_n").over("mass_sc_kg")],
            },
            Equation {
                label: "eq. (5), y",
                lhs: vec![Term::of("acc_sc_y_m_per_s2")],
                rhs: vec![Term::of("force_sc_y_n").over("mass_sc_kg")],
            },
            Equation {
                label: "eq. (5), φ",
                lhs: vec![Term::of("angacc_sc_rad_per_s2")],
                rhs: vec![Term::of("torque_sc_z_nm").over("inertia_sc_z_kg_m2")],
            },
        ],
    }
}

/// One row of eq. (7)/(16), expanded into its terms:
/// `ẍ'_i + K'_i x'_i = f'_ix/m'_i − cos φ'_i ẍ' + cos φ'_i y'_pi φ̈' − sin φ'_i ÿ' − sin φ'_i x'_pi φ̈'`.
fn eq7_row(label: &'static str, ids: [&'static str; 8]) -> Equation {
    let [acc, k, disp, force, mass, phi, xp, yp] = ids;
    Equation {
        label,
        lhs: vec![Term::of(acc), Term::of(k).times(disp)],
        rhs: vec![
            Term::of(force).over(mass),
            -Term::cos(phi).times("acc_sc_x_m_per_s2"),
            Term::cos(phi).times(yp).times("angacc_sc_rad_per_s2"),
            -Term::sin(phi).times("acc_sc_y_m_per_s2"),
            -Term::sin(phi).times(xp).times("angacc_sc_rad_per_s2"),
        ],
    }
}

/// Eq. (7): sensitive-axis dynamics of the test masses, eq. (16) for the pendulums.
///
/// Row 1 uses `f'_1x/m'_1`; the paper prints `f'_2x/m'_1` (a misprint: row 2 and eq. (16)
/// use the mass's own force).
pub fn eq7() -> EquationSet {
    EquationSet {
        label: "eq. (7)",
        title: "test-mass sensitive axes (eq. (16) for the inverted pendulums)",
        rows: vec![
            eq7_row(
                "eq. (7), test mass 1",
                [
                    "acc_tm1_m_per_s2",
                    "stiffness_tm1_per_s2",
                    "disp_tm1_m",
                    "force_tm1_n",
                    "mass_tm1_kg",
                    "angle_tm1_axis_rad",
                    "pos_tm1_x_m",
                    "pos_tm1_y_m",
                ],
            ),
            eq7_row(
                "eq. (7), test mass 2",
                [
                    "acc_tm2_m_per_s2",
                    "stiffness_tm2_per_s2",
                    "disp_tm2_m",
                    "force_tm2_n",
                    "mass_tm2_kg",
                    "angle_tm2_axis_rad",
                    "pos_tm2_x_m",
                    "pos_tm2_y_m",
                ],
            ),
        ],
    }
}

/// Eq. (54): the PID laws, `F_x = K_px e_x + K_ix ∫e_x dτ + K_dx ė_x` and likewise for
/// `F_y` and `T_z`.
pub fn eq54() -> EquationSet {
    let pid = |label, out, [p, e, i, ie, d, de]: [&'static str; 6]| Equation {
        label,
        lhs: vec![Term::of(out)],
        rhs: vec![
            Term::of(p).times(e),
            Term::of(i).times(ie),
            Term::of(d).times(de),
        ],
    };
    EquationSet {
        label: "eq. (54)",
        title: "PID control laws",
        rows: vec![
            pid(
                "eq. (54), x",
                "force_sc_x_n",
                [
                    "gain_p_x_n_per_m",
                    "err_x_m",
                    "gain_i_x_n_per_m_s",
                    "err_x_int_m_s",
                    "gain_d_x_n_s_per_m",
                    "err_x_rate_m_per_s",
                ],
            ),
            pid(
                "eq. (54), y",
                "force_sc_y_n",
                [
                    "gain_p_y_n_per_m",
                    "err_y_m",
                    "gain_i_y_n_per_m_s",
                    "err_y_int_m_s",
                    "gain_d_y_n_s_per_m",
                    "err_y_rate_m_per_s",
                ],
            ),
            pid(
                "eq. (54), φ",
                "torque_sc_z_nm",
                [
                    "gain_p_phi_nm_per_rad",
                    "err_phi_rad",
                    "gain_i_phi_nm_per_rad_s",
                    "err_phi_int_rad_s",
                    "gain_d_phi_nm_s_per_rad",
                    "err_phi_rate_rad_per_s",
                ],
            ),
        ],
    }
}

/// The governing equations dfsim checks: eqs. (5), (7)/(16) and (54).
pub fn paper_equations() -> Vec<EquationSet> {
    vec![eq5(), eq7(), eq54()]
}
