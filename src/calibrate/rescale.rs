//! From the calibrated testbed back to similarity: the change of the campaign that restores
//! the laws, derived from eq. (49), K_i = (k_i − m_i g e_i)/J_i = K'_i/λ_t².
//!
//! - [`Mode::Trim`], hardware that can be trimmed: each pendulum's shaft stiffness is
//!   trimmed by Δk_i = J_i (K'_i/λ_t² − K_i), which brings its K_i back to K'_i/λ_t²
//!   exactly; the same change made by moving its centre of mass (a trim mass, J_mi and k_i
//!   held) is the root e'_i of m_i (K'_i/λ_t²) e² + m_i g e + J_mi K'_i/λ_t² − k_i = 0,
//!   reported beside it. Each pendulum is trimmed on its own, so they need not agree.
//! - [`Mode::FixedHardware`], hardware that cannot change: λ_t is chosen to fit the
//!   pendulums as built. One λ_t serves both, so with b_i = K_i/K'_i the compromise
//!   minimises Σ (b_i λ_t² − 1)², λ_t² = Σb_i/Σb_i², and b_i λ_t² − 1 is what remains of
//!   eq. (49) on pendulum i. The control period and the model gains follow the new λ_t by
//!   the laws; the shafts keep their stiffness, which the new design reads as a new error.
//!
//! In both modes a thrust efficiency η ≠ 1 is compensated by the model gains, K/η for
//! every gain: the allocation is positively homogeneous, so the testbed then delivers the
//! law's force (while no thruster saturates). Damping and the sensor delay have no such
//! law here and remain; the report says so, and the audit of the new campaign lists every
//! model value that departs from the laws.

use super::CalibrateError;
use super::output::CalibrationFile;
use crate::campaign::{Campaign, Params, Value};
use crate::testbed::TestbedSetup;

/// Which change restores similarity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Trim each pendulum (its stiffness, or its centre of mass).
    Trim,
    /// Keep the hardware; fit λ_t, and with it the control period and the gains.
    FixedHardware,
}

/// One pendulum, as built and after the change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumChange {
    /// K_i as built (s⁻²).
    pub built_stiffness_per_s2: f64,
    /// K'_i/λ_t², the law's value after the change (s⁻²).
    pub target_stiffness_per_s2: f64,
    /// Eq. (49)'s relative stiffness residual as built.
    pub built_residual: f64,
    /// Δk_i, the trim of the shaft stiffness (N·m/rad; 0 for fixed hardware).
    pub stiffness_trim_n_m_per_rad: f64,
    /// Δe_i, the same trim made by moving the centre of mass (m; 0 for fixed hardware).
    pub com_trim_m: f64,
    /// Eq. (49)'s relative stiffness residual after the change.
    pub remaining_residual: f64,
}

/// The change that restores similarity, and the campaign it makes.
#[derive(Debug, Clone, PartialEq)]
pub struct Rescale {
    /// The mode.
    pub mode: Mode,
    /// λ_t before and after.
    pub lambda_t: [f64; 2],
    /// The factor on every model gain (1/η).
    pub gain_factor: f64,
    /// Per pendulum.
    pub pendulums: [PendulumChange; 2],
    /// What the change cannot restore.
    pub remains: Vec<String>,
    /// The campaign as built (the calibration applied, nothing changed), as TOML.
    pub as_built_toml: String,
    /// The corrected campaign, as TOML: a complete file `dfsim run` takes.
    pub corrected_toml: String,
}

/// `params` with each `testbed.KEY` of the calibration set.
fn as_built(params: &Params, cal: &CalibrationFile) -> Params {
    let mut p = params.clone();
    for (k, &v) in &cal.testbed {
        p.set_value(&format!("testbed.{k}"), &Value::Num(v))
            .expect("read_calibration checked the keys");
    }
    p
}

