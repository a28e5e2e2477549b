//! `sgreg register --viz FILE`: pictures of a registration a person would rather look at than
//! read. The format follows the file's extension:
//! - `.png`: a top-down plot (plotters) with two panels: both maps side by side with their node
//!   matches, and the source map moved by the estimate onto the reference;
//! - `.ply`: binary little-endian PLY of both clouds in the reference frame after alignment
//!   (reference blue, source orange), for any point-cloud viewer;
//! - `.rrd`: a rerun recording (clouds, node boxes, match lines, the aligned source) with the
//!   `rerun` cargo feature (`crate::viz_rrd`).
//!
//! Match lines are green when ground truth says the match is right (node IoU ≥ 0.3, the
//! metrics' rule), red when wrong, blue without ground truth.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result, bail};
use nalgebra::Point3;

use crate::metrics::{IOU_THRESHOLD, NodeOverlap, Transform64};
use crate::pipeline::NodeMatch;
use crate::scene::Scene;
use crate::voxel::voxel_downsample;

/// Points are thinned to this voxel before drawing, metres.
pub(crate) const DRAW_VOXEL_M: f32 = 0.05;
/// Colours: reference, source, right / wrong / unknown match.
pub(crate) const REFERENCE_RGB: [u8; 3] = [52, 101, 164];
pub(crate) const SOURCE_RGB: [u8; 3] = [230, 126, 34];
const RIGHT_RGB: [u8; 3] = [46, 160, 67];
const WRONG_RGB: [u8; 3] = [204, 36, 29];
const UNKNOWN_RGB: [u8; 3] = [90, 90, 200];

/// What to draw.
pub struct VizInput<'a> {
    /// The map that moves.
    pub src: &'a Scene,
    /// The fixed map.
    pub reference: &'a Scene,
    /// Node matches (centers in their own frames).
    pub matches: &'a [NodeMatch],
    /// The estimate `T_ref_src`, when there is one.
    pub estimate: Option<Transform64>,
    /// Ground truth `T_ref_src`, when known.
    pub truth: Option<&'a Transform64>,
}

/// Writes `input` to `path` in the format its extension names (`png` or `ply`).
pub fn write(path: &Path, input: &VizInput<'_>) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("png") => write_png(path, input),
        Some("ply") => write_ply(path, input),
        #[cfg(feature = "rerun")]
        Some("rrd") => crate::viz_rrd::write_rrd(path, input),
        #[cfg(not(feature = "rerun"))]
        Some("rrd") => bail!(
            "{}: this sgreg was built without rerun recordings; rebuild with \
             `cargo build --release -p sgreg-host --features rerun`, or write a .png or .ply",
            path.display()
        ),
        _ => bail!("{}: --viz writes .png, .ply or .rrd files", path.display()),
    }
    .with_context(|| format!("writing {}", path.display()))
}

/// Truth colour of each match: right, wrong, or unknown without ground truth.
pub(crate) fn match_colours(input: &VizInput<'_>) -> Vec<[u8; 3]> {
    let Some(truth) = input.truth else {
        return vec![UNKNOWN_RGB; input.matches.len()];
    };
    let overlap = NodeOverlap::compute(input.src, input.reference, truth);
    let right = |m: &NodeMatch| overlap.of(m.src_id, m.ref_id) >= IOU_THRESHOLD;
    input.matches.iter().map(|m| if right(m) { RIGHT_RGB } else { WRONG_RGB }).collect()
}

pub(crate) fn moved(t: &Transform64, p: &Point3<f32>) -> Point3<f32> {
    (t * p.cast::<f64>()).cast::<f32>()
}

/// `[min, max]` of x and y over `points`, padded by 0.5 m.
fn bounds<'a>(points: impl Iterator<Item = &'a Point3<f32>>) -> [[f32; 2]; 2] {
    let mut b = [[f32::INFINITY, f32::NEG_INFINITY]; 2];
    for p in points {
        for (axis, v) in [p.x, p.y].into_iter().enumerate() {
            b[axis][0] = b[axis][0].min(v);
            b[axis][1] = b[axis][1].max(v);
        }
    }
    if !b[0][0].is_finite() {
        return [[-1.0, 1.0], [-1.0, 1.0]];
    }
    b.map(|[lo, hi]| [lo - 0.5, hi + 0.5])
}

