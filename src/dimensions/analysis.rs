//! Pi groups and scaling laws from the dimension matrix (sections 2.3 and 3.2).
//!
//! With `D` the dimension matrix (one column of base-dimension exponents per variable) and
//! `B` its columns for the chosen basic variables, each other variable `P` gets the Pi
//! group of eq. (8),
//!
//! `π_P = P · Π_b b^(−e_b)`, where `B e = d_P`,
//!
//! so that `D n = 0` for its exponent vector `n`: the Pi groups are a basis of the null
//! space of `D`. Requiring equal Pi groups in model and prototype (eq. 36) and writing
//! `λ_P = P/P'` (eq. 38) gives the scaling law of eqs. (39) and (56),
//!
//! `λ_P = Π_b λ_b^(e_b)`.
//!
//! The number of independent factors is `rank D` and the number of Pi groups is
//! `p − rank D` (the paper's `r = p − q`).

use core::fmt;
use core::ops::{Div, Mul};

use num_rational::Rational64;

use super::DimensionError;
use super::dimension::{BASE_COUNT, Dimension, ONE, ZERO, product_string};
use super::linalg::RatMatrix;
use super::registry::{Registry, Variable};

/// The paper's basic variables `M'`, `x'`, `x'_1`, `t'` (section 2.3), by id.
pub const DEFAULT_BASICS: [&str; 4] = ["mass_sc_kg", "disp_sc_x_m", "disp_tm1_m", "time_s"];

/// A scaling law `λ_P = Π_b λ_b^(e_b)` over the basic factors.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScaleLaw {
    factors: Vec<&'static str>,
    exponents: Vec<Rational64>,
}

impl ScaleLaw {
    /// A law from factor symbols (`λ_M`, …) and one exponent per factor.
    pub fn new(factors: Vec<&'static str>, exponents: Vec<Rational64>) -> Self {
        assert_eq!(factors.len(), exponents.len(), "one exponent per factor");
        ScaleLaw { factors, exponents }
    }

    /// Factor symbols, in the order of the basic variables.
    pub fn factors(&self) -> &[&'static str] {
        &self.factors
    }

    /// Exponent of each factor.
    pub fn exponents(&self) -> &[Rational64] {
        &self.exponents
    }

    /// Exponent of the factor with this symbol, if the law has it.
    pub fn exponent_of(&self, factor: &str) -> Option<Rational64> {
        let i = self.factors.iter().position(|f| *f == factor)?;
        Some(self.exponents[i])
    }

    /// True when every exponent is zero (`λ_P = 1`: the quantity is not scaled).
    pub fn is_unity(&self) -> bool {
        self.exponents.iter().all(|e| *e == ZERO)
    }

    /// `λ_M·λ_x^2·λ_t^-2`, or `1`.
    pub fn formula(&self) -> String {
        product_string(
            self.factors
                .iter()
                .copied()
                .zip(self.exponents.iter().copied()),
        )
    }

    /// The law's value for these factor values (same order as [`ScaleLaw::factors`]).
    ///
    /// Integer exponents use `powi`, so laws such as `λ_M λ_x^2` are as exact as the
    /// products a person would type.
    pub fn eval(&self, values: &[f64]) -> f64 {
        assert_eq!(
            values.len(),
            self.factors.len(),
            "one value per basic factor"
        );
        self.exponents
            .iter()
            .zip(values)
            .fold(1.0, |acc, (e, v)| acc * pow_rational(*v, *e))
    }

    /// Model value of a prototype value: `P = λ_P P'` (eq. 38).
    pub fn scale(&self, prototype: f64, values: &[f64]) -> f64 {
        prototype * self.eval(values)
    }

    /// Prototype value of a model value: `P' = P / λ_P`.
    pub fn unscale(&self, model: f64, values: &[f64]) -> f64 {
        model / self.eval(values)
    }

    /// `self^p`.
    pub fn pow(&self, p: Rational64) -> ScaleLaw {
        ScaleLaw::new(
            self.factors.clone(),
            self.exponents.iter().map(|e| e * p).collect(),
        )
    }

    /// Splits the constraint `law = 1` into the two sides of an equality with positive
    /// exponents: `λ_x1·λ_x^-1 = 1` becomes (`λ_x1`, `λ_x`).
    pub fn as_equality(&self) -> (ScaleLaw, ScaleLaw) {
        let pos = self
            .exponents
            .iter()
            .map(|e| if *e > ZERO { *e } else { ZERO });
        let neg = self
            .exponents
            .iter()
            .map(|e| if *e < ZERO { -*e } else { ZERO });
        (
            ScaleLaw::new(self.factors.clone(), pos.collect()),
            ScaleLaw::new(self.factors.clone(), neg.collect()),
        )
    }
}

