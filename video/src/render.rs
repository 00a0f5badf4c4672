//! The simulated forward camera: a pure function of (pose, scene, camera) → picture, traced one
//! ray a pixel.
//!
//! A pixel's ray from the camera (at `Camera::position_body_m` on the vehicle, tilted by its
//! mount) meets the nearest of the seabed plane, the blocks and the cylinders within
//! `Scene::max_range_m`. What it sees at range r (per colour channel):
//!
//! ```text
//! I = J·e^(−c·r) + V·(1 − e^(−c·r))                          (attenuation, backscatter veil)
//! J = ρ·( E_d·e^(−K_d·z_p)·(0.3 + 0.7·max(0, −n_z))           (daylight from above at depth z_p)
//!       + 6·L·s(θ)·max(0, −n·d)·e^(−c·r) / (r² + 0.25) )      (the vehicle's lights, out and back)
//! V = veil·e^(−K_d·z_cam) + 0.04·L                            (the lights light the water too)
//! ```
//!
//! with ρ the albedo (the seabed's varies with a procedural sand texture), n the surface
//! normal (NED, so n_z = −1 faces up), d the ray's unit direction, L the lights' level and s(θ)
//! their beam (full on the optical axis of the vehicle, none beyond 60°). Then gamma 2.2 to
//! 8-bit RGB. e^(−c·r) comes from a table at 1 cm steps (exact to 0.6 % at c = 0.6 /m).

use nalgebra::{Rotation3, Vector3};

use crate::scene::{Camera, Scene};

/// An 8-bit RGB picture, row-major.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Image {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// 3 bytes a pixel.
    pub rgb: Vec<u8>,
}

impl Image {
    /// A black picture.
    pub fn new(width: u32, height: u32) -> Image {
        Image {
            width,
            height,
            rgb: vec![0; width as usize * height as usize * 3],
        }
    }

    /// Mean luma (BT.601, 0..255) over rows `rows` (all columns).
    pub fn mean_luma(&self, rows: std::ops::Range<u32>) -> f64 {
        let w = self.width as usize;
        let (mut sum, mut n) = (0.0, 0usize);
        for y in rows {
            let row = &self.rgb[y as usize * w * 3..(y as usize + 1) * w * 3];
            for p in row.chunks_exact(3) {
                sum += 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]);
                n += 1;
            }
        }
        if n == 0 { 0.0 } else { sum / n as f64 }
    }
}

/// What a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hit {
    /// Nothing within range: open water.
    Water,
    /// The seabed at this range, m.
    Seabed(f64),
    /// Block `k` of the scene at this range, m.
    Block(usize, f64),
    /// Cylinder `k` at this range, m.
    Cylinder(usize, f64),
}

impl Hit {
    /// The range to what was hit, m (None: water).
    pub fn range_m(self) -> Option<f64> {
        match self {
            Hit::Water => None,
            Hit::Seabed(r) | Hit::Block(_, r) | Hit::Cylinder(_, r) => Some(r),
        }
    }
}

/// The camera's centre and orientation in NED for the vehicle at `eta` = [x y z φ θ ψ].
fn camera_frame(eta: &[f64; 6], cam: &Camera) -> (Vector3<f64>, nalgebra::Matrix3<f64>) {
    let ned_from_body = Rotation3::from_euler_angles(eta[3], eta[4], eta[5]).into_inner();
    let p =
        Vector3::new(eta[0], eta[1], eta[2]) + ned_from_body * Vector3::from(cam.position_body_m);
    (p, ned_from_body * cam.body_from_camera())
}

fn slab(o: f64, d: f64, lo: f64, hi: f64) -> (f64, f64) {
    if d.abs() < 1e-12 {
        if o < lo || o > hi {
            (f64::INFINITY, f64::NEG_INFINITY)
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        }
    } else {
        let (a, b) = ((lo - o) / d, (hi - o) / d);
        if a < b { (a, b) } else { (b, a) }
    }
}

/// A cylinder with what every ray from one origin shares worked out once: its axis a + s·w
/// (unit w, 0 ≤ s ≤ len), the origin's offset from the axis perpendicular to it (m0) and
/// |m0|² − r².
struct PreparedCylinder {
    a: Vector3<f64>,
    w: Vector3<f64>,
    len: f64,
    m0: Vector3<f64>,
    qc: f64,
}

