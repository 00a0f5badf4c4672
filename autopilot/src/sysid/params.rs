//! Identified parameters by a typed id ([`ParamId`]) with their thesis/SNAME names and units,
//! and the vehicle file written back from them.

use serde::ser::SerializeStruct;
use tether_plant::{Dof, Params, THRUSTER_COUNT};

use super::identify::DofEstimate;

/// Which parameter an estimate is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParamId {
    /// Linear damping X_u, Y_v, Z_w, K_p, M_q, N_r (Table 5.3, SNAME sign: ≤ 0).
    LinearDamping(Dof),
    /// Quadratic damping X_u|u|, … (Table 5.3).
    QuadraticDamping(Dof),
    /// Total inertia m_ξ = M_RB,ξξ + M_A,ξξ of the DoF (5.14): `m_surge`, …
    Inertia(Dof),
    /// Added mass X_u̇, …, N_ṙ (5.15, Table 5.2).
    AddedMass(Dof),
    /// Linear thrust gain K of thruster j (0-based; `K_T1`, …), eq. 5.20.
    ThrustGain(usize),
    /// T200 maximum forward force at 1900 µs of thruster j (`fwd_max_T1`, …).
    ForwardMax(usize),
    /// T200 maximum reverse force at 1100 µs of thruster j (`rev_max_T1`, …), positive.
    ReverseMax(usize),
    /// T200 dead zone half-width of thruster j (`dead_zone_T1`, …).
    DeadZone(usize),
}

const LIN: [&str; 6] = ["X_u", "Y_v", "Z_w", "K_p", "M_q", "N_r"];
const QUAD: [&str; 6] = ["X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr"];
const ADDED: [&str; 6] = ["X_udot", "Y_vdot", "Z_wdot", "K_pdot", "M_qdot", "N_rdot"];

impl ParamId {
    /// The thesis/SNAME name (`X_u`, `X_uu`, `m_surge`, `X_udot`, `K_T1`, `fwd_max_T1`, …).
    pub fn name(self) -> String {
        match self {
            ParamId::LinearDamping(d) => LIN[d.index()].to_owned(),
            ParamId::QuadraticDamping(d) => QUAD[d.index()].to_owned(),
            ParamId::Inertia(d) => format!("m_{}", d.name()),
            ParamId::AddedMass(d) => ADDED[d.index()].to_owned(),
            ParamId::ThrustGain(j) => format!("K_T{}", j + 1),
            ParamId::ForwardMax(j) => format!("fwd_max_T{}", j + 1),
            ParamId::ReverseMax(j) => format!("rev_max_T{}", j + 1),
            ParamId::DeadZone(j) => format!("dead_zone_T{}", j + 1),
        }
    }

    /// The unit of the value. Rotational inertia and added inertia are kg·m² (N·m per rad/s²).
    pub fn unit(self) -> &'static str {
        let rot = self.dof().is_some_and(Dof::is_rotation);
        match self {
            ParamId::LinearDamping(_) if rot => "N·m·s/rad",
            ParamId::LinearDamping(_) => "N·s/m",
            ParamId::QuadraticDamping(_) if rot => "N·m·s²/rad²",
            ParamId::QuadraticDamping(_) => "N·s²/m²",
            ParamId::Inertia(_) | ParamId::AddedMass(_) if rot => "kg·m²",
            ParamId::Inertia(_) | ParamId::AddedMass(_) => "kg",
            ParamId::ThrustGain(_) | ParamId::ForwardMax(_) | ParamId::ReverseMax(_) => "N",
            ParamId::DeadZone(_) => "µs",
        }
    }

    /// The DoF of a hydrodynamic parameter (None for a thruster's).
    pub fn dof(self) -> Option<Dof> {
        match self {
            ParamId::LinearDamping(d)
            | ParamId::QuadraticDamping(d)
            | ParamId::Inertia(d)
            | ParamId::AddedMass(d) => Some(d),
            _ => None,
        }
    }

    /// The thruster (0-based) of a bollard-pull parameter.
    pub fn thruster(self) -> Option<usize> {
        match self {
            ParamId::ThrustGain(j)
            | ParamId::ForwardMax(j)
            | ParamId::ReverseMax(j)
            | ParamId::DeadZone(j) => Some(j),
            _ => None,
        }
    }

    /// What the parameter belongs to, for tables: the DoF name or `T1`..`T8`.
    pub fn subject(self) -> String {
        match (self.dof(), self.thruster()) {
            (Some(d), _) => d.name().to_owned(),
            (None, Some(j)) => format!("T{}", j + 1),
            (None, None) => String::new(),
        }
    }
}

/// One identified parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// Which parameter.
    pub id: ParamId,
    /// The plant's value (a simulated plant; `None` for logged data).
    pub truth: Option<f64>,
    /// Estimate.
    pub estimate: f64,
    /// Standard deviation σ̂ (5.4).
    pub sigma: f64,
    /// ς = σ̂ / |θ̂| (5.6).
    pub rel_error: f64,
}