/// The run's testbed setup, or why it cannot be built.
fn setup(p: &Params) -> Result<TestbedSetup, CalibrateError> {
    let fail = |m: String| CalibrateError::NoRescale(format!("the testbed cannot be set up: {m}"));
    let (prototype, model, factors) = p.scenarios().map_err(|e| fail(e.to_string()))?;
    p.testbed_setup(&prototype, &model, &factors)
        .map_err(|e| fail(e.to_string()))?
        .ok_or_else(|| fail("the campaign has no [testbed]".into()))
}

/// The change for campaign run `run_id` with the calibration `cal`, and the two campaign
/// files (as built, corrected) written from the campaign's own text `text`.
pub fn rescale(
    campaign: &Campaign,
    text: &str,
    cal: &CalibrationFile,
    run_id: u64,
    mode: Mode,
) -> Result<Rescale, CalibrateError> {
    if cal.calibration.campaign != campaign.name {
        return Err(CalibrateError::NoRescale(format!(
            "the calibration is of campaign '{}', not '{}'; give the campaign it was made for",
            cal.calibration.campaign, campaign.name
        )));
    }
    let built = as_built(&campaign.params(&campaign.run(run_id)), cal);
    let tb = setup(&built)?;
    let t = built.testbed.expect("setup found a testbed");
    let lt0 = built.lambda[3];
    let per = |i: usize| {
        let p = tb.testbed.pendulums()[i];
        let r = tb.reports[i];
        let mge = p.mass_kg * tb.testbed.gravity() * p.com_distance_m;
        (
            p,
            r,
            mge,
            t.stiffness_error_ppm + t.stiffness_error_ppm_each[i],
        )
    };
    let mut edits: Vec<(String, f64)> = vec![("testbed.stiffness_error_ppm".into(), 0.0)];
    let (lt1, pendulums) = match mode {
        Mode::Trim => {
            let pend = [0, 1].map(|i| {
                let (p, r, _, _) = per(i);
                let kt = r.target_stiffness_per_s2;
                let j = p.shaft_inertia();
                let jm = p.com_inertia().0;
                let k = p.shaft_stiffness_n_m_per_rad;
                let mg = p.mass_kg * tb.testbed.gravity();
                let c = k - jm * kt;
                let e_new = 2.0 * c / (mg + (mg * mg + 4.0 * p.mass_kg * kt * c).sqrt());
                PendulumChange {
                    built_stiffness_per_s2: r.equivalent_stiffness_per_s2,
                    target_stiffness_per_s2: kt,
                    built_residual: r.residual_49_stiffness,
                    stiffness_trim_n_m_per_rad: j * (kt - r.equivalent_stiffness_per_s2),
                    com_trim_m: e_new - p.com_distance_m,
                    remaining_residual: 0.0,
                }
            });
            for i in 0..2 {
                edits.push((format!("testbed.stiffness_error_ppm_{}", i + 1), 0.0));
            }
            (lt0, pend)
        }
        Mode::FixedHardware => fixed_hardware(&tb, lt0, &per, &mut edits)?,
    };
    let gain_factor = 1.0 / t.thrust_efficiency;
    let mut lawful = built.clone();
    lawful.lambda[3] = lt1;
    for k in ["kp", "ki", "kd"] {
        for a in ["x", "y", "phi"] {
            let path = format!("model.{k}_{a}");
            if gain_factor != 1.0 {
                let law = lawful.law_value(&path).expect("a gain has a law");
                edits.push((path, law * gain_factor));
            }
        }
    }
    let mut remains = Vec::new();
    if t.damping_n_s_per_m != 0.0 || t.damping_rot_n_m_s_per_rad != 0.0 {
        remains.push(format!(
            "air-bearing damping b = {:e} N·s/m, b_φ = {:e} N·m·s/rad: no law compensates it; \
             its distortion stays in the run",
            t.damping_n_s_per_m, t.damping_rot_n_m_s_per_rad
        ));
    }
    if t.sensor_delay_s != 0.0 {
        remains.push(format!(
            "sensor delay {:e} s (model time): no law compensates it; its distortion stays in the run",
            t.sensor_delay_s
        ));
    }
    let mut estimates: Vec<(String, f64)> = (cal.testbed.iter())
        .map(|(k, &v)| (format!("testbed.{k}"), v))
        .collect();
    let as_built_toml = campaign_text(text, &campaign.name, "as-built", &estimates, &[])?;
    estimates.retain(|(p, _)| !edits.iter().any(|(q, _)| q == p));
    let corrected_toml = campaign_text(text, &campaign.name, "rescaled", &estimates, &edits)?;
    Ok(Rescale {
        mode,
        lambda_t: [lt0, lt1],
        gain_factor,
        pendulums,
        remains,
        as_built_toml,
        corrected_toml,
    })
}

