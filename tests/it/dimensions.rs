//! The dimensional analysis against the paper: Pi groups (eq. 12, 55), laws (eq. 39, 56),
//! Tables 2–5, the homogeneity of eqs. (5), (7), (54), and malformed inputs.

use dfsim::dimensions::{
    Analysis, BaseDim, DEFAULT_BASICS, Dimension, DimensionError, Equation, EquationSet, Issue,
    OutputFormat, PAPER_GROUP1, PAPER_GROUP2, RatMatrix, Registry, ScalingTable, Source, Term,
    Variable, basic_values, eq5, eq7, eq54,
};
use dfsim::scaling::{FactorError, Factors};
use num_rational::Rational64;
use proptest::prelude::*;

fn table1() -> Analysis {
    let vars = Registry::standard().from_source(Source::Table1);
    Analysis::new(&vars, &DEFAULT_BASICS).unwrap()
}

fn exps(e: [i64; 4]) -> Vec<Rational64> {
    e.map(Rational64::from_integer).to_vec()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
}

/// Eq. (12): exponents of (M', x', x'_1, t') in each Pi group, with eq. (8) extended by
/// the x'_1 factor it omits.
const EQ12: [(&str, [i64; 4]); 23] = [
    ("pos_tm1_x_m", [0, -1, 0, 0]),         // π1 = x'^-1 x'_p1
    ("pos_tm2_x_m", [0, -1, 0, 0]),         // π2
    ("pos_tm1_y_m", [0, -1, 0, 0]),         // π3
    ("pos_tm2_y_m", [0, -1, 0, 0]),         // π4
    ("disp_sc_y_m", [0, -1, 0, 0]),         // π5 = x'^-1 y'
    ("disp_tm2_m", [0, 0, -1, 0]),          // π6 = x'_1^-1 x'_2
    ("mass_tm1_kg", [-1, 0, 0, 0]),         // π7
    ("mass_tm2_kg", [-1, 0, 0, 0]),         // π8
    ("force_sc_x_n", [-1, -1, 0, 2]),       // π9 = M'^-1 x'^-1 t'^2 F'_x
    ("force_sc_y_n", [-1, -1, 0, 2]),       // π10
    ("force_tm1_n", [-1, 0, -1, 2]),        // π11 = M'^-1 x'_1^-1 t'^2 f'_1x
    ("force_tm2_n", [-1, 0, -1, 2]),        // π12
    ("acc_sc_x_m_per_s2", [0, -1, 0, 2]),   // π13
    ("acc_sc_y_m_per_s2", [0, -1, 0, 2]),   // π14
    ("acc_tm1_m_per_s2", [0, 0, -1, 2]),    // π15
    ("acc_tm2_m_per_s2", [0, 0, -1, 2]),    // π16
    ("stiffness_tm1_per_s2", [0, 0, 0, 2]), // π17
    ("stiffness_tm2_per_s2", [0, 0, 0, 2]), // π18
    ("torque_sc_z_nm", [-1, -2, 0, 2]),     // π19
    ("inertia_sc_z_kg_m2", [-1, -2, 0, 0]), // π20
    ("angle_sc_rad", [0, 0, 0, 0]),         // π21 = φ'
    ("rate_sc_rad_per_s", [0, 0, 0, 1]),    // π22 = t' φ̇'
    ("angacc_sc_rad_per_s2", [0, 0, 0, 2]), // π23 = t'^2 φ̈'
];

#[test]
fn table1_has_four_independent_factors_and_23_pi_groups() {
    let a = table1();
    assert_eq!(a.variables().len(), 27);
    assert_eq!(a.independent_factors(), 4);
    assert_eq!(a.pi_count(), 23);
    assert_eq!(a.pi_groups().len(), 23);
    // The whole registry adds no independent dimension.
    assert_eq!(Analysis::standard().independent_factors(), 4);
}

