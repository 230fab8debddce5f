//! The physical ground testbed: an air-bearing platform carrying two inverted pendulums,
//! simulated from its exact Lagrangian (section 3.1, eqs. (13)-(35)).
//!
//! The ideal plant of [`crate::plant`] is the paper's *end result*, eqs. (14) and (16). This
//! module is the system those equations simplify: it keeps the finite platform mass, the
//! exact rotation of the body frame, the full gravity potential of eq. (22), the Coriolis and
//! centrifugal terms and the air-bearing friction of eq. (26). The simplifications
//! (26) → (14) and (29) → (32) are not assumed; they are limits the code reproduces, and the
//! tests prove it ([`PhysicalTestbed::linearize_at_rest`] against the ideal plant).
//!
//! # Frame and conventions
//! - Inertial frame O-XYZ with Z up; gravity is −g Z. The platform reference point (x, y) is
//!   the platform's own centre of mass (so its kinetic energy is ½M(ẋ²+ẏ²) + ½I_z φ̇²), and
//!   φ is its yaw about Z. Body vectors map to inertial ones by R(φ), exactly (the paper
//!   linearises R in (A2); this module does not).
//! - Pendulum i has its shaft at body point p_i = (x_pi, y_pi), on the bearing plane. Its tilt
//!   plane is vertical with body direction u_i = (cos φ_i, sin φ_i); θ_i > 0 moves the centre
//!   of mass towards +u_i, to the body offset p_i + e_i sin θ_i u_i and height e_i cos θ_i
//!   (eq. 13). The shaft axis is n_i = Z × u_i.
//! - Platform force (F_x, F_y) is applied at the platform centre of mass along the *inertial*
//!   axes by default ([`ForceFrame::Inertial`]), as the ideal plant applies it along the plant
//!   axes; [`ForceFrame::Body`] rotates it by R(φ) as body-fixed thrusters would. In the linear
//!   limit the two coincide. T_z is a torque about Z in either case.
//! - Air-bearing damping enters as the generalised forces −b_x ẋ, −b_y ẏ, −b_φ φ̇ (eq. 26's F).
//! - The pendulum force f_i acts perpendicular to the bar at distance d_i from the shaft and
//!   reacts on the platform (an actuator mounted on the platform, as the electrode housing
//!   reacts to the test-mass force), so its only generalised force is f_i d_i on θ_i, exactly
//!   eq. (28), and it leaves the linear momentum unchanged.
//!
//! The state is `[x, y, φ, θ1, θ2, ẋ, ẏ, φ̇, θ̇1, θ̇2]`: the ordering of [`crate::plant`] with θ_i
//! in place of x_i ([`idx`]). The measured x_i is L_i θ_i by default ([`Monitor::Arc`]).
//!
//! The right-hand side is written over [`Real`](crate::real::Real), with its own branch-free
//! sin/cos (`trig`) and a block solve of M(q) (see `lagrangian`'s "Solving for q̈"), so that
//! the lane kernel ([`crate::sim::lanes`]) advances several testbeds in lock-step, bit for
//! bit like the `f64` methods here.

mod design;
pub(crate) mod lagrangian;
mod linear;
mod trig;

/// Which ground model a run simulates: the ideal scaled plant the laws describe, or the
/// physical testbed (air-bearing platform and two real pendulums, section 4).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Fidelity {
    /// The ideal model: the prototype's equations with every quantity scaled by the laws
    /// (the default, as in `[testbed]` without `fidelity`).
    #[default]
    Ideal,
    /// The physical testbed, designed per run by eqs. (49)/(50).
    Physical,
}

impl Fidelity {
    /// The name used in configuration (`"ideal"`, `"physical"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Fidelity::Ideal => "ideal",
            Fidelity::Physical => "physical",
        }
    }
}

pub use design::{DesignError, DesignReport, DesignTarget, PendulumDesign, PendulumGeometry};
pub use linear::{AccelerationForm, Linearization};

use crate::plant::{self, Input, NQ, NX, Plant, TestMass};
use thiserror::Error;

