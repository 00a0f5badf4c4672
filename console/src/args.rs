//! Argument helpers shared by subcommands: vehicle selection and comma-separated vectors.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tether_plant::Params;
use tether_plant::vehicle::load_vehicle_file;

/// `--vehicle FILE`: which vehicle to simulate or control.
#[derive(Debug, Clone, Args)]
pub struct VehicleArgs {
    /// Vehicle parameter file (TOML, see plant/vehicles/bluerov2_heavy.toml). Default: the
    /// embedded BlueROV2 Heavy with the thesis parameters.
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
}

impl VehicleArgs {
    /// Loads the selected vehicle.
    pub fn load(&self) -> anyhow::Result<Params> {
        match &self.vehicle {
            None => Ok(Params::bluerov2_heavy()),
            Some(path) => load_vehicle_file(path).context("loading --vehicle"),
        }
    }
}

/// Parses `N` comma-separated finite numbers, e.g. `1,0,-2.5`.
pub fn parse_fixed<const N: usize>(text: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated numbers, got {}",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (i, (slot, p)) in out.iter_mut().zip(&parts).enumerate() {
        let v: f64 = p
            .parse()
            .map_err(|_| format!("item {} ({p:?}) is not a number", i + 1))?;
        if !v.is_finite() {
            return Err(format!("item {} ({p}) is not finite", i + 1));
        }
        *slot = v;
    }
    Ok(out)
}

/// `parse_fixed::<3>` for clap.
pub fn parse3(text: &str) -> Result<[f64; 3], String> {
    parse_fixed::<3>(text)
}

/// The largest water current tether takes, per NED axis, m/s: beyond any the BlueROV2 Heavy
/// meets (strong tidal streams are 2–3 m/s; the vehicle holds at most ≈ 1.2 m/s, the thesis
/// sweep's limit) and where the thesis model's damping is extrapolated far past its data.
pub const MAX_CURRENT_M_S: f64 = 3.0;

/// A NED current `cx,cy,cz` (m/s) for clap: three finite numbers, each within
/// ±[`MAX_CURRENT_M_S`].
pub fn parse_current(text: &str) -> Result<[f64; 3], String> {
    let c = parse_fixed::<3>(text)?;
    match c.iter().position(|x| x.abs() > MAX_CURRENT_M_S) {
        Some(i) => Err(format!(
            "component {} ({} m/s) is outside ±{MAX_CURRENT_M_S} m/s: no ROV meets such water (strong \
             tidal streams are 2–3 m/s; the BlueROV2 Heavy holds ≈ 1.2 m/s at most)",
            i + 1,
            c[i]
        )),
        None => Ok(c),
    }
}

/// The farthest a pose given on the command line may be from the origin horizontally, m.
pub const MAX_HORIZONTAL_M: f64 = 10_000.0;

/// The deepest a pose given on the command line may be, m (NED z): the depth of the seabed's
/// bound, below any ROV's rating.
pub const MAX_DEPTH_M: f64 = 6000.0;

/// How far above the surface a pose may start, m (NED z > −10: the plant models the vehicle
/// falling back into the water).
pub const MAX_HEIGHT_M: f64 = 10.0;

/// `flag`'s pose η = [x y z φ θ ψ] (NED, m and rad): x and y within ±[`MAX_HORIZONTAL_M`], z in
/// [−[`MAX_HEIGHT_M`], [`MAX_DEPTH_M`]], each angle within ±2π.
pub fn check_pose(flag: &str, eta: &[f64; 6]) -> anyhow::Result<()> {
    match pose_problem(eta, false) {
        Some(why) => anyhow::bail!("{flag}: {why}"),
        None => Ok(()),
    }
}