type Per<'a> = dyn Fn(
        usize,
    ) -> (
        crate::testbed::PhysicalPendulum,
        crate::testbed::DesignReport,
        f64,
        f64,
    ) + 'a;

/// λ_t for the pendulums as built, the shafts' stiffness kept (read by the new design as
/// its error), and what remains of eq. (49) on each pendulum.
fn fixed_hardware(
    tb: &TestbedSetup,
    lt0: f64,
    per: &Per<'_>,
    edits: &mut Vec<(String, f64)>,
) -> Result<(f64, [PendulumChange; 2]), CalibrateError> {
    // b_i = K_i/K'_i with K'_i = λ_t0² × (the target K'_i/λ_t0²).
    let b = [0, 1].map(|i| {
        tb.reports[i].equivalent_stiffness_per_s2
            / (tb.reports[i].target_stiffness_per_s2 * lt0 * lt0)
    });
    let s = (b[0] + b[1]) / (b[0] * b[0] + b[1] * b[1]);
    if !(b.iter().all(|&b| b > 0.0) && s.is_finite()) {
        return Err(CalibrateError::NoRescale(format!(
            "no λ_t fits the pendulums as built: K_i/K'_i = {:.4}, {:.4}, and λ_t² = K'_i/K_i \
             must be > 0 for both (a pendulum with K_i of the wrong sign needs a trim); trim \
             them instead (rescale without --fixed-hardware)",
            b[0], b[1]
        )));
    }
    let lt1 = s.sqrt();
    edits.push(("scaling.lambda_t".into(), lt1));
    let pend = [0, 1].map(|i| {
        let (p, r, mge, _) = per(i);
        let kp = r.target_stiffness_per_s2 * lt0 * lt0;
        let j = p.shaft_inertia();
        let new_error_ppm = j * (r.equivalent_stiffness_per_s2 - kp / s) / mge * 1e6;
        edits.push((
            format!("testbed.stiffness_error_ppm_{}", i + 1),
            new_error_ppm,
        ));
        PendulumChange {
            built_stiffness_per_s2: r.equivalent_stiffness_per_s2,
            target_stiffness_per_s2: kp / s,
            built_residual: r.residual_49_stiffness,
            stiffness_trim_n_m_per_rad: 0.0,
            com_trim_m: 0.0,
            remaining_residual: b[i] * s - 1.0,
        }
    });
    Ok((lt1, pend))
}

/// The campaign file `text` with `[campaign] name` suffixed by `-{tag}` and each
/// `table.key` of `estimates` and then `edits` set, as a complete TOML file.
///
/// Edited in place (`toml_edit`), not re-serialised: every comment, key order and blank
/// line of the file the user wrote stays, a changed value keeps the comment that follows
/// it on its line, and a key the file lacks is appended to its table. The header lists
/// what changed, so the new file diffs against the old in exactly those lines.
fn campaign_text(
    text: &str,
    name: &str,
    tag: &str,
    estimates: &[(String, f64)],
    edits: &[(String, f64)],
) -> Result<String, CalibrateError> {
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e| CalibrateError::NoRescale(format!("the campaign does not parse: {e}")))?;
    set_value(
        &mut doc,
        "campaign.name",
        toml_edit::Value::from(format!("{name}-{tag}")),
    )?;
    for (p, v) in estimates.iter().chain(edits) {
        set_value(&mut doc, p, toml_edit::Value::from(*v))?;
    }
    let mut head = format!("# Campaign '{name}', {tag}: written by `dfsim rescale`.\n");
    for (p, v) in estimates {
        head += &format!("# calibrated: {p} = {v:?}\n");
    }
    for (p, v) in edits {
        head += &format!("# changed:    {p} = {v:?}\n");
    }
    Ok(head + "\n" + &doc.to_string())
}