/// The scene's cylinders prepared for rays from `o`.
fn prepare(o: &Vector3<f64>, scene: &Scene) -> Vec<PreparedCylinder> {
    scene
        .cylinders
        .iter()
        .filter_map(|c| {
            let a = Vector3::from(c.a_ned_m);
            let axis = Vector3::from(c.b_ned_m) - a;
            let len = axis.norm();
            (len > 1e-9).then(|| {
                let w = axis / len;
                let oc = o - a;
                let m0 = oc - w * oc.dot(&w);
                PreparedCylinder {
                    a,
                    w,
                    len,
                    m0,
                    qc: m0.dot(&m0) - c.radius_m * c.radius_m,
                }
            })
        })
        .collect()
}

/// The nearest hit along the unit ray o + t·d (NED), its normal.
fn trace(
    o: &Vector3<f64>,
    d: &Vector3<f64>,
    scene: &Scene,
    cylinders: &[PreparedCylinder],
) -> (Hit, Vector3<f64>) {
    let mut best = (Hit::Water, Vector3::zeros());
    let mut t_best = scene.max_range_m;
    if d.z > 1e-9 {
        let t = (scene.seabed_depth_m - o.z) / d.z;
        if t > 0.0 && t < t_best {
            t_best = t;
            best = (Hit::Seabed(t), Vector3::new(0.0, 0.0, -1.0));
        }
    }
    for (k, b) in scene.blocks.iter().enumerate() {
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut axis = 0;
        for i in 0..3 {
            let (a, c) = slab(o[i], d[i], b.min_ned_m[i], b.max_ned_m[i]);
            if a > t0 {
                t0 = a;
                axis = i;
            }
            t1 = t1.min(c);
        }
        if t0 <= t1 && t0 > 0.0 && t0 < t_best {
            t_best = t0;
            let mut n = Vector3::zeros();
            n[axis] = -d[axis].signum();
            best = (Hit::Block(k, t0), n);
        }
    }
    for (k, c) in cylinders.iter().enumerate() {
        // Perpendicular to the axis: |m0 + t·e|² = r², e = d − w(d·w).
        let e = d - c.w * d.dot(&c.w);
        let qa = e.dot(&e);
        if qa < 1e-12 {
            continue;
        }
        let qb = 2.0 * c.m0.dot(&e);
        let disc = qb * qb - 4.0 * qa * c.qc;
        if disc < 0.0 {
            continue;
        }
        let t = (-qb - disc.sqrt()) / (2.0 * qa);
        if t <= 0.0 || t >= t_best {
            continue;
        }
        let along = (o + d * t - c.a).dot(&c.w);
        if (0.0..=c.len).contains(&along) {
            t_best = t;
            best = (Hit::Cylinder(k, t), (c.m0 + e * t).normalize());
        }
    }
    best
}

/// What the ray through pixel (u, v) meets, for the vehicle at `eta`.
pub fn cast(eta: &[f64; 6], scene: &Scene, cam: &Camera, u: f64, v: f64) -> Hit {
    let (o, r) = camera_frame(eta, cam);
    let d = (r * cam.ray_camera(u, v)).normalize();
    trace(&o, &d, scene, &prepare(&o, scene)).0
}

/// Hash noise in 0..1 at lattice point (i, j) (a 32-bit integer hash: fast, and periodic
/// only every 2³² cells).
fn lattice(i: i32, j: i32) -> f32 {
    let mut h = (i as u32).wrapping_mul(0x8da6_b343) ^ (j as u32).wrapping_mul(0xd816_3841);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h & 0xffff) as f32 * (1.0 / 65535.0)
}

/// Bilinear value noise at (x, y) with cells of `1/inv_cell` m.
fn value_noise(x: f32, y: f32, inv_cell: f32) -> f32 {
    let (fx, fy) = (x * inv_cell, y * inv_cell);
    let (ix, iy) = (fx.floor(), fy.floor());
    let (i, j) = (ix as i32, iy as i32);
    let (tx, ty) = (fx - ix, fy - iy);
    let a = lattice(i, j) + (lattice(i + 1, j) - lattice(i, j)) * tx;
    let b = lattice(i, j + 1) + (lattice(i + 1, j + 1) - lattice(i, j + 1)) * tx;
    a + (b - a) * ty
}

/// A smooth periodic wave in −1..1 of phase `p` (cycles): a parabola per half cycle, within
/// 6 % of a sine and an order of magnitude cheaper.
fn wave(p: f32) -> f32 {
    let f = p - p.floor();
    let t = 2.0 * f - 1.0; // −1..1 over a cycle
    4.0 * t * (1.0 - t.abs())
}