/// Index of each coordinate in the testbed state (velocities follow at `NQ + index`).
pub mod idx {
    /// Platform x (m).
    pub const X: usize = 0;
    /// Platform y (m).
    pub const Y: usize = 1;
    /// Platform yaw φ (rad).
    pub const PHI: usize = 2;
    /// Tilt θ_1 of pendulum 1 (rad).
    pub const THETA1: usize = 3;
    /// Tilt θ_2 of pendulum 2 (rad).
    pub const THETA2: usize = 4;
}

/// The inertia of a pendulum about its own centre of mass, from the shape of the bar.
///
/// The transverse inertia J_mi acts about both axes across the bar (it carries θ̇_i, and
/// φ̇ sin θ_i once the bar tilts); the axial inertia acts about the bar (φ̇ cos θ_i). Together
/// they are what eq. (20) calls the pendulum's own part of I_zi.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BarShape {
    /// A thin uniform bar of this length centred on the centre of mass: J_mi = m ℓ²/12,
    /// no axial inertia. A bar hinged at its end has ℓ = 2 e_i.
    UniformBar {
        /// ℓ, bar length (m).
        length_m: f64,
    },
    /// Explicit inertias about the centre of mass.
    Explicit {
        /// J_mi, about the transverse axes (kg·m²).
        transverse_kg_m2: f64,
        /// About the bar axis (kg·m²); 0 for a thin bar.
        axial_kg_m2: f64,
    },
    /// The inertia J_i about the shaft (eq. 30), from which J_mi = J_i − m_i e_i².
    ShaftInertia {
        /// J_i (kg·m²).
        shaft_kg_m2: f64,
        /// About the bar axis (kg·m²).
        axial_kg_m2: f64,
    },
}

impl BarShape {
    /// (J_mi transverse, axial) about the centre of mass (kg·m²) for a pendulum of mass `m`
    /// and centre-of-mass distance `e`.
    pub fn com_inertia(&self, mass_kg: f64, com_distance_m: f64) -> (f64, f64) {
        match *self {
            BarShape::UniformBar { length_m } => (mass_kg * length_m * length_m / 12.0, 0.0),
            BarShape::Explicit {
                transverse_kg_m2,
                axial_kg_m2,
            } => (transverse_kg_m2, axial_kg_m2),
            BarShape::ShaftInertia {
                shaft_kg_m2,
                axial_kg_m2,
            } => (
                shaft_kg_m2 - mass_kg * com_distance_m * com_distance_m,
                axial_kg_m2,
            ),
        }
    }
}

/// Physical parameters of one inverted pendulum (Figs. 3 and 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalPendulum {
    /// m_i, mass (kg).
    pub mass_kg: f64,
    /// e_i, shaft to centre of mass (m).
    pub com_distance_m: f64,
    /// Shape of the bar, which sets J_mi and the axial inertia.
    pub shape: BarShape,
    /// k_i, rotational stiffness of the shaft (N·m/rad).
    pub shaft_stiffness_n_m_per_rad: f64,
    /// L_i, shaft to monitoring point (m).
    pub monitor_distance_m: f64,
    /// d_i, shaft to the point where f_i acts (m).
    pub force_arm_m: f64,
    /// φ_i, body angle of the tilt plane from the body x axis (rad).
    pub tilt_angle_rad: f64,
    /// x_pi, shaft position in the body frame (m).
    pub shaft_x_m: f64,
    /// y_pi (m).
    pub shaft_y_m: f64,
}

impl PhysicalPendulum {
    /// (J_mi, axial) about the centre of mass (kg·m²).
    pub fn com_inertia(&self) -> (f64, f64) {
        self.shape.com_inertia(self.mass_kg, self.com_distance_m)
    }

    /// J_i = J_mi + m_i e_i², the inertia about the shaft (eq. 30).
    pub fn shaft_inertia(&self) -> f64 {
        self.com_inertia().0 + self.mass_kg * self.com_distance_m * self.com_distance_m
    }

    /// The parameters [`crate::plant`] knows, so eqs. (15) and (50) have one implementation.
    pub fn to_plant_pendulum(&self) -> plant::Pendulum {
        plant::Pendulum {
            mass_kg: self.mass_kg,
            com_distance_m: self.com_distance_m,
            shaft_inertia_kg_m2: self.shaft_inertia(),
            shaft_stiffness_n_m_per_rad: self.shaft_stiffness_n_m_per_rad,
            monitor_distance_m: self.monitor_distance_m,
            force_arm_m: self.force_arm_m,
        }
    }

