//! `tether review FILE --export-video OUT.mp4 [--segment N] [--camera NAME]`: a camera's
//! pictures (of one segment, or all) as a playable MP4.

use std::path::Path;

use anyhow::{Context, bail};
use tether_recordings::Review;
use tether_recordings::review::camera_pictures;
use tether_video::mp4_export::{Mp4Summary, Picture, write_mp4};

/// The camera to export: `name`, or the recording's only one.
pub fn pick_camera<'a>(r: &'a Review, name: Option<&str>) -> anyhow::Result<&'a str> {
    let names: Vec<&str> = r.cameras.iter().map(|c| c.name.as_str()).collect();
    match (name, names.as_slice()) {
        (_, []) => bail!("--export-video: {} has no camera", r.file),
        (None, [one]) => Ok(one),
        (None, _) => bail!(
            "--export-video: {} has cameras {}: pick one with --camera NAME",
            r.file,
            names.join(", ")
        ),
        (Some(n), _) => {
            names.iter().copied().find(|c| *c == n).with_context(|| {
                format!("--camera {n}: {} has cameras {}", r.file, names.join(", "))
            })
        }
    }
}

/// Writes the MP4 of `camera` over [from_s, to_s] of the recording at `file` to `out`.
pub fn export(
    file: &Path,
    camera: &str,
    from_s: f64,
    to_s: f64,
    out: &Path,
) -> anyhow::Result<Mp4Summary> {
    let pics = camera_pictures(file, camera, from_s, to_s)?;
    let pictures: Vec<Picture<'_>> = pics
        .iter()
        .map(|p| Picture {
            t_s: p.t_s,
            data: &p.data,
            keyframe: p.keyframe,
        })
        .collect();
    let w = std::io::BufWriter::new(
        std::fs::File::create(out).with_context(|| format!("creating {}", out.display()))?,
    );
    let summary = write_mp4(&pictures, w)
        .with_context(|| format!("--export-video {}: camera {camera}", out.display()))?;
    Ok(summary)
}