/// Sets `table.key` of `doc` to `new`, keeping the old value's surrounding whitespace and
/// trailing comment; creates the key, and the table, when missing.
fn set_value(
    doc: &mut toml_edit::DocumentMut,
    path: &str,
    mut new: toml_edit::Value,
) -> Result<(), CalibrateError> {
    let (table, key) = path.split_once('.').expect("a path is table.key");
    let not_a_table = || {
        CalibrateError::NoRescale(format!(
            "`{table}` in the campaign is not a table, so `{path}` cannot be set"
        ))
    };
    let t = doc
        .entry(table)
        .or_insert_with(toml_edit::table)
        .as_table_like_mut()
        .ok_or_else(not_a_table)?;
    match t.get_mut(key) {
        Some(toml_edit::Item::Value(old)) => {
            *new.decor_mut() = old.decor().clone();
            *old = new;
        }
        Some(_) => {
            return Err(CalibrateError::NoRescale(format!(
                "`{path}` in the campaign is a table, not a value"
            )));
        }
        None => {
            t.insert(key, toml_edit::Item::Value(new));
        }
    }
    Ok(())
}

/// The nrmse per channel (x, y, φ, x1, x2) of campaign run `run_id` of the campaign file
/// text `toml` (named `file` in errors), simulated: the similarity the change predicts.
pub fn predicted_nrmse(toml: &str, file: &str, run_id: u64) -> Result<[f64; 5], CalibrateError> {
    let campaign = Campaign::from_toml(toml, file)
        .map_err(|e| CalibrateError::NoRescale(format!("the written campaign is invalid: {e}")))?;
    let rec = crate::engine::batch::run_one(&campaign, campaign.run(run_id));
    Ok(core::array::from_fn(|c| rec.result.metrics[c].nrmse))
}

impl Rescale {
    /// The printed report of the change (the audit and the predicted nrmse are the
    /// caller's, from the written campaign).
    pub fn to_text(&self) -> String {
        let mut t = match self.mode {
            Mode::Trim => "mode: trim each pendulum (hardware change)\n".to_string(),
            Mode::FixedHardware => format!(
                "mode: fixed hardware: λ_t {} -> {:.9} (control period and model gains by the laws)\n",
                self.lambda_t[0], self.lambda_t[1]
            ),
        };
        t += &format!(
            "\n{:<10} {:>13} {:>13} {:>12} {:>15} {:>12} {:>12}\n",
            "pendulum",
            "K_i built",
            "K'/λ_t²",
            "(49) built",
            "Δk_i N·m/rad",
            "Δe_i m",
            "(49) after"
        );
        for (i, p) in self.pendulums.iter().enumerate() {
            t += &format!(
                "{:<10} {:>13.5e} {:>13.5e} {:>12.4e} {:>15.5e} {:>12.4e} {:>12.4e}\n",
                i + 1,
                p.built_stiffness_per_s2,
                p.target_stiffness_per_s2,
                p.built_residual,
                p.stiffness_trim_n_m_per_rad,
                p.com_trim_m,
                p.remaining_residual
            );
        }
        if self.gain_factor != 1.0 {
            t += &format!(
                "\nthrust efficiency: every model gain × {:.6} (1/η)\n",
                self.gain_factor
            );
        }
        for r in &self.remains {
            t += &format!("remains: {r}\n");
        }
        t
    }
}