    /// (K_i s⁻², m̃_i kg) of eq. (15).
    pub fn equivalent(&self, g_m_per_s2: f64) -> (f64, f64) {
        plant::equivalent_pendulum(&self.to_plant_pendulum(), g_m_per_s2)
    }

    /// m_i e_i L_i / J_i, which design condition (50) sets to 1.
    pub fn condition_50(&self) -> f64 {
        plant::design_condition_50(&self.to_plant_pendulum())
    }
}

/// The air-bearing platform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Platform {
    /// M, platform mass without the pendulums (kg).
    pub mass_kg: f64,
    /// I_z, platform yaw inertia about its centre of mass, without the pendulums (kg·m²).
    pub inertia_kg_m2: f64,
    /// Air-bearing damping (b_x N·s/m, b_y N·s/m, b_φ N·m·s/rad); zero in the ideal case.
    pub damping: [f64; 3],
}

/// The frame (F_x, F_y) is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ForceFrame {
    /// Along the inertial axes, as the ideal plant applies it (default).
    #[default]
    Inertial,
    /// Along the body axes, rotated by R(φ): body-fixed thrusters.
    Body,
}

/// How the monitoring point's displacement x_i is read from θ_i.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Monitor {
    /// x_i = L_i θ_i, the arc, as the paper inverts θ_i = x_i/L_i (default).
    #[default]
    Arc,
    /// x_i = L_i sin θ_i, the displacement along u_i seen by a sensor fixed to the platform.
    Horizontal,
    /// x_i = 2 L_i sin(θ_i/2), the straight chord from the rest position.
    Chord,
}

/// The monitoring points of a lane of testbeds: [`PhysicalTestbed::measured`] over
/// [`Real`](crate::real::Real).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Readout<T> {
    monitor: Monitor,
    /// L_i, the monitoring distance of each pendulum (m).
    l: [T; 2],
}

impl<T: crate::real::Real> Readout<T> {
    /// Testbed i in lane i, or `None` if they read with different [`Monitor`]s.
    /// `testbeds` must hold at least `T::LANES` testbeds.
    pub(crate) fn gather(testbeds: &[&PhysicalTestbed]) -> Self {
        Self::try_gather(testbeds).expect("lanes of testbeds share their monitor")
    }

    /// As [`Readout::gather`], `None` when the monitors differ.
    pub(crate) fn try_gather(testbeds: &[&PhysicalTestbed]) -> Option<Self> {
        let monitor = testbeds[0].monitor;
        if testbeds[..T::LANES].iter().any(|t| t.monitor != monitor) {
            return None;
        }
        Some(Self {
            monitor,
            l: core::array::from_fn(|i| {
                T::from_fn(|k| testbeds[k].pendulums[i].monitor_distance_m)
            }),
        })
    }

    /// (x1, x2) in m, per the monitor convention.
    ///
    /// A loop, not `array::from_fn`: a closure would be compiled without the instruction set
    /// of the lane kernel that inlines this, and its multiplications would be calls.
    #[inline(always)]
    pub(crate) fn read(&self, x: &[T; NX]) -> [T; 2] {
        let mut out = [T::zero(); 2];
        for (i, o) in out.iter_mut().enumerate() {
            let (l, th) = (self.l[i], x[idx::THETA1 + i]);
            *o = match self.monitor {
                Monitor::Arc => l * th,
                Monitor::Horizontal => l * trig::sin_cos(th).0,
                Monitor::Chord => T::splat(2.0) * l * trig::sin_cos(T::splat(0.5) * th).0,
            };
        }
        out
    }
}

