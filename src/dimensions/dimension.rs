//! Base dimensions and dimension vectors with exact rational exponents.

use core::fmt;
use core::ops::{Div, Mul};

use num_rational::Rational64;
use serde::Serialize;

/// Rational zero (`num-traits` is not a direct dependency, so its traits are not used).
pub(crate) const ZERO: Rational64 = Rational64::new_raw(0, 1);
/// Rational one.
pub(crate) const ONE: Rational64 = Rational64::new_raw(1, 1);

/// A base dimension of the analysis.
///
/// Section 2.3 splits length in two because the spacecraft frame and the test-mass frame
/// are scaled independently, giving the four base dimensions of Table 1. Adding a base
/// dimension (say electric current, for electrostatic actuation) means one variant here,
/// one entry in [`BaseDim::ALL`] and one symbol; everything downstream is sized from
/// [`BASE_COUNT`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum BaseDim {
    /// Mass, `M`.
    M,
    /// Length in the spacecraft (inertial) frame, `L_sc`.
    Lsc,
    /// Length along the test-mass sensitive axis, `L_tm`.
    Ltm,
    /// Time, `T`.
    T,
}

/// Number of base dimensions, the length of every [`Dimension`] vector.
pub const BASE_COUNT: usize = 4;

/// The physical kind a base dimension measures.
///
/// Two base dimensions of one kind are a deliberate split (section 2.3 splits length into
/// `L_sc` and `L_tm`); an equation that adds them undoes the split, which is the only
/// inhomogeneity [`crate::dimensions::EquationSet::check`] reports as a constraint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum Kind {
    /// Mass.
    Mass,
    /// Length.
    Length,
    /// Time.
    Time,
}

impl BaseDim {
    /// The physical kind of this base dimension.
    pub fn kind(self) -> Kind {
        match self {
            BaseDim::M => Kind::Mass,
            BaseDim::Lsc | BaseDim::Ltm => Kind::Length,
            BaseDim::T => Kind::Time,
        }
    }

    /// Every base dimension, in the order of the exponent vector.
    pub const ALL: [BaseDim; BASE_COUNT] = [BaseDim::M, BaseDim::Lsc, BaseDim::Ltm, BaseDim::T];

    /// Index of this base dimension in an exponent vector.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Symbol as printed in the paper (`M`, `L_sc`, `L_tm`, `T`).
    pub fn symbol(self) -> &'static str {
        match self {
            BaseDim::M => "M",
            BaseDim::Lsc => "L_sc",
            BaseDim::Ltm => "L_tm",
            BaseDim::T => "T",
        }
    }
}

impl fmt::Display for BaseDim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.symbol())
    }
}

/// Exponents of a quantity over the base dimensions: `M^a L_sc^b L_tm^c T^d`.
///
/// Exponents are rational because noise amplitude spectral densities carry `Hz^-1/2`,
/// i.e. `T^(1/2)`. Dimensions form a group under multiplication, so [`Mul`], [`Div`] and
/// [`Dimension::pow`] add, subtract and scale exponent vectors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Dimension([Rational64; BASE_COUNT]);

impl Dimension {
    /// The dimensionless quantity (all exponents zero), e.g. an angle in radians.
    pub const ONE: Dimension = Dimension([Rational64::new_raw(0, 1); BASE_COUNT]);

    /// Integer exponents of `M`, `L_sc`, `L_tm`, `T`.
    pub fn new(m: i64, lsc: i64, ltm: i64, t: i64) -> Self {
        Dimension([m, lsc, ltm, t].map(Rational64::from_integer))
    }

    /// Rational exponents in the order of [`BaseDim::ALL`].
    pub fn from_exponents(exponents: [Rational64; BASE_COUNT]) -> Self {
        Dimension(exponents)
    }

    /// The dimension of a single base dimension to the first power.
    pub fn base(b: BaseDim) -> Self {
        let mut e = [ZERO; BASE_COUNT];
        e[b.index()] = ONE;
        Dimension(e)
    }