/// The shift that places the source map (as it is) 1 m to the right of the reference in x.
pub(crate) fn beside_offset(input: &VizInput<'_>) -> nalgebra::Vector3<f32> {
    let [ref_x, _] = bounds(input.reference.points.iter());
    let [src_x, _] = bounds(input.src.points.iter());
    nalgebra::Vector3::new(ref_x[1] - src_x[0] + 1.0, 0.0, 0.0)
}

fn write_png(path: &Path, input: &VizInput<'_>) -> Result<()> {
    use plotters::prelude::*;
    let text = crate::model::train::register_font();
    let reference = voxel_downsample(&input.reference.points, DRAW_VOXEL_M);
    let source = voxel_downsample(&input.src.points, DRAW_VOXEL_M);
    let colours = match_colours(input);
    let root = BitMapBackend::new(path, (1600, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(800);
    let rgb = |c: [u8; 3]| RGBColor(c[0], c[1], c[2]);

    // Left: the source map placed to the right of the reference, 1 m apart, as it is.
    let shift = beside_offset(input);
    let placed: Vec<Point3<f32>> = source.iter().map(|p| p + shift).collect();
    let [x, y] = bounds(reference.iter().chain(&placed));
    let mut builder = ChartBuilder::on(&left);
    builder.margin(12);
    if text {
        builder.caption("node matches (reference | source)", ("sans-serif", 20));
    }
    let mut chart = builder.build_cartesian_2d(x[0]..x[1], y[0]..y[1])?;
    let dots = |pts: &[Point3<f32>], c: [u8; 3]| {
        pts.iter().map(move |p| Circle::new((p.x, p.y), 1, rgb(c).mix(0.5).filled())).collect()
    };
    let ref_dots: Vec<Circle<(f32, f32), i32>> = dots(&reference, REFERENCE_RGB);
    let src_dots: Vec<Circle<(f32, f32), i32>> = dots(&placed, SOURCE_RGB);
    chart.draw_series(ref_dots)?;
    chart.draw_series(src_dots)?;
    for (m, c) in input.matches.iter().zip(&colours) {
        let a = m.ref_center;
        let b = m.src_center + shift;
        chart.draw_series(LineSeries::new([(a.x, a.y), (b.x, b.y)], rgb(*c).stroke_width(2)))?;
    }

    // Right: the source moved by the estimate onto the reference.
    let mut builder = ChartBuilder::on(&right);
    builder.margin(12);
    let caption = if input.estimate.is_some() {
        "aligned: reference (blue), source moved by the estimate (orange)"
    } else {
        "no estimate: reference (blue) and source (orange) as they are"
    };
    if text {
        builder.caption(caption, ("sans-serif", 20));
    }
    let aligned: Vec<Point3<f32>> = match &input.estimate {
        Some(t) => source.iter().map(|p| moved(t, p)).collect(),
        None => source.clone(),
    };
    let [x, y] = bounds(reference.iter().chain(&aligned));
    let mut chart = builder.build_cartesian_2d(x[0]..x[1], y[0]..y[1])?;
    let ref_dots: Vec<Circle<(f32, f32), i32>> = dots(&reference, REFERENCE_RGB);
    let src_dots: Vec<Circle<(f32, f32), i32>> = dots(&aligned, SOURCE_RGB);
    chart.draw_series(ref_dots)?;
    chart.draw_series(src_dots)?;
    root.present()?;
    Ok(())
}

/// Binary PLY (x, y, z f32; red, green, blue u8) of the reference cloud and the source cloud
/// moved by the estimate (as it is without one).
fn write_ply(path: &Path, input: &VizInput<'_>) -> Result<()> {
    let reference = voxel_downsample(&input.reference.points, DRAW_VOXEL_M);
    let source: Vec<Point3<f32>> = voxel_downsample(&input.src.points, DRAW_VOXEL_M)
        .iter()
        .map(|p| input.estimate.as_ref().map_or(*p, |t| moved(t, p)))
        .collect();
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\ncomment sgreg registration: reference blue, \
         source orange (moved by the estimate)\nelement vertex {}\nproperty float x\n\
         property float y\nproperty float z\nproperty uchar red\nproperty uchar green\n\
         property uchar blue\nend_header\n",
        reference.len() + source.len()
    )?;
    for (points, rgb) in [(&reference, REFERENCE_RGB), (&source, SOURCE_RGB)] {
        for p in points {
            for v in [p.x, p.y, p.z] {
                out.write_all(&v.to_le_bytes())?;
            }
            out.write_all(&rgb)?;
        }
    }
    out.flush()?;
    Ok(())
}