/// Parameters of a testbed that cannot be simulated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TestbedError {
    /// A quantity that must be positive is not.
    #[error(
        "{what} = {value} must be finite and > 0; give the physical value in SI units \
         (kg, m, kg·m², N·m/rad)"
    )]
    NotPositive {
        /// Which quantity.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A quantity that must be finite and ≥ 0 is not.
    #[error("{what} = {value} must be finite and >= 0")]
    Negative {
        /// Which quantity.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A quantity that only needs to be finite is not.
    #[error("{what} = {value} must be finite")]
    NotFinite {
        /// Which quantity.
        what: &'static str,
        /// Its value.
        value: f64,
    },
}

/// The designed physical testbed of one run, and how well it meets the design conditions.
#[derive(Debug, Clone, PartialEq)]
pub struct TestbedSetup {
    /// Simulate it ([`Fidelity::Physical`]) or only report its design (the run uses the
    /// ideal model).
    pub fidelity: Fidelity,
    /// Platform and pendulums, model units.
    pub testbed: PhysicalTestbed,
    /// Eqs. (49)/(50) per pendulum, after the stiffness error.
    pub reports: [DesignReport; 2],
    /// m_i / M.
    pub mass_ratio: f64,
    /// η, the model's delivered thrust over the commanded (1 as designed).
    pub thrust_efficiency: f64,
    /// Delay of the model's sensors (s, model time; 0 as designed).
    pub sensor_delay_s: f64,
}

/// The physical testbed: platform, two pendulums, gravity and the input conventions.
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicalTestbed {
    platform: Platform,
    pendulums: [PhysicalPendulum; 2],
    g: f64,
    force_frame: ForceFrame,
    monitor: Monitor,
    /// The constants of the equations of motion, derived from the fields above.
    model: lagrangian::Model<f64>,
}

impl PhysicalTestbed {
    /// A testbed with inertial-frame forces and the arc monitor, or why it is unusable.
    pub fn new(
        platform: Platform,
        pendulums: [PhysicalPendulum; 2],
        g_m_per_s2: f64,
    ) -> Result<Self, TestbedError> {
        let pos = |what, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(TestbedError::NotPositive { what, value })
            }
        };
        let nonneg = |what, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(TestbedError::Negative { what, value })
            }
        };
        let finite = |what, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(TestbedError::NotFinite { what, value })
            }
        };
        pos("platform mass M", platform.mass_kg)?;
        pos("platform inertia I_z", platform.inertia_kg_m2)?;
        nonneg("damping b_x", platform.damping[0])?;
        nonneg("damping b_y", platform.damping[1])?;
        nonneg("damping b_phi", platform.damping[2])?;
        finite("gravity g", g_m_per_s2)?;
        for p in &pendulums {
            pos("pendulum mass m_i", p.mass_kg)?;
            pos("centre-of-mass distance e_i", p.com_distance_m)?;
            pos("monitoring distance L_i", p.monitor_distance_m)?;
            pos("force arm d_i", p.force_arm_m)?;
            let (jt, ja) = p.com_inertia();
            nonneg("transverse inertia J_mi", jt)?;
            nonneg("axial inertia", ja)?;
            finite("shaft stiffness k_i", p.shaft_stiffness_n_m_per_rad)?;
            finite("tilt-plane angle phi_i", p.tilt_angle_rad)?;
            finite("shaft x_pi", p.shaft_x_m)?;
            finite("shaft y_pi", p.shaft_y_m)?;
        }
        Ok(Self {
            platform,
            pendulums,
            g: g_m_per_s2,
            force_frame: ForceFrame::Inertial,
            monitor: Monitor::Arc,
            model: lagrangian::Model::new(&platform, &pendulums, g_m_per_s2, ForceFrame::Inertial),
        })
    }

    /// The same testbed with (F_x, F_y) read in `frame`.
    pub fn with_force_frame(mut self, frame: ForceFrame) -> Self {
        self.force_frame = frame;
        self.model = lagrangian::Model::new(&self.platform, &self.pendulums, self.g, frame);
        self
    }

    /// The same testbed with x_i read by `monitor`.
    pub fn with_monitor(mut self, monitor: Monitor) -> Self {
        self.monitor = monitor;
        self
    }

    /// The platform.
    pub fn platform(&self) -> &Platform {
        &self.platform
    }

    /// The two pendulums.
    pub fn pendulums(&self) -> &[PhysicalPendulum; 2] {
        &self.pendulums
    }

    /// g (m/s²).
    pub fn gravity(&self) -> f64 {
        self.g
    }

    /// The frame (F_x, F_y) is read in.
    pub fn force_frame(&self) -> ForceFrame {
        self.force_frame
    }

    /// How x_i is read from θ_i.
    pub fn monitor(&self) -> Monitor {
        self.monitor
    }

    /// The measured (x1 m, x2 m, φ rad), in the same order the controller of the ideal plant
    /// samples, with x_i per the [`Monitor`] convention.
    pub fn measured(&self, x: &[f64; NX]) -> [f64; 3] {
        let [x1, x2] = Readout::gather(&[self]).read(x);
        [x1, x2, x[idx::PHI]]
    }

    /// The state with x_i = L_i θ_i mapped back to θ_i: the initial state for a run written
    /// in the ideal plant's coordinates `[x, y, φ, x1, x2, …]`.
    pub fn state_from_plant(&self, z: &[f64; NX]) -> [f64; NX] {
        let mut x = *z;
        for (i, p) in self.pendulums.iter().enumerate() {
            x[idx::THETA1 + i] /= p.monitor_distance_m;
            x[NQ + idx::THETA1 + i] /= p.monitor_distance_m;
        }
        x
    }

    /// The ideal plant of eqs. (14)/(16) with this testbed's M, I_z and the equivalent K_i,
    /// m̃_i of eq. (15): what the paper reduces this testbed to.
    pub fn ideal_plant(&self) -> Plant<f64> {
        let tm = |p: &PhysicalPendulum| {
            let (k, m) = p.equivalent(self.g);
            TestMass {
                stiffness_per_s2: k,
                mass_kg: m,
                x_m: p.shaft_x_m,
                y_m: p.shaft_y_m,
                cos_axis: p.tilt_angle_rad.cos(),
                sin_axis: p.tilt_angle_rad.sin(),
            }
        };
        Plant {
            mass_kg: self.platform.mass_kg,
            inertia_kg_m2: self.platform.inertia_kg_m2,
            test_masses: [tm(&self.pendulums[0]), tm(&self.pendulums[1])],
        }
    }

    /// State derivative: q̇, then q̈ from M(q) q̈ = Q − h(q, q̇) − ∂U/∂q by a Cholesky
    /// factorisation that eliminates θ1, θ2 first (the Schur complement of the pendulum block).
    ///
    /// Allocation-free. Should M(q) ever fail to factor (it is positive definite for any
    /// parameters [`PhysicalTestbed::new`] accepts), the accelerations are NaN, so that the
    /// run ends with a non-finite status rather than a panic.
    #[inline]
    pub fn derivative(&self, x: &[f64; NX], u: &Input<f64>, dx: &mut [f64; NX]) {
        let qdd = self.accelerations(x, u);
        dx[..NQ].copy_from_slice(&x[NQ..]);
        dx[NQ..].copy_from_slice(&qdd);
    }

    /// One classical fourth-order Runge–Kutta step of length `h` with `u` held: the
    /// generic step at `T = f64`, so that a lane of testbeds advances bit for bit alike.
    pub fn rk4_step(&self, x: &mut [f64; NX], u: &Input<f64>, h: f64) {
        self.model_rk4_step(x, u, h);
    }

    /// Total mechanical energy T + U (J), with U = 0 at rest (eq. 22). Conserved without
    /// forces and damping; its rate is the power of the inputs otherwise.
    pub fn energy(&self, x: &[f64; NX]) -> f64 {
        let (q, qd) = split_ref(x);
        self.kinetic_energy(q, qd) + self.potential_energy(q)
    }

    /// Total linear momentum (P_x, P_y) of platform and pendulums (kg·m/s), ∂T/∂(ẋ, ẏ).
    /// Its rate is the external horizontal force: (F_x − b_x ẋ, F_y − b_y ẏ).
    pub fn momentum(&self, x: &[f64; NX]) -> [f64; 2] {
        let (q, qd) = split_ref(x);
        let p = self.mass_matrix(q) * nalgebra::Vector5::from(*qd);
        [p[0], p[1]]
    }
}

/// (q, q̇) of a state, borrowed.
#[inline(always)]
fn split_ref(x: &[f64; NX]) -> (&[f64; NQ], &[f64; NQ]) {
    let (q, qd) = x.split_at(NQ);
    (
        q.try_into().expect("NX = 2 NQ"),
        qd.try_into().expect("NX = 2 NQ"),
    )
}
