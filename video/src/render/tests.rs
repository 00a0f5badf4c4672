use super::*;
use crate::scene::{Camera, Scene};

fn open_seabed(depth_m: f64) -> Scene {
    Scene {
        blocks: Vec::new(),
        cylinders: Vec::new(),
        ..Scene::site(depth_m)
    }
}

#[test]
fn pitched_30_deg_down_at_2_m_altitude_the_seabed_fills_the_rows_the_intrinsics_give() {
    // 10 m of visibility: the farthest seabed seen is 10 m away.
    let scene = Scene {
        max_range_m: 10.0,
        ..open_seabed(12.0)
    };
    let cam = Camera::bluerov2(1280, 720, 80.0);
    let pitch = -30f64.to_radians();
    let eta = [0.0, 0.0, 10.0, 0.0, pitch, 0.3];
    // The camera sits 0.22 m ahead of the centre: pitched down it is 0.11 m deeper.
    let cam_z = 10.0 + 0.22 * (-pitch).sin();
    let altitude = 12.0 - cam_z;
    // A row sees the seabed within range when its ray is more than asin(alt/R) below the
    // horizontal; the ray of row v is atan((v − cy)/f) below the optical axis, which is 30°
    // below the horizontal.
    let beta_min = (altitude / scene.max_range_m).asin();
    let cy = 360.0;
    let boundary = cy + cam.focal_px * (beta_min - 30f64.to_radians()).tan();
    let mut seabed_rows = 0;
    for v in 0..720 {
        let vc = f64::from(v) + 0.5;
        let hit = cast(&eta, &scene, &cam, 640.0, vc);
        let expect_seabed = vc > boundary;
        if (vc - boundary).abs() > 1.0 {
            assert_eq!(
                matches!(hit, Hit::Seabed(_)),
                expect_seabed,
                "row {v}: {hit:?}"
            );
        }
        if let Hit::Seabed(r) = hit {
            seabed_rows += 1;
            // The range is the altitude over the sine of the depression angle.
            let beta = 30f64.to_radians() + ((vc - cy) / cam.focal_px).atan();
            let along_axis = r * ((vc - cy) / cam.focal_px).atan().cos();
            assert!((r * beta.sin() - altitude).abs() < 1e-9, "row {v}: r {r}");
            assert!(along_axis > 0.0);
        }
    }
    // f = 640 / tan 40° = 762.7 px; asin(1.89/10) = 10.9°: the boundary is
    // 360 − 762.7·tan(30° − 10.9°) = 96 px from the top, so the seabed fills the lower 624 rows.
    assert!((boundary - 96.0).abs() < 1.0, "boundary {boundary}");
    assert!(
        (f64::from(seabed_rows) - (720.0 - boundary)).abs() <= 1.0,
        "{seabed_rows} rows"
    );
}

#[test]
fn level_the_seabed_starts_below_the_horizon_by_the_range_limit() {
    let scene = open_seabed(12.0);
    let cam = Camera::bluerov2(640, 360, 80.0);
    let eta = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0];
    // Level at 2 m altitude: the first row that sees the seabed is asin(2/25) = 4.59° below
    // the optical axis: v = 180 + f·tan(4.59°) = 180 + 381.4·0.0803 = 210.6.
    let f = cam.focal_px;
    let first = (0..360)
        .find(|&v| {
            matches!(
                cast(&eta, &scene, &cam, 320.0, f64::from(v) + 0.5),
                Hit::Seabed(_)
            )
        })
        .unwrap();
    let expected = 180.0 + f * (2.0f64 / 25.0).asin().tan();
    assert!(
        (f64::from(first) + 0.5 - expected).abs() <= 1.0,
        "first {first}, expected {expected}"
    );
    // Looking up, nothing but water.
    assert_eq!(cast(&eta, &scene, &cam, 320.0, 0.5), Hit::Water);
}

#[test]
fn the_mooring_block_is_seen_where_it_projects_and_the_tilt_moves_it() {
    // The block alone (no line, no pipe), so the centre column sees only it, water and sand.
    let scene = Scene {
        cylinders: Vec::new(),
        ..Scene::site(12.0)
    };
    let mut cam = Camera::bluerov2(640, 360, 80.0);
    // Facing north 1.5 m above the seabed; the camera is at x = 3.22, the block's far top
    // edge (x = 6.5, z = 11.4) 3.28 m ahead and 0.9 m down: row 180 + f·0.9/3.28 = 284.7.
    let eta = [3.0, 0.0, 10.5, 0.0, 0.0, 0.0];
    let first_block_row = |cam: &Camera| {
        (0..360)
            .find(|&v| {
                matches!(
                    cast(&eta, &scene, cam, 320.0, f64::from(v) + 0.5),
                    Hit::Block(0, _)
                )
            })
            .unwrap()
    };
    let edge = (0.9f64 / 3.28).atan();
    let expected = 180.0 + cam.focal_px * edge.tan();
    assert_eq!(
        first_block_row(&cam),
        285,
        "expected the edge at {expected:.1}"
    );
    // The face at x = 5.5 is hit head-on below it, 2.28 m away along the axis.
    match cast(&eta, &scene, &cam, 320.0, 359.5) {
        Hit::Block(0, r) => {
            assert!((r - 2.28 / ((179.5f64 / cam.focal_px).atan()).cos()).abs() < 1e-9)
        }
        other => panic!("{other:?}"),
    }
    // Tilted 20° down, the edge rises to 180 + f·tan(atan(0.9/3.28) − 20°) = 148.9.
    cam.tilt_rad = -20f64.to_radians();
    let expected = 180.0 + cam.focal_px * (edge - 20f64.to_radians()).tan();
    let top = first_block_row(&cam);
    assert!(
        (f64::from(top) + 0.5 - expected).abs() <= 1.0,
        "top {top}, expected {expected:.1}"
    );
}

#[test]
fn the_picture_brightens_below_the_horizon_as_the_vehicle_nears_the_seabed_with_lights() {
    let scene = open_seabed(20.0);
    let mut cam = Camera::bluerov2(320, 180, 80.0);
    cam.lights = 1.0;
    cam.tilt_rad = -30f64.to_radians();
    let lower = |z: f64, cam: &Camera| {
        render(&[0.0, 0.0, z, 0.0, 0.0, 0.0], &scene, cam).mean_luma(90..180)
    };
    // 10 m up the lower half is the veil of the water; 4 m up, the dim seabed at depth; 1 m
    // up, the seabed in the vehicle's lights.
    let (far, mid, near) = (lower(10.0, &cam), lower(16.0, &cam), lower(19.0, &cam));
    assert!(
        near > mid + 15.0 && near > far,
        "lower-half luma {far:.1} {mid:.1} {near:.1}"
    );
    // Lights off, close to the seabed is dark: the lights made the difference.
    cam.lights = 0.0;
    let dark = lower(19.0, &cam);
    assert!(near > dark + 30.0, "lights on {near:.1}, off {dark:.1}");
}

#[test]
fn rendering_is_a_pure_function_of_its_inputs() {
    let scene = Scene::site(12.0);
    let cam = Camera::bluerov2(160, 90, 80.0);
    let eta = [2.0, 1.0, 10.0, 0.05, -0.2, 0.4];
    let a = render(&eta, &scene, &cam);
    let mut b = Image::new(1, 1);
    render_into(&eta, &scene, &cam, &mut b);
    assert_eq!(a, b);
    let moved = render(&[2.0, 1.0, 10.5, 0.05, -0.2, 0.4], &scene, &cam);
    assert_ne!(a, moved);
}