/// Why `eta` is not a pose [`check_pose`] takes, or `None`; `degrees`: its angles are in
/// degrees (a mission's `*_deg` keys), and the bound is said in degrees.
pub fn pose_problem(eta: &[f64; 6], degrees: bool) -> Option<String> {
    let names = ["x", "y", "z", "φ", "θ", "ψ"];
    let turn = if degrees {
        360.0
    } else {
        std::f64::consts::TAU
    };
    for (i, (v, name)) in eta.iter().zip(names).enumerate() {
        let (lo, hi, unit) = match i {
            0 | 1 => (-MAX_HORIZONTAL_M, MAX_HORIZONTAL_M, "m"),
            2 => (-MAX_HEIGHT_M, MAX_DEPTH_M, "m (NED z, depth)"),
            _ if degrees => (-turn, turn, "°"),
            _ => (-turn, turn, "rad"),
        };
        if !(lo..=hi).contains(v) {
            return Some(format!("{name} = {v} is outside [{lo}, {hi}] {unit}"));
        }
    }
    None
}

/// The fastest a velocity given on the command line may be: 10 m/s and 10 rad/s per
/// component (the BlueROV2 Heavy's top speed is ≈ 1.5 m/s).
pub const MAX_NU: f64 = 10.0;

/// `flag`'s velocity ν = [u v w p q r] (BODY, m/s and rad/s): each within ±[`MAX_NU`].
pub fn check_velocity(flag: &str, nu: &[f64; 6]) -> anyhow::Result<()> {
    let names = ["u", "v", "w", "p", "q", "r"];
    for (i, (v, name)) in nu.iter().zip(names).enumerate() {
        if v.abs() > MAX_NU {
            let unit = if i < 3 { "m/s" } else { "rad/s" };
            anyhow::bail!("{flag}: {name} = {v} is outside ±{MAX_NU} {unit}");
        }
    }
    Ok(())
}

/// `parse_fixed::<6>` for clap.
pub fn parse6(text: &str) -> Result<[f64; 6], String> {
    parse_fixed::<6>(text)
}

/// `parse_fixed::<8>` for clap.
pub fn parse8(text: &str) -> Result<[f64; 8], String> {
    parse_fixed::<8>(text)
}

/// Formats numbers with a fixed precision, right-aligned in `width`.
pub fn row(values: &[f64], width: usize, precision: usize) -> String {
    values
        .iter()
        .map(|v| format!("{v:>width$.precision$}"))
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_fixed_reports_count_and_bad_item() {
        assert_eq!(parse3("1, -2,3.5"), Ok([1.0, -2.0, 3.5]));
        assert_eq!(
            parse3("1,2").unwrap_err(),
            "expected 3 comma-separated numbers, got 2"
        );
        assert_eq!(
            parse3("1,x,3").unwrap_err(),
            "item 2 (\"x\") is not a number"
        );
        assert_eq!(parse3("1,inf,3").unwrap_err(), "item 2 (inf) is not finite");
        assert_eq!(parse_current("0.5,-3,0"), Ok([0.5, -3.0, 0.0]));
        assert!(
            parse_current("100,0,0")
                .unwrap_err()
                .starts_with("component 1 (100 m/s) is outside ±3 m/s")
        );
    }

    #[test]
    fn poses_outside_the_water_column_are_named() {
        assert_eq!(pose_problem(&[0.0, 0.0, 10.0, 0.0, 0.0, 3.0], false), None);
        assert_eq!(
            pose_problem(&[0.0, 0.0, 7000.0, 0.0, 0.0, 0.0], false).as_deref(),
            Some("z = 7000 is outside [-10, 6000] m (NED z, depth)")
        );
        assert_eq!(
            pose_problem(&[0.0, 0.0, 1.0, 0.0, 0.0, 400.0], true).as_deref(),
            Some("ψ = 400 is outside [-360, 360] °")
        );
        assert!(pose_problem(&[f64::NAN, 0.0, 1.0, 0.0, 0.0, 0.0], false).is_some());
        let e = check_pose("--eta0", &[0.0, 2e4, 1.0, 0.0, 0.0, 0.0]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--eta0: y = 20000 is outside [-10000, 10000] m"
        );
        assert!(check_velocity("--nu", &[0.0, 0.0, 11.0, 0.0, 0.0, 0.0]).is_err());
    }
}
