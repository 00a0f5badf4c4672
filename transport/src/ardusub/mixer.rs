//! ArduSub's `vectored_6dof` mixer (libraries/AP_Motors/AP_Motors6DOF.cpp), its motors' PWM,
//! the map from its motors M1..M8 to the thesis's thrusters T1..T8, and the inverse mixer that
//! turns a wrench into the MANUAL_CONTROL producing it.

use super::*;

/// `vectored_6dof` motor factors (roll, pitch, yaw, throttle, forward, lateral) of ArduSub's
/// motors M1..M8 (AP_Motors6DOF::setup_motors, SUB_FRAME_VECTORED_6DOF, FRAME_CONFIG 2).
pub const VECTORED_6DOF: [[f64; 6]; 8] = [
    [0.0, 0.0, 1.0, 0.0, -1.0, 1.0],
    [0.0, 0.0, -1.0, 0.0, -1.0, -1.0],
    [0.0, 0.0, -1.0, 0.0, 1.0, 1.0],
    [0.0, 0.0, 1.0, 0.0, 1.0, -1.0],
    [1.0, -1.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, -1.0, 0.0, -1.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, 1.0, 0.0, -1.0, 0.0, 0.0],
];

/// ArduSub's mixer (AP_Motors6DOF::output_armed_stabilizing_vectored_6dof): per motor the
/// vertical group rpt = roll·R + pitch·P + throttle·T and the horizontal group
/// yfl = yaw·Y + forward·F + lateral·L, each group divided by its largest magnitude when that
/// exceeds 1; out = clamp(rpt/rpt_max + yfl/yfl_max, −1, 1). `inputs` in [`axis`] order, each
/// clamped to −1..1 first. Returns the thrust of M1..M8, −1..1.
pub fn mix(inputs: &[f64; 6]) -> [f64; 8] {
    let a = inputs.map(|x| {
        if x.is_finite() {
            x.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    });
    let rpt: [f64; 8] = std::array::from_fn(|i| {
        let f = &VECTORED_6DOF[i];
        a[axis::ROLL] * f[0] + a[axis::PITCH] * f[1] + a[axis::THROTTLE] * f[3]
    });
    let yfl: [f64; 8] = std::array::from_fn(|i| {
        let f = &VECTORED_6DOF[i];
        a[axis::YAW] * f[2] + a[axis::FORWARD] * f[4] + a[axis::LATERAL] * f[5]
    });
    let rpt_max = rpt.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    let yfl_max = yfl.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    std::array::from_fn(|i| (rpt[i] / rpt_max + yfl[i] / yfl_max).clamp(-1.0, 1.0))
}

/// PWM of a motor thrust (AP_Motors6DOF::calc_thrust_to_pwm): 1500 + 400·out, µs, 1100..1900.
pub fn motor_pwm_us(out: f64) -> u16 {
    (1500.0 + 400.0 * out.clamp(-1.0, 1.0)).round() as u16
}

/// Motor thrust of a PWM, the inverse of [`motor_pwm_us`] (−1..1).
pub fn motor_out_of_pwm(pwm_us: u16) -> f64 {
    ((f64::from(pwm_us) - 1500.0) / 400.0).clamp(-1.0, 1.0)
}

/// Which thesis thruster each ArduSub motor drives, and with which sign, found from the
/// geometry: motor Mi's factor row asks for a wrench direction d = [forward, lateral,
/// −throttle, roll, pitch, yaw]; the thruster column ±tⱼ of T (4.58) whose nonzero entries
/// agree in sign with d (and best in direction) is that motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorMap {
    /// Thesis thruster index (0 = T1) of M1..M8.
    pub thruster: [usize; 8],
    /// +1 or −1: the thruster's u for a motor thrust of +1.
    pub sign: [i8; 8],
}

impl MotorMap {
    /// The map for a vehicle with thrust configuration `t` (columns T1..T8); an error when
    /// the geometry does not have one thruster for each of ArduSub's motors.
    pub fn from_geometry(t: &Matrix6x8) -> Result<MotorMap, ArduSubError> {
        let mut thruster = [usize::MAX; 8];
        let mut sign = [0i8; 8];
        for (i, f) in VECTORED_6DOF.iter().enumerate() {
            let d = Vector6::new(f[4], f[5], -f[3], f[0], f[1], f[2]);
            let mut best: Option<(f64, usize, i8)> = None;
            for j in 0..8 {
                let col = t.column(j).into_owned();
                for s in [1i8, -1] {
                    let c = col * f64::from(s);
                    let agrees = (0..6).all(|k| d[k] == 0.0 || (c[k] * d[k] > 1e-6));
                    if !agrees {
                        continue;
                    }
                    let score = c.normalize().dot(&d.normalize());
                    if best.is_none_or(|(b, _, _)| score > b) {
                        best = Some((score, j, s));
                    }
                }
            }
            let Some((_, j, s)) = best else {
                return Err(ArduSubError::NoMotorMatch {
                    motor: i + 1,
                    factors: *f,
                });
            };
            if let Some(k) = thruster.iter().position(|&x| x == j) {
                return Err(ArduSubError::MotorsShareThruster {
                    first: k + 1,
                    second: i + 1,
                    thruster: j + 1,
                });
            }
            thruster[i] = j;
            sign[i] = s;
        }
        Ok(MotorMap { thruster, sign })
    }