#[test]
fn pi_groups_of_eq12_come_from_the_null_space() {
    let a = table1();
    for (id, e) in EQ12 {
        let pi = a
            .pi_group(id)
            .unwrap_or_else(|| panic!("no Pi group for {id}"));
        assert_eq!(pi.exponents, exps(e), "Pi group of {id}: {pi}");
    }
    // Each group's exponent vector is in the null space of the dimension matrix.
    for pi in a.pi_groups() {
        let cols: Vec<Vec<Rational64>> = pi
            .basics
            .iter()
            .chain([&pi.variable])
            .map(|v| v.dimension.exponents().to_vec())
            .collect();
        let d = RatMatrix::from_columns(4, &cols);
        assert!(d.mul_vec(&pi.null_vector()).iter().all(|x| *x.numer() == 0));
    }
    assert_eq!(
        a.pi_group("force_sc_x_n").unwrap().to_string(),
        "M'^-1·x'^-1·t'^2·F'_x"
    );
    assert_eq!(
        a.pi_group("disp_tm2_m").unwrap().to_string(),
        "x'_1^-1·x'_2"
    );
    assert_eq!(a.pi_group("angle_sc_rad").unwrap().to_string(), "φ'");
    assert!(
        a.pi_group("mass_sc_kg").is_none(),
        "basics have no Pi group"
    );
}

#[test]
fn laws_of_eq39() {
    let a = table1();
    let expect = [
        ("pos_tm1_x_m", "λ_x"),
        ("disp_sc_y_m", "λ_x"),
        ("disp_tm2_m", "λ_x1"),
        ("mass_tm1_kg", "λ_M"),
        ("force_sc_x_n", "λ_M·λ_x·λ_t^-2"),
        ("force_tm2_n", "λ_M·λ_x1·λ_t^-2"),
        ("acc_sc_y_m_per_s2", "λ_x·λ_t^-2"),
        ("acc_tm1_m_per_s2", "λ_x1·λ_t^-2"),
        ("stiffness_tm1_per_s2", "λ_t^-2"),
        ("inertia_sc_z_kg_m2", "λ_M·λ_x^2"),
        ("torque_sc_z_nm", "λ_M·λ_x^2·λ_t^-2"),
        ("angle_sc_rad", "1"),
        ("rate_sc_rad_per_s", "λ_t^-1"),
        ("angacc_sc_rad_per_s2", "λ_t^-2"),
        ("mass_sc_kg", "λ_M"),
        ("time_s", "λ_t"),
    ];
    for (id, formula) in expect {
        assert_eq!(a.law(id).unwrap().formula(), formula, "law of {id}");
    }
    // Eqs. (36)–(38): the law's exponents are minus the Pi group's.
    for (id, e) in EQ12 {
        let law: Vec<Rational64> = exps(e).iter().map(|x| -x).collect();
        assert_eq!(a.law(id).unwrap().exponents(), &law[..], "law of {id}");
    }
}

#[test]
fn control_laws_of_eq55_and_eq56() {
    let a = Analysis::standard();
    // Eq. (56), with the φ gains labelled p, i, d as their t-powers show.
    let expect = [
        ("gain_p_x_n_per_m", [1, 0, 0, -2]),
        ("gain_i_x_n_per_m_s", [1, 0, 0, -3]),
        ("gain_d_x_n_s_per_m", [1, 0, 0, -1]),
        ("gain_p_y_n_per_m", [1, 0, 0, -2]),
        ("gain_i_y_n_per_m_s", [1, 0, 0, -3]),
        ("gain_d_y_n_s_per_m", [1, 0, 0, -1]),
        ("gain_p_phi_nm_per_rad", [1, 2, 0, -2]),
        ("gain_i_phi_nm_per_rad_s", [1, 2, 0, -3]),
        ("gain_d_phi_nm_s_per_rad", [1, 2, 0, -1]),
    ];
    for (id, e) in expect {
        assert_eq!(a.law(id).unwrap().exponents(), &exps(e)[..], "law of {id}");
    }
    assert_eq!(
        a.law("gain_i_phi_nm_per_rad_s").unwrap().formula(),
        "λ_M·λ_x^2·λ_t^-3"
    );
    // Eq. (55) with x' (a basic) where x_p1 is printed.
    assert_eq!(
        a.pi_group("gain_p_phi_nm_per_rad").unwrap().to_string(),
        "M'^-1·x'^-2·t'^2·K'_pφ"
    );
}

