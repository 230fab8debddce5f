//! Axis units and tick labels for values that span pico- to kilo-scale.
//!
//! A panel of nanometre displacements labelled in metres reads as "0.000000002"; instead
//! each panel picks an SI prefix from its largest value, plots value/prefix, and labels
//! ticks with as many decimals as the tick step needs.

/// An SI prefix: its symbol and factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Prefix {
    pub symbol: &'static str,
    pub factor: f64,
}

const PREFIXES: [Prefix; 7] = [
    Prefix {
        symbol: "k",
        factor: 1e3,
    },
    Prefix {
        symbol: "",
        factor: 1.0,
    },
    Prefix {
        symbol: "m",
        factor: 1e-3,
    },
    Prefix {
        symbol: "µ",
        factor: 1e-6,
    },
    Prefix {
        symbol: "n",
        factor: 1e-9,
    },
    Prefix {
        symbol: "p",
        factor: 1e-12,
    },
    Prefix {
        symbol: "f",
        factor: 1e-15,
    },
];

/// The prefix that puts `max_abs` in [1, 1000); no prefix for 0 or non-finite values.
pub(crate) fn prefix_for(max_abs: f64) -> Prefix {
    if !(max_abs.is_finite() && max_abs > 0.0) {
        return PREFIXES[1];
    }
    PREFIXES
        .iter()
        .copied()
        .find(|p| max_abs >= p.factor)
        .unwrap_or(PREFIXES[PREFIXES.len() - 1])
}

/// Decimals a tick label needs when ticks are about `range / 5` apart.
pub(crate) fn decimals_for(range: f64) -> usize {
    if !(range.is_finite() && range > 0.0) {
        return 0;
    }
    let step = range / 5.0;
    (-step.log10().floor()).clamp(0.0, 6.0) as usize
}

/// A tick label with `decimals` decimals and no "-0".
pub(crate) fn tick(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// A compact number for tables and cell labels: 3 significant digits, scientific outside
/// [1e-3, 1e4).
pub(crate) fn compact(v: f64) -> String {
    significant(v, 3)
}

/// `v` as written when that is short (`0.1`, `1e-5`, `-3.25`), else with `digits`
/// significant digits: a title or a label never shows 17 digits of a computed value.
pub(crate) fn short(v: f64, digits: usize) -> String {
    let s = v.to_string();
    if s.len() <= 7 {
        s
    } else {
        significant(v, digits)
    }
}

/// `v` with `digits` significant digits (1 to 17), fixed in [1e-3, 1e4) and scientific
/// outside; NaN prints as a dash.
pub(crate) fn significant(v: f64, digits: usize) -> String {
    if v.is_nan() {
        return "–".into();
    }
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = digits.clamp(1, 17);
    let a = v.abs();
    if (1e-3..1e4).contains(&a) {
        let d = (digits as i32 - 1 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.d$}")
    } else {
        format!("{v:.*e}", digits - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_put_values_in_one_to_a_thousand() {
        assert_eq!(prefix_for(2.5e-9).symbol, "n");
        assert_eq!(prefix_for(1e-6).symbol, "µ");
        assert_eq!(prefix_for(0.3).symbol, "m");
        assert_eq!(prefix_for(4.0).symbol, "");
        assert_eq!(prefix_for(0.0).symbol, "");
        assert_eq!(prefix_for(1e-20).symbol, "f");
    }

    #[test]
    fn ticks_have_the_decimals_the_step_needs() {
        assert_eq!(decimals_for(10.0), 0);
        assert_eq!(decimals_for(1.0), 1);
        assert_eq!(tick(-0.0001, 2), "0.00");
        assert_eq!(tick(1.25, 1), "1.2");
        assert_eq!(compact(0.012345), "0.0123");
        assert_eq!(compact(1.5e-7), "1.50e-7");
        assert_eq!(significant(0.0021700004, 8), "0.0021700004");
        assert_eq!(significant(123456.0, 2), "1.2e5");
        assert_eq!(significant(-2.7, 1), "-3");
        assert_eq!(short(0.2, 4), "0.2");
        assert_eq!(short(0.31622776601683794, 4), "0.3162");
    }
}
