//! `--viz FILE.rrd`: a rerun recording of a registration (the `rerun` cargo feature; the SDK is
//! ≈ 400 crates, so the default build leaves it out). Open it with `rerun FILE.rrd`.
//!
//! Entities, all in the reference frame:
//! - `reference/points`, `reference/nodes`: the reference cloud and its node boxes (labels);
//! - `source/points`, `source/nodes`: the source map as it is (its own frame), placed beside the
//!   reference like the PNG's left panel;
//! - `matches`: a line per node match, green when right under ground truth, red when wrong,
//!   blue without it;
//! - `aligned/points`: the source cloud moved by the estimate onto the reference.

use std::path::Path;

use anyhow::{Context, Result};
use nalgebra::{Point3, Vector3};

use crate::scene::Scene;
use crate::viz::{
    DRAW_VOXEL_M, REFERENCE_RGB, SOURCE_RGB, VizInput, beside_offset, match_colours, moved,
};
use crate::voxel::voxel_downsample;

fn rgb(c: [u8; 3]) -> rerun::Color {
    rerun::Color::from_rgb(c[0], c[1], c[2])
}

fn xyz(p: &Point3<f32>) -> [f32; 3] {
    [p.x, p.y, p.z]
}

/// Logs `points` (the scene's thinned cloud) and `scene`'s node boxes under `root`, every point
/// moved by `place`.
fn log_scene(
    rec: &rerun::RecordingStream,
    root: &str,
    scene: &Scene,
    points: &[Point3<f32>],
    colour: [u8; 3],
    place: impl Fn(&Point3<f32>) -> Point3<f32>,
) -> Result<()> {
    rec.log(
        format!("{root}/points"),
        &rerun::Points3D::new(points.iter().map(|p| xyz(&place(p))))
            .with_colors([rgb(colour)])
            .with_radii([0.01]),
    )?;
    let half = |e: &Vector3<f32>| [e.x / 2.0, e.y / 2.0, e.z / 2.0];
    rec.log(
        format!("{root}/nodes"),
        &rerun::Boxes3D::from_centers_and_half_sizes(
            scene.nodes.iter().map(|n| xyz(&place(&n.center))),
            scene.nodes.iter().map(|n| half(&n.extent)),
        )
        .with_labels(scene.nodes.iter().map(|n| format!("{} {}", n.id, n.label)))
        .with_colors([rgb(colour)]),
    )?;
    Ok(())
}

/// Writes the recording of `input` to `path`.
pub fn write_rrd(path: &Path, input: &VizInput<'_>) -> Result<()> {
    let rec = rerun::RecordingStreamBuilder::new("sgreg")
        .save(path)
        .with_context(|| format!("opening {}", path.display()))?;
    let shift = beside_offset(input);
    let reference = voxel_downsample(&input.reference.points, DRAW_VOXEL_M);
    let source = voxel_downsample(&input.src.points, DRAW_VOXEL_M);
    log_scene(&rec, "reference", input.reference, &reference, REFERENCE_RGB, |p| *p)?;
    log_scene(&rec, "source", input.src, &source, SOURCE_RGB, |p| p + shift)?;
    let colours = match_colours(input);
    rec.log(
        "matches",
        &rerun::LineStrips3D::new(
            input.matches.iter().map(|m| [xyz(&m.ref_center), xyz(&(m.src_center + shift))]),
        )
        .with_colors(colours.iter().map(|c| rgb(*c))),
    )?;
    if let Some(t) = &input.estimate {
        rec.log(
            "aligned/points",
            &rerun::Points3D::new(source.iter().map(|p| xyz(&moved(t, p))))
                .with_colors([rgb(SOURCE_RGB)])
                .with_radii([0.01]),
        )?;
    }
    rec.flush_blocking().map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}