    /// Thesis thruster commands u (T1..T8) of motor thrusts M1..M8.
    pub fn thruster_commands(&self, motor_out: &[f64; 8]) -> Vector8 {
        let mut u = Vector8::zeros();
        for i in 0..8 {
            u[self.thruster[i]] = f64::from(self.sign[i]) * motor_out[i];
        }
        u
    }

    /// Motor thrusts M1..M8 of thesis thruster commands u (T1..T8).
    pub fn motor_outputs(&self, u: &Vector8) -> [f64; 8] {
        std::array::from_fn(|i| f64::from(self.sign[i]) * u[self.thruster[i]])
    }
}

/// ArduSub's mixer on a vehicle, linearised: column k is the BODY wrench τ (N, N·m) of a unit
/// mixer input along wrench axis k ([X Y Z K M N] order, mapped by
/// [`axis_inputs_of_wrench`]), τ = T F(u), u = the motor map of `mix`. Exact while no motor
/// saturates and the thrust curve is linear (for T200 the mean of its forward and reverse
/// slopes is used). Not diagonal: ArduSub's forward and lateral inputs drive the horizontal
/// thrusters only, whose offset below the BODY origin (z = 0.085 m on the thesis vehicle) adds
/// roll and pitch moments.
pub fn mixer_wrench_matrix(plant: &Params, map: &MotorMap) -> Matrix6<f64> {
    let curve = plant.thrust_curve();
    let k_n = 0.5 * (curve.max_positive_n() + curve.max_negative_n());
    Matrix6::from_fn(|row, col| {
        let mut e = Vector6::zeros();
        e[col] = 1.0;
        let u = map.thruster_commands(&mix(&axis_inputs_of_wrench(&e)));
        (plant.t() * (u * k_n))[row]
    })
}

/// Turns the console's normalised wrench into the MANUAL_CONTROL that makes ArduSub's mixer
/// produce it on this vehicle: τ = w ∘ `full` (the wrench of full stick, N / N·m), mixer
/// inputs v = B⁻¹ τ ([`mixer_wrench_matrix`]), then [`sticks_for_wrench`]. Each input that asks
/// more than its stick can give (|x|, |y|, |r|, |throttle| ≤ gain, |s|, |t| ≤ 1 of full scale)
/// saturates alone, as a pilot's stick does: a saturated heave leaves yaw its authority.
#[derive(Debug, Clone, PartialEq)]
pub struct WrenchMixer {
    b_inv: Matrix6<f64>,
    full: Vector6<f64>,
}

impl WrenchMixer {
    /// For a vehicle `plant` whose full-stick wrench is `full`; an error when ArduSub's
    /// mixer cannot produce every wrench on this geometry.
    pub fn new(
        plant: &Params,
        map: &MotorMap,
        full: Vector6<f64>,
    ) -> Result<WrenchMixer, ArduSubError> {
        let b = mixer_wrench_matrix(plant, map);
        let b_inv = b.try_inverse().ok_or(ArduSubError::MixerSingular)?;
        Ok(WrenchMixer { b_inv, full })
    }

    /// The mixer inputs (wrench-axis order, each −1..1) for the normalised wrench `w`, each
    /// clamped to what the sticks can give at pilot gain `gain`; and how many were clamped.
    pub fn inputs(&self, w: &Vector6<f64>, gain: f64) -> (Vector6<f64>, usize) {
        let tau = w
            .map(|x| {
                if x.is_finite() {
                    x.clamp(-1.0, 1.0)
                } else {
                    0.0
                }
            })
            .component_mul(&self.full);
        let v = self.b_inv * tau;
        let limit = |i: usize| if i == 3 || i == 4 { 1.0 } else { gain };
        let clamped = (0..6).filter(|&i| v[i].abs() > limit(i)).count();
        (
            Vector6::from_fn(|i, _| v[i].clamp(-limit(i), limit(i))),
            clamped,
        )
    }
}
