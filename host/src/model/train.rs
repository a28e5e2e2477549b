//! `sgreg train`: seeded training of the float encoder on synthetic plus real training pairs.
//!
//! Each step draws `batch` pairs (half real, half synthetic, with replacement, from a seeded
//! generator), runs the float model, and takes one AdamW step on the published loss. The
//! validation pairs (scenes scene0004–scene0005) are only ever scored, never trained on or used
//! to pick a step.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::dataset::PairExample;
use super::net::{Encoder, GraphBatch, log_assignment, match_loss};

/// Knobs of a training run.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Seed of initialisation and batch sampling.
    pub seed: u64,
    /// Optimiser steps.
    pub steps: usize,
    /// Pairs per step.
    pub batch: usize,
    /// Peak learning rate (cosine decay to 5 % of it).
    pub learning_rate: f64,
    /// Steps between validation scores.
    pub eval_every: usize,
    /// Whether the triplet branch is trained (false: the x⁰-only ablation).
    pub use_triplets: bool,
    /// How sampled pairs are spoiled (`None`: used as they are).
    pub augmentation: Option<super::dataset::Augmentation>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            steps: 2000,
            batch: 16,
            learning_rate: 2e-3,
            eval_every: 100,
            use_triplets: true,
            augmentation: Some(super::dataset::Augmentation::default()),
        }
    }
}

/// One row of the loss curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossPoint {
    /// Step (1-based).
    pub step: usize,
    /// Mean training loss since the previous row.
    pub train: f64,
    /// Validation loss at this step (NaN when not scored).
    pub validation: f64,
    /// Seconds since the start.
    pub seconds: f64,
}

/// Mean loss of `pairs` under `encoder`, in batches of 16.
pub fn mean_loss(encoder: &Encoder, pairs: &[PairExample], embeddings: &Tensor) -> Result<f64> {
    let mut sum = 0.0;
    for chunk in pairs.chunks(16) {
        let refs: Vec<&PairExample> = chunk.iter().collect();
        sum +=
            batch_loss(encoder, &refs, embeddings)?.to_scalar::<f32>()? as f64 * chunk.len() as f64;
    }
    Ok(sum / pairs.len().max(1) as f64)
}

fn batch_loss(encoder: &Encoder, pairs: &[&PairExample], embeddings: &Tensor) -> Result<Tensor> {
    let graphs: Vec<_> = pairs.iter().flat_map(|p| [&p.src, &p.reference]).collect();
    let batch = GraphBatch::new(&graphs, embeddings.device())?;
    let activations = encoder.forward(&batch, embeddings)?;
    let log_a = log_assignment(&activations.features, &batch)?;
    match_loss(&log_a, pairs)
}

/// Trains a fresh encoder; `progress` is told each step's number.
pub fn train(
    config: &TrainConfig,
    real: &[PairExample],
    synthetic: &[PairExample],
    validation: &[PairExample],
    embeddings: &Tensor,
    progress: impl Fn(usize, f64),
) -> Result<(Encoder, Vec<LossPoint>)> {
    let device = Device::Cpu;
    let label_embedding = embeddings.dim(1)?;
    let encoder = Encoder::new(config.seed, label_embedding, config.use_triplets, &device)?;
    let params = ParamsAdamW { lr: config.learning_rate, weight_decay: 1e-4, ..Default::default() };
    let mut optimiser = AdamW::new(encoder.vars(), params)?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x5eed_ba7c);
    let start = Instant::now();
    let mut curve = Vec::new();
    let (mut running, mut running_n) = (0.0, 0usize);
    for step in 1..=config.steps {
        let progress_share = step as f64 / config.steps as f64;
        let cosine = 0.5 * (1.0 + (std::f64::consts::PI * progress_share).cos());
        optimiser.set_learning_rate(config.learning_rate * (0.05 + 0.95 * cosine));
        let drawn: Vec<&PairExample> = (0..config.batch)
            .filter_map(|i| {
                let pool = if i % 2 == 0 && !real.is_empty() { real } else { synthetic };
                if pool.is_empty() { None } else { Some(&pool[rng.random_range(0..pool.len())]) }
            })
            .collect();
        let spoiled: Vec<PairExample> = match &config.augmentation {
            Some(a) => drawn.iter().map(|p| p.augmented(a, &mut rng)).collect::<Result<_>>()?,
            None => Vec::new(),
        };
        let batch: Vec<&PairExample> =
            if config.augmentation.is_some() { spoiled.iter().collect() } else { drawn };
        let loss = batch_loss(&encoder, &batch, embeddings)?;
        optimiser.backward_step(&loss)?;
        let value = f64::from(loss.to_scalar::<f32>()?);
        running += value;
        running_n += 1;
        progress(step, value);
        if step % config.eval_every == 0 || step == config.steps {
            let validation = if validation.is_empty() {
                f64::NAN
            } else {
                mean_loss(&encoder, validation, embeddings)?
            };
            curve.push(LossPoint {
                step,
                train: running / running_n.max(1) as f64,
                validation,
                seconds: start.elapsed().as_secs_f64(),
            });
            (running, running_n) = (0.0, 0);
        }
    }
    Ok((encoder, curve))
}

/// Writes the loss curve as CSV (`step,train_loss,validation_loss,seconds`).
pub fn write_curve_csv(path: &Path, curve: &[LossPoint]) -> Result<()> {
    let mut f =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    writeln!(f, "step,train_loss,validation_loss,seconds")?;
    for p in curve {
        writeln!(f, "{},{:.6},{:.6},{:.1}", p.step, p.train, p.validation, p.seconds)?;
    }
    Ok(())
}

/// Common places of a sans-serif TrueType font; plotters draws text only with a font it has.
const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Registers the first font found as "sans-serif"; false when there is none.
pub(crate) fn register_font() -> bool {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *REGISTERED.get_or_init(|| {
        FONT_PATHS.iter().filter_map(|p| std::fs::read(p).ok()).any(|bytes| {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, bytes)
                .is_ok()
        })
    })
}

/// Plots the loss curve into a PNG (training blue, validation red). Without a system font the
/// plot has no text.
pub fn write_curve_png(path: &Path, curve: &[LossPoint], title: &str) -> Result<()> {
    use plotters::prelude::*;
    let text = register_font();
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE)?;
    let max_step = curve.last().map_or(1, |p| p.step) as f64;
    let values = curve.iter().flat_map(|p| [p.train, p.validation]).filter(|v| v.is_finite());
    let top = values.fold(0.0f64, f64::max) * 1.05 + 1e-6;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(16);
    if text {
        builder.caption(title, ("sans-serif", 22)).x_label_area_size(40).y_label_area_size(60);
    }
    let mut chart = builder.build_cartesian_2d(0f64..max_step, 0f64..top)?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("step").y_desc("loss (NLL of ground-truth matches)");
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw()?;
    let train: Vec<(f64, f64)> = curve.iter().map(|p| (p.step as f64, p.train)).collect();
    let validation: Vec<(f64, f64)> = curve
        .iter()
        .filter(|p| p.validation.is_finite())
        .map(|p| (p.step as f64, p.validation))
        .collect();
    let train_series = chart.draw_series(LineSeries::new(train, &BLUE))?;
    if text {
        train_series
            .label("training")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    }
    let validation_series = chart.draw_series(LineSeries::new(validation, &RED))?;
    if text {
        validation_series
            .label("validation (scene0004-0005)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart.configure_series_labels().background_style(WHITE).border_style(BLACK).draw()?;
    }
    root.present()?;
    Ok(())
}