/// The sand's brightness factor at (x, y) NED: coarse patches, fine grain and ripples.
fn sand(x: f64, y: f64) -> f32 {
    // Metres from the origin in f32: a centimetre's resolution out to 100 km.
    let (x, y) = (x as f32, y as f32);
    let ripple = wave((x * 0.9 + y * 0.35) * (1.0 / 0.4));
    0.62 + 0.25 * value_noise(x, y, 1.0 / 2.5)
        + 0.13 * value_noise(x, y, 1.0 / 0.15)
        + 0.06 * ripple
}

/// e^(−c·r) per channel, tabulated at 1 cm.
struct Transmission {
    table: Vec<[f32; 3]>,
}

const TABLE_STEP_M: f64 = 0.01;
/// The lights' strength at full level: a white surface 1 m ahead on the beam's axis is lit
/// 6× brighter than by the surface's daylight.
const LIGHT_POWER: f32 = 6.0;

impl Transmission {
    fn new(scene: &Scene) -> Transmission {
        let n = (scene.max_range_m / TABLE_STEP_M).ceil() as usize + 2;
        let c = scene.water.attenuation_per_m;
        let table = (0..n)
            .map(|i| {
                let r = i as f32 * TABLE_STEP_M as f32;
                [(-c[0] * r).exp(), (-c[1] * r).exp(), (-c[2] * r).exp()]
            })
            .collect();
        Transmission { table }
    }

    fn at(&self, r: f64) -> [f32; 3] {
        let i = ((r / TABLE_STEP_M) as usize).min(self.table.len() - 1);
        self.table[i]
    }
}

fn gamma_table() -> [u8; 1024] {
    let mut t = [0u8; 1024];
    for (i, v) in t.iter_mut().enumerate() {
        *v = ((i as f32 / 1023.0).powf(1.0 / 2.2) * 255.0).round() as u8;
    }
    t
}

/// What every pixel of one picture shares.
struct Frame<'a> {
    scene: &'a Scene,
    cylinders: Vec<PreparedCylinder>,
    cam: &'a Camera,
    o: Vector3<f64>,
    r: nalgebra::Matrix3<f64>,
    forward: Vector3<f64>,
    trans: Transmission,
    veil: [f32; 3],
    lights: f32,
}

/// Which surface a pixel shows (for the upsampling's edges): 0 water, 1 seabed, 2 + k block k,
/// 1000 + k cylinder k.
fn surface_id(hit: Hit) -> u32 {
    match hit {
        Hit::Water => 0,
        Hit::Seabed(_) => 1,
        Hit::Block(k, _) => 2 + k as u32,
        Hit::Cylinder(k, _) => 1000 + k as u32,
    }
}

impl Frame<'_> {
    /// The linear colour of pixel (u, v) (pixel centres at +0.5) and the surface it shows.
    fn shade(&self, u: f64, v: f64) -> ([f32; 3], u32) {
        let d = (self.r * self.cam.ray_camera(u, v)).normalize();
        let (hit, n) = trace(&self.o, &d, self.scene, &self.cylinders);
        let water = &self.scene.water;
        let colour = match hit.range_m() {
            None => {
                // Open water: brighter looking up toward the daylight.
                let up = (-d.z).max(0.0) as f32;
                std::array::from_fn(|i| self.veil[i] * (0.8 + 0.9 * up))
            }
            Some(range) => {
                let p = self.o + d * range;
                let albedo = match hit {
                    Hit::Seabed(_) => {
                        let s = sand(p.x, p.y);
                        self.scene.seabed_albedo.map(|a| a * s)
                    }
                    Hit::Block(k, _) => self.scene.blocks[k].albedo,
                    Hit::Cylinder(k, _) => self.scene.cylinders[k].albedo,
                    Hit::Water => [0.0; 3],
                };
                let day = (-water.downwelling_per_m * p.z.max(0.0) as f32).exp()
                    * (0.3 + 0.7 * (-n.z).max(0.0) as f32);
                let t = self.trans.at(range);
                let beam = ((d.dot(&self.forward) - 0.5) / 0.5).clamp(0.0, 1.0) as f32;
                let lit = self.lights * LIGHT_POWER * beam * (-n.dot(&d)).max(0.0) as f32
                    / (range * range + 0.25) as f32;
                std::array::from_fn(|i| {
                    let j = albedo[i] * (water.daylight[i] * day + lit * t[i]);
                    j * t[i] + self.veil[i] * (1.0 - t[i])
                })
            }
        };
        (colour, surface_id(hit))
    }
}