#[test]
fn table2_follows_from_eq54() {
    let a = Analysis::standard();
    let reg = Registry::standard();
    for row in &eq54().rows {
        for term in &row.rhs {
            let gain = term.factors[0].0;
            let derived = row.solve_dimension(gain, &a).unwrap();
            assert_eq!(
                derived,
                reg.get(gain).unwrap().dimension,
                "{gain} in {}",
                row.label
            );
        }
    }
    assert_eq!(
        eq54().rows[2]
            .solve_dimension("gain_i_phi_nm_per_rad_s", &a)
            .unwrap()
            .to_string(),
        "M·L_sc^2·T^-3"
    );
}

#[test]
fn table3_basic_parameters() {
    let t = ScalingTable::new(&PAPER_GROUP1);
    let v = |id| t.row(id).unwrap().value;
    assert!(close(v("inertia_sc_z_kg_m2"), 0.0125));
    assert!(close(640.0 * v("inertia_sc_z_kg_m2"), 8.0)); // I'_z = 640 kg·m² → I_z = 8
    assert!(close(500.0 * v("mass_sc_kg"), 100.0)); // M
    assert!(close(3.2 * v("size_sc_m"), 0.8)); // d_simulator
    assert!(close(v("pos_tm1_x_m"), 0.25)); // λ_xp1 = λ_x
    assert!(close(1000.0 * v("disp_tm1_m"), 250.0)); // x_i in μm
    assert!(close(1.45 * v("mass_tm1_kg"), 0.29)); // m̃_i
}

#[test]
fn table4_two_groups() {
    for (factors, lambda_k, lambda_fx) in [(PAPER_GROUP1, 1.0, 0.05), (PAPER_GROUP2, 100.0, 5.0)] {
        let t = ScalingTable::new(&factors);
        let v = |id| t.row(id).unwrap().value;
        assert!(close(v("stiffness_tm1_per_s2"), lambda_k));
        assert!(close(v("stiffness_tm2_per_s2"), lambda_k));
        assert!(close(v("force_sc_x_n"), lambda_fx));
        assert!(close(v("disturbance_force_x_n"), lambda_fx));
    }
    // K' = −0.00015 s^-2 and F'_x = 100 μN give K = −0.015 s^-2 and F_x = 500 μN in Group 2.
    let g2 = ScalingTable::new(&PAPER_GROUP2);
    assert!(close(
        -0.00015 * g2.row("stiffness_tm1_per_s2").unwrap().value,
        -0.015
    ));
    assert!(close(100.0 * g2.row("force_sc_x_n").unwrap().value, 500.0));
}

#[test]
fn table5_control_laws() {
    let ids = [
        "gain_p_x_n_per_m",
        "gain_p_y_n_per_m",
        "gain_p_phi_nm_per_rad",
        "gain_i_x_n_per_m_s",
        "gain_i_y_n_per_m_s",
        "gain_i_phi_nm_per_rad_s",
        "gain_d_x_n_s_per_m",
        "gain_d_y_n_s_per_m",
        "gain_d_phi_nm_s_per_rad",
    ];
    let group1 = [0.2, 0.2, 0.0125, 0.2, 0.2, 0.0125, 0.2, 0.2, 0.0125];
    let group2 = [20.0, 20.0, 1.25, 200.0, 200.0, 12.5, 2.0, 2.0, 0.125];
    for (factors, expect) in [(PAPER_GROUP1, group1), (PAPER_GROUP2, group2)] {
        let t = ScalingTable::new(&factors);
        for (id, e) in ids.iter().zip(expect) {
            let got = t.row(id).unwrap().value;
            assert!(
                close(got, e),
                "{id}: {got} vs {e} at λ_t = {}",
                factors.lambda_t
            );
        }
    }
}