    /// `T^(1/2)`: multiply a quantity's dimension by this to get the dimension of its
    /// amplitude spectral density per unit √Hz.
    pub fn per_root_hz() -> Self {
        let mut e = [ZERO; BASE_COUNT];
        e[BaseDim::T.index()] = Rational64::new(1, 2);
        Dimension(e)
    }

    /// Exponent vector in the order of [`BaseDim::ALL`].
    pub fn exponents(&self) -> &[Rational64; BASE_COUNT] {
        &self.0
    }

    /// Exponent of one base dimension.
    pub fn exponent(&self, b: BaseDim) -> Rational64 {
        self.0[b.index()]
    }

    /// True when every exponent is zero.
    pub fn is_dimensionless(&self) -> bool {
        self.0.iter().all(|e| *e == ZERO)
    }

    /// `self^p`: every exponent times `p`.
    pub fn pow(&self, p: Rational64) -> Self {
        Dimension(self.0.map(|e| e * p))
    }

    /// The inverse dimension (`self^-1`).
    pub fn recip(&self) -> Self {
        Dimension(self.0.map(|e| -e))
    }
}

impl Default for Dimension {
    fn default() -> Self {
        Dimension::ONE
    }
}

// Multiplying quantities adds their exponents, so `+` inside `Mul` is the point.
#[allow(clippy::suspicious_arithmetic_impl)]
impl Mul for Dimension {
    type Output = Dimension;
    fn mul(self, rhs: Dimension) -> Dimension {
        let mut e = self.0;
        for (a, b) in e.iter_mut().zip(rhs.0) {
            *a += b;
        }
        Dimension(e)
    }
}

#[allow(clippy::suspicious_arithmetic_impl)]
impl Div for Dimension {
    type Output = Dimension;
    fn div(self, rhs: Dimension) -> Dimension {
        self * rhs.recip()
    }
}

/// Writes `base`, `base^n` or `base^(p/q)` for one factor of a product.
pub(crate) fn write_power(out: &mut String, base: &str, e: Rational64) {
    out.push_str(base);
    if e == ONE {
        return;
    }
    out.push('^');
    if e.is_integer() {
        out.push_str(&e.numer().to_string());
    } else {
        out.push('(');
        if *e.numer() < 0 {
            out.push('-');
        }
        out.push_str(&format!("{}/{}", e.numer().abs(), e.denom()));
        out.push(')');
    }
}

/// Writes a product of powers joined by `·`, skipping zero exponents, or `1` if empty.
pub(crate) fn product_string<'a>(
    factors: impl IntoIterator<Item = (&'a str, Rational64)>,
) -> String {
    let mut out = String::new();
    for (base, e) in factors {
        if e == ZERO {
            continue;
        }
        if !out.is_empty() {
            out.push('·');
        }
        write_power(&mut out, base, e);
    }
    if out.is_empty() {
        out.push('1');
    }
    out
}

impl fmt::Display for Dimension {
    /// `M·L_sc^2·T^-2`; the dimensionless quantity prints as `1`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = product_string(BaseDim::ALL.iter().map(|b| (b.symbol(), self.exponent(*b))));
        f.write_str(&s)
    }
}

impl Serialize for Dimension {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_matches_paper_notation() {
        assert_eq!(Dimension::new(1, 2, 0, -2).to_string(), "M·L_sc^2·T^-2");
        assert_eq!(Dimension::ONE.to_string(), "1");
        let asd = Dimension::new(1, 1, 0, -2) * Dimension::per_root_hz();
        assert_eq!(asd.to_string(), "M·L_sc·T^(-3/2)");
        assert_eq!(Dimension::per_root_hz().to_string(), "T^(1/2)");
    }

    #[test]
    fn group_operations() {
        let force = Dimension::new(1, 1, 0, -2);
        let mass = Dimension::base(BaseDim::M);
        assert_eq!(force / mass, Dimension::new(0, 1, 0, -2));
        assert_eq!(force * force.recip(), Dimension::ONE);
        assert_eq!(force.pow(Rational64::from_integer(2)), force * force);
        assert!(Dimension::default().is_dimensionless());
    }
}
