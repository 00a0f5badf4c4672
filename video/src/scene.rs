//! What the simulated camera looks at, and the camera itself: a textured seabed at a
//! configurable depth, a mooring block with its line, a pipe, the water's optics and the
//! vehicle's lights. Plain data: [`crate::render`] turns (pose, scene, camera) into a picture.

use nalgebra::{Matrix3, Vector3};

/// Water optics per colour channel (R, G, B), 1/m: light along a path of length r keeps
/// e^(−c·r) of itself (Beer–Lambert). Red goes first, as in any water.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Water {
    /// Beam attenuation c per channel, 1/m.
    pub attenuation_per_m: [f32; 3],
    /// Diffuse downwelling attenuation K_d, 1/m: daylight at depth z is e^(−K_d·z) of the
    /// surface's.
    pub downwelling_per_m: f32,
    /// Daylight at the surface on a white seabed, 0..1 per channel.
    pub daylight: [f32; 3],
    /// The colour of water seen to infinity (the backscatter veil), 0..1 per channel.
    pub veil: [f32; 3],
}

/// Coastal water, a few metres of visibility (a typical BlueROV2 site).
pub const COASTAL: Water = Water {
    attenuation_per_m: [0.60, 0.22, 0.28],
    downwelling_per_m: 0.12,
    daylight: [0.9, 1.0, 1.0],
    veil: [0.05, 0.32, 0.38],
};

/// An axis-aligned box in NED (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// Lower corner (min x, min y, min z), NED, m.
    pub min_ned_m: [f64; 3],
    /// Upper corner, NED, m.
    pub max_ned_m: [f64; 3],
    /// Albedo, 0..1 per channel.
    pub albedo: [f32; 3],
}

/// A straight cylinder between two points (NED, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// One end, NED, m.
    pub a_ned_m: [f64; 3],
    /// The other end, NED, m.
    pub b_ned_m: [f64; 3],
    /// Radius, m.
    pub radius_m: f64,
    /// Albedo, 0..1 per channel.
    pub albedo: [f32; 3],
}

/// The world the camera sees.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Depth of the flat seabed, m (NED z, positive down).
    pub seabed_depth_m: f64,
    /// The seabed's mean albedo (sand), 0..1 per channel; a procedural texture varies it.
    pub seabed_albedo: [f32; 3],
    /// Boxes on the seabed (a mooring block).
    pub blocks: Vec<Block>,
    /// Cylinders (a mooring line, a pipe).
    pub cylinders: Vec<Cylinder>,
    /// The water.
    pub water: Water,
    /// Nothing is drawn farther than this, m (the veil is all there is beyond).
    pub max_range_m: f64,
}

impl Scene {
    /// The default site: seabed at `seabed_depth_m`, a 1 × 1 × 0.6 m concrete mooring block
    /// 6 m north of the origin with its line rising to 2 m under the surface, and a 0.3 m pipe
    /// lying east–west 12 m north.
    pub fn site(seabed_depth_m: f64) -> Scene {
        let z = seabed_depth_m;
        Scene {
            seabed_depth_m: z,
            seabed_albedo: [0.75, 0.68, 0.52],
            blocks: vec![Block {
                min_ned_m: [5.5, -0.5, z - 0.6],
                max_ned_m: [6.5, 0.5, z],
                albedo: [0.55, 0.55, 0.55],
            }],
            cylinders: vec![
                Cylinder {
                    a_ned_m: [6.0, 0.0, z - 0.6],
                    b_ned_m: [6.0, 0.0, 2.0_f64.min(z - 0.6)],
                    radius_m: 0.03,
                    albedo: [0.9, 0.75, 0.2],
                },
                Cylinder {
                    a_ned_m: [12.0, -20.0, z - 0.3],
                    b_ned_m: [12.0, 20.0, z - 0.3],
                    radius_m: 0.3,
                    albedo: [0.35, 0.38, 0.40],
                },
            ],
            water: COASTAL,
            max_range_m: 25.0,
        }
    }
}

/// The camera: pinhole intrinsics, where it sits on the vehicle, its tilt and the lights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Picture width, px.
    pub width: u32,
    /// Picture height, px.
    pub height: u32,
    /// Focal length in pixels (square pixels), px.
    pub focal_px: f64,
    /// Position on the vehicle (BODY, m): the BlueROV2's camera looks out of the front dome.
    pub position_body_m: [f64; 3],
    /// Tilt of the camera mount, rad, SNAME sense (positive looks up); the BlueROV2's servo
    /// turns it ±45°.
    pub tilt_rad: f64,
    /// The vehicle's lights, 0 (off) … 1 (full).
    pub lights: f32,
}

/// The BlueROV2 mount's tilt range, rad (±45°).
pub const TILT_LIMIT_RAD: f64 = std::f64::consts::FRAC_PI_4;

impl Camera {
    /// A camera of `width` × `height` px with a horizontal field of view of `hfov_deg` in
    /// water, at the front of a BlueROV2, level, lights off.
    pub fn bluerov2(width: u32, height: u32, hfov_deg: f64) -> Camera {
        let focal_px = f64::from(width) / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        Camera {
            width,
            height,
            focal_px,
            position_body_m: [0.22, 0.0, 0.0],
            tilt_rad: 0.0,
            lights: 0.0,
        }
    }

    /// The ray through pixel centre (u, v) in the camera's frame (x along the optical axis,
    /// y right, z down), not normalised.
    pub fn ray_camera(&self, u: f64, v: f64) -> Vector3<f64> {
        let cx = f64::from(self.width) / 2.0;
        let cy = f64::from(self.height) / 2.0;
        Vector3::new(1.0, (u - cx) / self.focal_px, (v - cy) / self.focal_px)
    }

    /// BODY ← camera: the mount's tilt, a rotation about BODY y by `tilt_rad`.
    pub fn body_from_camera(&self) -> Matrix3<f64> {
        let (s, c) = self.tilt_rad.sin_cos();
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    }
}