#[test]
fn table7_gains_follow_the_laws_with_kp_phi_corrected() {
    // (prototype, Group 1, Group 2). The paper prints K'_pφ = 20, but both groups
    // (1.5 and 150) give 1.5/0.0125 = 150/1.25 = 120.
    let rows = [
        ("gain_p_x_n_per_m", 170.0, 34.0, 3400.0),
        ("gain_i_x_n_per_m_s", 10.8, 2.16, 2160.0),
        ("gain_d_x_n_s_per_m", 660.0, 132.0, 1320.0),
        ("gain_p_phi_nm_per_rad", 120.0, 1.5, 150.0),
        ("gain_i_phi_nm_per_rad_s", 5.6, 0.07, 70.0),
        ("gain_d_phi_nm_s_per_rad", 600.0, 7.5, 75.0),
        ("disturbance_torque_z_nm", 100.0, 1.25, 125.0),
        ("disturbance_duration_s", 10.0, 10.0, 1.0),
    ];
    let a = Analysis::standard();
    let (g1, g2) = (basic_values(&PAPER_GROUP1), basic_values(&PAPER_GROUP2));
    for (id, p, m1, m2) in rows {
        let law = a.law(id).unwrap();
        assert!((law.scale(p, &g1) - m1).abs() < 1e-9 * m1, "{id} group 1");
        assert!((law.scale(p, &g2) - m2).abs() < 1e-9 * m2, "{id} group 2");
    }
}

#[test]
fn eq5_and_eq54_are_homogeneous() {
    let a = Analysis::standard();
    for eq in [eq5(), eq54()] {
        let r = eq.check(&a).unwrap();
        assert!(
            r.is_homogeneous(),
            "{}: {:?} {:?}",
            eq.label,
            r.constraints,
            r.issues
        );
        assert!(!r.terms.is_empty());
    }
}

#[test]
fn eq7_forces_exactly_lambda_x1_equals_lambda_x() {
    let a = Analysis::standard();
    let r = eq7().check(&a).unwrap();
    assert!(r.issues.is_empty(), "{:?}", r.issues);
    assert_eq!(r.constraints.len(), 1, "{:?}", r.constraints);
    let c = &r.constraints[0];
    assert_eq!(c.identified, [BaseDim::Ltm, BaseDim::Lsc]);
    assert_eq!(c.statement(), "λ_x1 = λ_x");
    assert_eq!(c.law.exponents(), &exps([0, -1, 1, 0])[..]);
    assert_eq!(
        c.to_string(),
        "λ_x1 = λ_x, forced by eq. (7) term cos φ'_1·ẍ' vs ẍ'_1"
    );
    // Both test-mass rows force it.
    assert_eq!(c.witnesses.len(), 2);
    assert_eq!(c.witnesses[1].reference, "ẍ'_2");
    assert!(c.holds(&basic_values(&PAPER_GROUP1), 1e-12));
    assert!(!c.holds(
        &basic_values(&Factors::new(0.2, 0.25, 0.5, 1.0).unwrap()),
        1e-12
    ));
}

#[test]
fn scaling_table_reports_the_eq7_constraint() {
    let ok = ScalingTable::new(&PAPER_GROUP2);
    assert_eq!(ok.constraints.len(), 1);
    assert_eq!(ok.constraints[0].statement, "λ_x1 = λ_x");
    assert!(ok.constraints[0].holds);
    let bad = ScalingTable::new(&Factors::new(0.2, 0.25, 0.5, 1.0).unwrap());
    assert!(!bad.constraints[0].holds);
    assert!(bad.to_text().contains("VIOLATED"));
}

/// The printed eq. (6) has `r̈_pi φ̈'` where `r_pi φ̈'` is meant; the check flags it.
#[test]
fn printed_eq6_misprint_is_inhomogeneous() {
    let mut vars = Registry::standard().variables().to_vec();
    vars.push(Variable {
        id: "acc_pos_tm1_x_m_per_s2",
        symbol: "r̈_p1",
        lambda: "λ_r̈p1",
        dimension: Dimension::new(0, 1, 0, -2),
        unit: "m/s^2",
        source: Source::Geometry,
        description: "second derivative of a constant position, as eq. (6) prints it",
    });
    let a = Analysis::new(&vars, &DEFAULT_BASICS).unwrap();
    let eq6 = EquationSet {
        label: "eq. (6)",
        title: "translational test-mass dynamics as printed",
        rows: vec![Equation {
            label: "eq. (6), x",
            lhs: vec![Term::of("acc_tm1_m_per_s2")],
            rhs: vec![
                -Term::cos("angle_tm1_axis_rad").times("acc_sc_x_m_per_s2"),
                Term::cos("angle_tm1_axis_rad")
                    .times("acc_pos_tm1_x_m_per_s2")
                    .times("angacc_sc_rad_per_s2"),
            ],
        }],
    };
    let r = eq6.check(&a).unwrap();
    assert_eq!(r.constraints.len(), 1);
    assert_eq!(r.issues.len(), 1);
    match &r.issues[0] {
        Issue::Mismatch {
            term,
            term_dimension,
            ..
        } => {
            assert_eq!(term, "cos φ'_1·r̈_p1·φ̈'");
            assert_eq!(term_dimension.to_string(), "L_sc·T^-4");
        }
        other => panic!("unexpected issue {other:?}"),
    }
}