fn pow_rational(v: f64, e: Rational64) -> f64 {
    if e.is_integer() {
        // Exponents in the registry are small; i32 always suffices.
        v.powi(*e.numer() as i32)
    } else {
        v.powf(*e.numer() as f64 / *e.denom() as f64)
    }
}

impl Mul for &ScaleLaw {
    type Output = ScaleLaw;
    /// The law of a product of quantities: exponents add.
    fn mul(self, rhs: &ScaleLaw) -> ScaleLaw {
        assert_eq!(
            self.factors, rhs.factors,
            "laws over different basic factors"
        );
        let e = self
            .exponents
            .iter()
            .zip(&rhs.exponents)
            .map(|(a, b)| a + b);
        ScaleLaw::new(self.factors.clone(), e.collect())
    }
}

impl Div for &ScaleLaw {
    type Output = ScaleLaw;
    /// The law of a quotient: exponents subtract.
    fn div(self, rhs: &ScaleLaw) -> ScaleLaw {
        self * &rhs.pow(-ONE)
    }
}

impl fmt::Display for ScaleLaw {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.formula())
    }
}

/// The Pi group of one non-basic variable, eq. (8): `π = Π_b b^(α_b) · P`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PiGroup {
    /// The non-basic variable `P'`.
    pub variable: Variable,
    /// The basic variables, in the analysis order.
    pub basics: Vec<Variable>,
    /// Exponent `α_b` of each basic variable (eq. 10: `α_b = −e_b`).
    pub exponents: Vec<Rational64>,
}

impl PiGroup {
    /// Exponent of the basic variable with this id.
    pub fn exponent_of(&self, basic_id: &str) -> Option<Rational64> {
        let i = self.basics.iter().position(|b| b.id == basic_id)?;
        Some(self.exponents[i])
    }

    /// The full null-space vector over `(basics…, P)`; `D n = 0` by construction.
    pub fn null_vector(&self) -> Vec<Rational64> {
        let mut n = self.exponents.clone();
        n.push(ONE);
        n
    }
}

impl fmt::Display for PiGroup {
    /// Written as eq. (12) prints it: `M'^-1·x'^-1·t'^2·F'_x`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let basics = self
            .basics
            .iter()
            .map(|b| b.symbol)
            .zip(self.exponents.iter().copied());
        let s = product_string(basics.chain([(self.variable.symbol, ONE)]));
        f.write_str(&s)
    }
}

/// The dimensional analysis of a set of variables for one choice of basic variables.
#[derive(Clone, Debug)]
pub struct Analysis {
    variables: Vec<Variable>,
    basics: Vec<Variable>,
    factor_symbols: Vec<&'static str>,
    rank: usize,
    laws: Vec<ScaleLaw>,
    pi_groups: Vec<PiGroup>,
}

