//! The weights' `GTAB` section: the triplet projection's geometric term at the core's grid
//! (`sgreg_core::encode::geometry`), computed by the core's own exact path so the table and
//! the device agree on every grid point.

use anyhow::{Context, Result};
use sgreg_core::encode::QKV;
use sgreg_core::encode::geometry::{
    COS_ENTRIES, DISTANCE_ENTRIES, DISTANCE_STEP_M, exact_term, row_scalar,
};
use sgreg_weights::write::{GeometryTableData, with_geometry};
use sgreg_weights::{GeometryBlock, Model};

/// The table of `model` at the core's grid.
pub fn geometry_table(model: &Model<'_>) -> Result<GeometryTableData> {
    let channels = 3 * QKV;
    let blocks = [
        (GeometryBlock::Cos, COS_ENTRIES),
        (GeometryBlock::FirstDistance, DISTANCE_ENTRIES),
        (GeometryBlock::SecondDistance, DISTANCE_ENTRIES),
    ];
    let mut values = Vec::with_capacity(channels * (COS_ENTRIES + 2 * DISTANCE_ENTRIES));
    for (block, entries) in blocks {
        for n in 0..entries {
            let s = row_scalar(block, n, COS_ENTRIES, DISTANCE_STEP_M);
            for c in 0..channels {
                values.push(exact_term(model, block, s, c).with_context(|| {
                    format!("the geometric term of channel {c} at {block:?} = {s} overflows i16")
                })?);
            }
        }
    }
    Ok(GeometryTableData {
        cos_entries: COS_ENTRIES,
        distance_entries: DISTANCE_ENTRIES,
        distance_step_m: DISTANCE_STEP_M,
        channels,
        values,
    })
}

/// `blob` (a weights file) with its geometric table computed and set.
pub fn with_geometry_table(blob: &[u8]) -> Result<Vec<u8>> {
    let model = Model::parse(blob).context("parsing the weights")?;
    let table = geometry_table(&model)?;
    with_geometry(blob, &table).context("adding the geometric table")
}