#[test]
fn a_dimensional_argument_of_cos_is_an_issue() {
    let a = Analysis::standard();
    let eq = EquationSet {
        label: "test",
        title: "cos of a length",
        rows: vec![Equation {
            label: "test",
            lhs: vec![Term::of("acc_sc_x_m_per_s2")],
            rhs: vec![Term::cos("disp_sc_x_m").times("acc_sc_x_m_per_s2")],
        }],
    };
    let r = eq.check(&a).unwrap();
    assert!(r.constraints.is_empty());
    assert!(matches!(
        r.issues[..],
        [Issue::NonDimensionlessArgument { .. }]
    ));
}

#[test]
fn unknown_variable_in_an_equation_is_an_error() {
    let eq = EquationSet {
        label: "test",
        title: "typo",
        rows: vec![Equation {
            label: "test",
            lhs: vec![Term::of("acc_sc_q")],
            rhs: vec![],
        }],
    };
    let err = eq.check(&Analysis::standard()).unwrap_err();
    assert!(matches!(err, DimensionError::UnknownVariable { ref id, .. } if id == "acc_sc_q"));
}

#[test]
fn dependent_basics_are_an_error() {
    let vars = Registry::standard().variables().to_vec();
    let err = Analysis::new(
        &vars,
        &["mass_sc_kg", "disp_sc_x_m", "pos_tm1_x_m", "time_s"],
    )
    .unwrap_err();
    match &err {
        DimensionError::DependentBasics { id, relation, .. } => {
            assert_eq!(id, "pos_tm1_x_m");
            assert_eq!(relation, "x'");
        }
        other => panic!("unexpected {other:?}"),
    }
    assert!(err.to_string().contains("x'_p1"), "{err}");
    let err = Analysis::new(
        &vars,
        &["mass_sc_kg", "disp_sc_x_m", "time_s", "force_sc_x_n"],
    )
    .unwrap_err();
    assert!(
        matches!(err, DimensionError::DependentBasics { ref relation, .. } if relation == "M'·x'·t'^-2"),
        "{err}"
    );
}

#[test]
fn too_few_basics_are_an_error() {
    let vars = Registry::standard().variables().to_vec();
    let err = Analysis::new(&vars, &["mass_sc_kg", "disp_sc_x_m", "time_s"]).unwrap_err();
    assert!(
        matches!(err, DimensionError::TooFewBasics { given: 3, rank: 4, ref symbol, .. } if symbol == "x'_1"),
        "{err}"
    );
}

#[test]
fn unknown_and_repeated_basics_are_errors() {
    let vars = Registry::standard().variables().to_vec();
    assert!(matches!(
        Analysis::new(&vars, &["mass_sc_kg", "disp_sc_x_m", "disp_tm1_m", "time"]),
        Err(DimensionError::UnknownVariable { ref id, .. }) if id == "time"
    ));
    assert!(matches!(
        Analysis::new(&vars, &["mass_sc_kg", "mass_sc_kg", "disp_tm1_m", "time_s"]),
        Err(DimensionError::DuplicateBasic { ref id }) if id == "mass_sc_kg"
    ));
}

#[test]
fn factors_must_be_finite_and_positive() {
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            Factors::new(0.2, bad, 0.25, 1.0),
            Err(FactorError {
                name: "lambda_x",
                ..
            })
        ));
    }
}