impl Analysis {
    /// Analyses `variables` with the basic variables named by `basics` (ids).
    ///
    /// Fails when a basic id is unknown or repeated, when the basics are dimensionally
    /// dependent, or when they do not span every variable's dimension.
    pub fn new(variables: &[Variable], basics: &[&str]) -> Result<Self, DimensionError> {
        let registry = Registry::new(variables.to_vec())?;
        let mut basic_vars = Vec::with_capacity(basics.len());
        for (i, id) in basics.iter().enumerate() {
            if basics[..i].contains(id) {
                return Err(DimensionError::DuplicateBasic { id: id.to_string() });
            }
            basic_vars.push(*registry.require(id)?);
        }
        let others: Vec<Variable> = variables
            .iter()
            .filter(|v| !basics.contains(&v.id))
            .copied()
            .collect();

        // Columns ordered basics first: left-to-right elimination then pivots on the basics
        // whenever they are independent, and the null-space basis is the set of Pi groups.
        let columns: Vec<Vec<Rational64>> = basic_vars
            .iter()
            .chain(&others)
            .map(|v| v.dimension.exponents().to_vec())
            .collect();
        let dmat = RatMatrix::from_columns(BASE_COUNT, &columns);
        let rref = dmat.rref();
        let nb = basic_vars.len();

        // A basic that is not a pivot is a combination of the basics before it.
        if let Some(j) = (0..nb).find(|j| !rref.pivots.contains(j)) {
            let on: Vec<(&'static str, Rational64)> = rref
                .pivots
                .iter()
                .enumerate()
                .filter(|&(_, &p)| p < j)
                .map(|(i, &p)| (basic_vars[p].symbol, rref.matrix[(i, j)]))
                .collect();
            return Err(DimensionError::DependentBasics {
                basic: basic_vars[j].symbol.to_string(),
                id: basic_vars[j].id.to_string(),
                relation: product_string(on),
            });
        }
        let rank = rref.pivots.len();
        if rank > nb {
            // The first pivot beyond the basics is a variable they cannot express.
            let v = others[rref.pivots[nb] - nb];
            return Err(DimensionError::TooFewBasics {
                given: nb,
                rank,
                symbol: v.symbol.to_string(),
                dimension: v.dimension.to_string(),
            });
        }

        let factor_symbols: Vec<&'static str> = basic_vars.iter().map(|b| b.lambda).collect();
        let law_from = |col: usize| {
            // Row i of the reduced matrix belongs to pivot i, i.e. basic i: e_b = R[b, col].
            let e = (0..nb).map(|i| rref.matrix[(i, col)]).collect();
            ScaleLaw::new(factor_symbols.clone(), e)
        };
        let mut laws = Vec::with_capacity(variables.len());
        let mut pi_groups = Vec::with_capacity(others.len());
        for v in variables {
            let col = match basics.iter().position(|b| *b == v.id) {
                Some(i) => i,
                None => nb + others.iter().position(|o| o.id == v.id).expect("partition"),
            };
            let law = law_from(col);
            if col >= nb {
                pi_groups.push(PiGroup {
                    variable: *v,
                    basics: basic_vars.clone(),
                    exponents: law.exponents().iter().map(|e| -e).collect(),
                });
            }
            laws.push(law);
        }
        Ok(Analysis {
            variables: variables.to_vec(),
            basics: basic_vars,
            factor_symbols,
            rank,
            laws,
            pi_groups,
        })
    }

    /// The whole standard registry with the paper's basics `M'`, `x'`, `x'_1`, `t'`.
    pub fn standard() -> Self {
        Analysis::new(Registry::standard().variables(), &DEFAULT_BASICS)
            .expect("the paper's basic variables are independent and span the registry")
    }

    /// The analysed variables, in input order.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// The basic variables, in the order of every law's exponents.
    pub fn basics(&self) -> &[Variable] {
        &self.basics
    }

    /// Symbols of the basic scale factors: `λ_M`, `λ_x`, `λ_x1`, `λ_t` by default.
    pub fn factor_symbols(&self) -> &[&'static str] {
        &self.factor_symbols
    }

    /// Number of independent scale factors: the rank of the dimension matrix.
    pub fn independent_factors(&self) -> usize {
        self.rank
    }

    /// Number of Pi groups, `r = p − rank` (Pi theorem, section 2).
    pub fn pi_count(&self) -> usize {
        self.variables.len() - self.rank
    }

    /// One Pi group per non-basic variable, in input order (eq. 12, eq. 55).
    pub fn pi_groups(&self) -> &[PiGroup] {
        &self.pi_groups
    }

    /// The Pi group of one variable; `None` for a basic or unknown id.
    pub fn pi_group(&self, id: &str) -> Option<&PiGroup> {
        self.pi_groups.iter().find(|p| p.variable.id == id)
    }

    /// The variable with this id.
    pub fn variable(&self, id: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.id == id)
    }

    /// The scaling law of one variable (eq. 39, eq. 56).
    pub fn law(&self, id: &str) -> Option<&ScaleLaw> {
        let i = self.variables.iter().position(|v| v.id == id)?;
        Some(&self.laws[i])
    }

    /// Every variable with its law, in input order.
    pub fn laws(&self) -> impl Iterator<Item = (&Variable, &ScaleLaw)> {
        self.variables.iter().zip(&self.laws)
    }

    /// A law's exponents written over the basic variables, e.g. `x'^-1·x'_1` for the
    /// constraint law `λ_x^-1·λ_x1`: the dimensionless group whose equality between model
    /// and prototype the law expresses.
    pub fn monomial(&self, law: &ScaleLaw) -> String {
        assert_eq!(
            law.factors(),
            &self.factor_symbols[..],
            "law over other basics"
        );
        product_string(
            self.basics
                .iter()
                .map(|b| b.symbol)
                .zip(law.exponents().iter().copied()),
        )
    }

    /// The scaling law of any dimension the basics span: solves `B e = d`.
    ///
    /// `None` when the dimension lies outside their span.
    pub fn law_of(&self, dim: &Dimension) -> Option<ScaleLaw> {
        let mut columns: Vec<Vec<Rational64>> = self
            .basics
            .iter()
            .map(|b| b.dimension.exponents().to_vec())
            .collect();
        columns.push(dim.exponents().to_vec());
        let rref = RatMatrix::from_columns(BASE_COUNT, &columns).rref();
        let nb = self.basics.len();
        if rref.pivots.contains(&nb) {
            return None;
        }
        let e = (0..nb).map(|i| rref.matrix[(i, nb)]).collect();
        Some(ScaleLaw::new(self.factor_symbols.clone(), e))
    }
}