/// Rows `rows` of `out` (3 bytes a pixel, `w` wide) from the coarse samples (every other pixel
/// of every other row): where the four samples around a pixel show the same surface it is
/// interpolated between them, elsewhere (edges) traced itself.
fn fill_rows(
    f: &Frame<'_>,
    samples: &[([f32; 3], u32)],
    sw: usize,
    rows: std::ops::Range<usize>,
    out: &mut [u8],
    gamma: &[u8; 1024],
) {
    let w = f.cam.width as usize;
    for (row_k, y) in rows.enumerate() {
        let (sy, fy) = (y / 2, if y % 2 == 1 { 0.5f32 } else { 0.0 });
        for x in 0..w {
            let (sx, fx) = (x / 2, if x % 2 == 1 { 0.5f32 } else { 0.0 });
            let at = |dx: usize, dy: usize| &samples[(sy + dy) * sw + sx + dx];
            let a = at(0, 0);
            let colour = if fx == 0.0 && fy == 0.0 {
                a.0
            } else {
                let (b, c, d) = (at(1, 0), at(0, 1), at(1, 1));
                if a.1 == b.1 && a.1 == c.1 && a.1 == d.1 {
                    std::array::from_fn(|i| {
                        let top = a.0[i] + (b.0[i] - a.0[i]) * fx;
                        let bottom = c.0[i] + (d.0[i] - c.0[i]) * fx;
                        top + (bottom - top) * fy
                    })
                } else {
                    f.shade(x as f64 + 0.5, y as f64 + 0.5).0
                }
            };
            let px = &mut out[(row_k * w + x) * 3..(row_k * w + x) * 3 + 3];
            for i in 0..3 {
                px[i] = gamma[(colour[i].clamp(0.0, 1.0) * 1023.0) as usize];
            }
        }
    }
}

/// Renders the camera's picture for the vehicle at `eta` into `img` (resized if needed).
///
/// Rays are traced at every other pixel of every other row; the pixels between are
/// interpolated where their four neighbours show one surface and traced where they do not
/// (so edges stay sharp and [`cast`]'s geometry holds at every pixel), on two threads.
pub fn render_into(eta: &[f64; 6], scene: &Scene, cam: &Camera, img: &mut Image) {
    let (w, h) = (cam.width as usize, cam.height as usize);
    if img.width != cam.width || img.height != cam.height {
        *img = Image::new(cam.width, cam.height);
    }
    let (o, r) = camera_frame(eta, cam);
    let water = &scene.water;
    let day_cam = (-water.downwelling_per_m * o.z.max(0.0) as f32).exp();
    let lights = cam.lights.clamp(0.0, 1.0);
    let f = Frame {
        scene,
        cylinders: prepare(&o, scene),
        cam,
        o,
        r,
        forward: Rotation3::from_euler_angles(eta[3], eta[4], eta[5]) * Vector3::x(),
        trans: Transmission::new(scene),
        veil: std::array::from_fn(|i| water.veil[i] * day_cam + 0.04 * lights),
        lights,
    };
    let gamma = gamma_table();
    // Samples at even pixels, one extra column and row so every pixel has four around it.
    let (sw, sh) = (w / 2 + 2, h / 2 + 2);
    let mut samples = vec![([0f32; 3], 0u32); sw * sh];
    let half = sh / 2;
    let (top, bottom) = samples.split_at_mut(half * sw);
    let sample_rows = |rows: &mut [([f32; 3], u32)], first: usize| {
        for (k, s) in rows.iter_mut().enumerate() {
            let (sx, sy) = (k % sw, first + k / sw);
            let (x, y) = ((2 * sx).min(w - 1), (2 * sy).min(h - 1));
            *s = f.shade(x as f64 + 0.5, y as f64 + 0.5);
        }
    };
    std::thread::scope(|sc| {
        sc.spawn(|| sample_rows(top, 0));
        sample_rows(bottom, half);
    });
    let mid = h / 2;
    let (upper, lower) = img.rgb.split_at_mut(mid * w * 3);
    std::thread::scope(|sc| {
        sc.spawn(|| fill_rows(&f, &samples, sw, 0..mid, upper, &gamma));
        fill_rows(&f, &samples, sw, mid..h, lower, &gamma);
    });
}

/// [`render_into`] a new picture.
pub fn render(eta: &[f64; 6], scene: &Scene, cam: &Camera) -> Image {
    let mut img = Image::new(cam.width, cam.height);
    render_into(eta, scene, cam, &mut img);
    img
}

#[cfg(test)]
mod tests;