/// Section 3.2: the laws do not depend on which basics derive them.
#[test]
fn laws_are_independent_of_the_choice_of_basics() {
    let vars = Registry::standard().variables().to_vec();
    let std = Analysis::standard();
    let alt_ids = [
        "mass_tm1_kg",
        "inertia_sc_z_kg_m2",
        "acc_tm2_m_per_s2",
        "rate_sc_rad_per_s",
    ];
    let alt = Analysis::new(&vars, &alt_ids).unwrap();
    let g = basic_values(&Factors::new(0.3, 0.7, 1.9, 0.45).unwrap());
    let alt_values: Vec<f64> = alt_ids
        .iter()
        .map(|id| std.law(id).unwrap().eval(&g))
        .collect();
    for (v, law) in std.laws() {
        let a = alt.law(v.id).unwrap().eval(&alt_values);
        let b = law.eval(&g);
        assert!((a - b).abs() < 1e-12 * b, "{}: {a} vs {b}", v.id);
    }
    // Fractional exponents appear with these basics: λ_x = λ_m1^(-1/2) λ_Iz^(1/2).
    assert_eq!(
        alt.law("disp_sc_x_m").unwrap().formula(),
        "λ_m1^(-1/2)·λ_Iz^(1/2)"
    );
}

#[test]
fn renderers() {
    let t = ScalingTable::new(&PAPER_GROUP1);
    let text = t.render(OutputFormat::Text);
    assert!(text.contains("λ_M = 0.2 (M')"));
    let iz = text
        .lines()
        .find(|l| l.starts_with("inertia_sc_z_kg_m2"))
        .unwrap();
    assert!(
        iz.contains("λ_M·λ_x^2") && iz.trim_end().ends_with("0.0125"),
        "{iz}"
    );
    assert!(
        text.contains("λ_x1 = λ_x  (eq. (7) term cos φ'_1·ẍ' vs ẍ'_1): 0.25 vs 0.25, holds"),
        "{text}"
    );

    let json: serde_json::Value = serde_json::from_str(&t.render(OutputFormat::Json)).unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), t.rows.len());
    let fx = rows.iter().find(|r| r["id"] == "force_sc_x_n").unwrap();
    assert_eq!(fx["formula"], "λ_M·λ_x·λ_t^-2");
    assert_eq!(fx["exponents"]["λ_t"], "-2");
    assert_eq!(fx["dimension"], "M·L_sc·T^-2");
    assert!((fx["value"].as_f64().unwrap() - 0.05).abs() < 1e-15);
    assert_eq!(json["constraints"][0]["holds"], true);
    let asd = rows
        .iter()
        .find(|r| r["id"] == "asd_thrust_n_per_rthz")
        .unwrap();
    assert_eq!(asd["exponents"]["λ_t"], "-3/2");

    let csv = t.render(OutputFormat::Csv);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), t.rows.len() + 1);
    assert_eq!(
        lines[0],
        "id,variable,factor,dimension,unit,law,value,λ_M,λ_x,λ_x1,λ_t"
    );
    let ncols = lines[0].split(',').count();
    assert!(
        lines.iter().all(|l| l.split(',').count() == ncols),
        "no field needs quoting"
    );
    assert!(
        csv.contains("\ninertia_sc_z_kg_m2,I'_z,λ_Iz,M·L_sc^2,kg·m^2,λ_M·λ_x^2,1.25e-2,1,2,0,0\n"),
        "{csv}"
    );
}

fn factor() -> impl Strategy<Value = f64> {
    (-3.0f64..3.0).prop_map(|e| 10f64.powf(e))
}

proptest! {
    #[test]
    fn scale_then_unscale_is_identity(
        m in factor(), x in factor(), x1 in factor(), t in factor(),
        value in -1e6f64..1e6,
    ) {
        let g = basic_values(&Factors::new(m, x, x1, t).unwrap());
        for (_, law) in Analysis::standard().laws() {
            let back = law.unscale(law.scale(value, &g), &g);
            prop_assert!((back - value).abs() <= 1e-12 * value.abs().max(1e-300));
        }
    }

    #[test]
    fn law_of_a_product_is_the_product_of_laws(
        i in 0usize..1000, j in 0usize..1000, half_p in -4i64..5,
        m in factor(), x in factor(), x1 in factor(), t in factor(),
    ) {
        let a = Analysis::standard();
        let vars = a.variables();
        let (u, v) = (&vars[i % vars.len()], &vars[j % vars.len()]);
        let p = Rational64::new(half_p, 2);
        // [u v^p] → λ_u λ_v^p, exactly.
        let law = a.law_of(&(u.dimension * v.dimension.pow(p))).unwrap();
        let expect = a.law(u.id).unwrap() * &a.law(v.id).unwrap().pow(p);
        prop_assert_eq!(&law, &expect);
        // And numerically.
        let g = basic_values(&Factors::new(m, x, x1, t).unwrap());
        let rhs = a.law(u.id).unwrap().eval(&g) * a.law(v.id).unwrap().eval(&g).powf(half_p as f64 / 2.0);
        prop_assert!((law.eval(&g) - rhs).abs() <= 1e-9 * rhs);
    }
}