impl Parameter {
    /// An estimate of `id` with σ̂ (ς computed).
    pub fn new(id: ParamId, truth: Option<f64>, estimate: f64, sigma: f64) -> Parameter {
        Parameter {
            id,
            truth,
            estimate,
            sigma,
            rel_error: sigma / estimate.abs(),
        }
    }
    /// The thesis name.
    pub fn name(&self) -> String {
        self.id.name()
    }
    /// The unit.
    pub fn unit(&self) -> &'static str {
        self.id.unit()
    }
}

/// JSON: `{name, dof, true, unit, estimate, sigma, rel_error}` (`dof` is the DoF name or `T1`..).
impl serde::Serialize for Parameter {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Parameter", 7)?;
        st.serialize_field("name", &self.id.name())?;
        st.serialize_field("dof", &self.id.subject())?;
        st.serialize_field("true", &self.truth)?;
        st.serialize_field("unit", self.id.unit())?;
        st.serialize_field("estimate", &self.estimate)?;
        st.serialize_field("sigma", &self.sigma)?;
        st.serialize_field("rel_error", &self.rel_error)?;
        st.end()
    }
}

/// The parameters of one DoF estimate in SNAME sign (X_u = −d_ξ, X_u̇ = −(m̂_ξ − m_RB,ξ)) beside
/// the plant's values.
pub fn parameters(plant: &Params, e: &DofEstimate) -> Vec<Parameter> {
    let d = e.dof;
    let i = d.index();
    let m_rb = plant.m_rb()[(i, i)];
    let m_true = plant.m()[(i, i)];
    let lin = &e.damping;
    vec![
        Parameter::new(
            ParamId::LinearDamping(d),
            Some(plant.linear_damping()[i]),
            -lin.theta[0],
            lin.sigma[0],
        ),
        Parameter::new(
            ParamId::QuadraticDamping(d),
            Some(plant.quadratic_damping()[i]),
            -lin.theta[1],
            lin.sigma[1],
        ),
        Parameter::new(
            ParamId::Inertia(d),
            Some(m_true),
            e.inertia.theta[0],
            e.inertia.sigma[0],
        ),
        Parameter::new(
            ParamId::AddedMass(d),
            Some(-(m_true - m_rb)),
            -(e.inertia.theta[0] - m_rb),
            e.inertia.sigma[0],
        ),
    ]
}

/// A vehicle file with `identified` parameters written over `base` (the a priori values of the
/// parameters not identified stay). Added mass from m̂_ξ: X_u̇ = −(m̂ − m_RB,ξξ) (5.15); a
/// thrust-curve parameter is the mean over the thrusters identified.
pub fn identified_vehicle(base: &Params, identified: &[Parameter]) -> tether_plant::VehicleFile {
    let mut vf = base.file().clone();
    let mut added = vf.added_mass_vector();
    let mut lin = vf.linear_damping_vector();
    let mut quad = vf.quadratic_damping_vector();
    let get = |id: ParamId| identified.iter().find(|p| p.id == id).map(|p| p.estimate);
    for d in Dof::ALL {
        let i = d.index();
        if let Some(v) = get(ParamId::LinearDamping(d)) {
            lin[i] = v;
        }
        if let Some(v) = get(ParamId::QuadraticDamping(d)) {
            quad[i] = v;
        }
        if let Some(m) = get(ParamId::Inertia(d)) {
            added[i] = -(m - base.m_rb()[(i, i)]);
        }
    }
    vf.set_hydrodynamics(&added, &lin, &quad);
    let mean = |of: fn(usize) -> ParamId| {
        let v: Vec<f64> = (0..THRUSTER_COUNT).filter_map(|j| get(of(j))).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    if let Some(k) = mean(ParamId::ThrustGain) {
        vf.thrust_curve.k_n = k;
    }
    if let Some(f) = mean(ParamId::ForwardMax) {
        vf.thrust_curve.max_forward_n = f;
    }
    if let Some(r) = mean(ParamId::ReverseMax) {
        vf.thrust_curve.max_reverse_n = r;
    }
    if let Some(d) = mean(ParamId::DeadZone) {
        vf.thrust_curve.dead_zone_us = d;
    }
    vf.name = format!("{} (identified)", base.name());
    vf
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_have_the_thesis_names_and_consistent_units() {
        assert_eq!(ParamId::LinearDamping(Dof::Surge).name(), "X_u");
        assert_eq!(ParamId::QuadraticDamping(Dof::Yaw).name(), "N_rr");
        assert_eq!(ParamId::Inertia(Dof::Heave).name(), "m_heave");
        assert_eq!(ParamId::AddedMass(Dof::Roll).name(), "K_pdot");
        assert_eq!(ParamId::DeadZone(7).name(), "dead_zone_T8");
        // Added inertia has the unit of the inertia it adds to.
        assert_eq!(ParamId::AddedMass(Dof::Roll).unit(), "kg·m²");
        assert_eq!(ParamId::Inertia(Dof::Roll).unit(), "kg·m²");
        assert_eq!(ParamId::AddedMass(Dof::Sway).unit(), "kg");
        assert_eq!(ParamId::ThrustGain(0).subject(), "T1");
        assert_eq!(ParamId::LinearDamping(Dof::Pitch).subject(), "pitch");
    }
}