/// Each runtime shortcut of `scaling::Factors` beside the registry variables it scales.
#[allow(clippy::type_complexity)]
const RUNTIME_LAWS: [(&str, fn(&Factors) -> f64, &[&str]); 17] = [
    (
        "mass",
        Factors::mass,
        &["mass_sc_kg", "mass_tm1_kg", "mass_tm2_kg"],
    ),
    (
        "length",
        Factors::length,
        &["disp_sc_x_m", "pos_tm1_x_m", "pos_tm2_y_m"],
    ),
    (
        "tm_length",
        Factors::tm_length,
        &["disp_tm1_m", "disp_tm2_m"],
    ),
    ("inertia", Factors::inertia, &["inertia_sc_z_kg_m2"]),
    (
        "stiffness",
        Factors::stiffness,
        &["stiffness_tm1_per_s2", "stiffness_tm2_per_s2"],
    ),
    (
        "force",
        Factors::force,
        &[
            "force_sc_x_n",
            "force_sc_y_n",
            "disturbance_force_x_n",
            "force_thruster_n",
        ],
    ),
    (
        "tm_force",
        Factors::tm_force,
        &["force_tm1_n", "force_tm2_n"],
    ),
    (
        "torque",
        Factors::torque,
        &["torque_sc_z_nm", "disturbance_torque_z_nm"],
    ),
    (
        "kp_translation",
        Factors::kp_translation,
        &["gain_p_x_n_per_m", "gain_p_y_n_per_m"],
    ),
    (
        "ki_translation",
        Factors::ki_translation,
        &["gain_i_x_n_per_m_s", "gain_i_y_n_per_m_s"],
    ),
    (
        "kd_translation",
        Factors::kd_translation,
        &["gain_d_x_n_s_per_m", "gain_d_y_n_s_per_m"],
    ),
    (
        "kp_rotation",
        Factors::kp_rotation,
        &["gain_p_phi_nm_per_rad"],
    ),
    (
        "ki_rotation",
        Factors::ki_rotation,
        &["gain_i_phi_nm_per_rad_s"],
    ),
    (
        "kd_rotation",
        Factors::kd_rotation,
        &["gain_d_phi_nm_s_per_rad"],
    ),
    (
        "time",
        Factors::time,
        &[
            "time_s",
            "control_period_s",
            "integration_step_s",
            "disturbance_duration_s",
        ],
    ),
    (
        "frequency",
        Factors::frequency,
        &["rate_sc_rad_per_s", "corner_freq_sensor_hz"],
    ),
    (
        "angle",
        Factors::angle,
        &["angle_sc_rad", "angle_tm1_axis_rad"],
    ),
];

proptest! {
    /// The shortcuts the simulation applies (eqs. 39, 56) are the laws the dimension
    /// matrix gives, to round-off, for any factors.
    #[test]
    fn runtime_laws_equal_the_derived_laws(
        m in factor(), x in factor(), x1 in factor(), t in factor(),
    ) {
        let a = Analysis::standard();
        let f = Factors::new(m, x, x1, t).unwrap();
        let g = basic_values(&f);
        for (name, runtime, ids) in RUNTIME_LAWS {
            for id in ids {
                let derived = a.law(id).unwrap().eval(&g);
                let fast = runtime(&f);
                prop_assert!(
                    (fast - derived).abs() <= 8.0 * f64::EPSILON * derived.abs(),
                    "Factors::{name} = {fast} but the law of {id} gives {derived}"
                );
            }
        }
    }
}
