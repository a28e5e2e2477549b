//! The whole `sgreg train` job: vocabulary → examples → training → int8 weights → report.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use indicatif::{ProgressBar, ProgressStyle};

use super::dataset::{PairExample, is_training_scene, pair_example, real_examples};
use super::train::{TrainConfig, train, write_curve_csv, write_curve_png};
use super::vocab;
use crate::embed::{LabelEmbedder, find_model_dir};
use crate::labels::LabelVocabulary;
use crate::synth::{SynthConfig, generate};

/// Inputs of a training job.
#[derive(Debug, Clone)]
pub struct TrainJob {
    /// The shared data folder (holds `vocab/` and `scannet-pairs/`).
    pub data: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// The MiniLM model folder, when not found otherwise.
    pub minilm: Option<PathBuf>,
    /// Synthetic training pairs.
    pub synthetic_pairs: usize,
    /// Training settings.
    pub config: TrainConfig,
    /// Skip training: quantize this float model (`float-encoder.safetensors` of a past run).
    pub from: Option<PathBuf>,
}

/// What a training job wrote.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The weights file.
    pub weights: PathBuf,
    /// Loss curve files.
    pub csv: PathBuf,
    /// Loss plot.
    pub png: PathBuf,
    /// Final validation loss (NaN when training was skipped).
    pub validation_loss: f64,
    /// int8 against float on the validation pairs.
    pub quantization: super::compare::QuantReport,
}

fn bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg:>12} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(what.to_string());
    bar
}

/// The label vocabulary and the embedding table of a data folder.
pub fn vocabulary(
    data: &Path,
    minilm: Option<&Path>,
) -> Result<(vocab::Vocabulary, LabelVocabulary)> {
    let dir = find_model_dir(minilm)?;
    let embedder = LabelEmbedder::load(&dir)?;
    let extra: Vec<&str> = crate::synth::labels();
    let built = vocab::build(&data.join("vocab"), &embedder, &extra)?;
    let mut ids = LabelVocabulary::new();
    for n in &built.names {
        ids.id_or_insert(n)?;
    }
    Ok((built, ids))
}

/// Synthetic and real examples: `(real training, synthetic, validation)`.
pub fn examples(
    data: &Path,
    vocabulary: &LabelVocabulary,
    synthetic_pairs: usize,
    seed: u64,
) -> Result<(Vec<PairExample>, Vec<PairExample>, Vec<PairExample>)> {
    let pairs = data.join("scannet-pairs");
    let real = real_examples(&pairs, vocabulary, is_training_scene)?;
    let validation = real_examples(&pairs, vocabulary, |s| !is_training_scene(s))?;
    let config =
        SynthConfig { seed: seed.wrapping_add(1000), pairs: synthetic_pairs, ..Default::default() };
    let bar = bar(synthetic_pairs as u64, "synthetic");
    let synthetic = generate(&config)
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            bar.inc(1);
            pair_example(format!("synth{i:04}"), &p.src, &p.reference, &p.t_ref_src, vocabulary)
        })
        .collect::<Result<Vec<_>>>()?;
    bar.finish();
    Ok((real, synthetic, validation))
}

/// Runs the job.
pub fn run(job: &TrainJob) -> Result<TrainOutcome> {
    std::fs::create_dir_all(&job.out).with_context(|| format!("creating {}", job.out.display()))?;
    eprintln!("embedding the label vocabulary with all-MiniLM-L6-v2 …");
    let (built, ids) = vocabulary(&job.data, job.minilm.as_deref())?;
    eprintln!("{} labels", built.names.len());
    let (real, synthetic, validation) =
        examples(&job.data, &ids, job.synthetic_pairs, job.config.seed)?;
    eprintln!(
        "{} real training pairs, {} synthetic, {} validation pairs",
        real.len(),
        synthetic.len(),
        validation.len()
    );
    let dim = built.embeddings.first().map_or(0, Vec::len);
    let flat: Vec<f32> = built.embeddings.iter().flatten().copied().collect();
    let embeddings = Tensor::from_vec(flat, (built.names.len(), dim), &Device::Cpu)?;
    let csv = job.out.join("loss.csv");
    let png = job.out.join("loss.png");
    let (encoder, final_validation) = match &job.from {
        Some(path) => {
            (super::net::Encoder::load(path, job.config.use_triplets, &Device::Cpu)?, f64::NAN)
        }
        None => {
            let bar = bar(job.config.steps as u64, "training");
            let report = |step: usize, loss: f64| {
                bar.inc(1);
                bar.set_message(format!("loss {loss:.3}"));
                if bar.is_hidden() && step.is_multiple_of(250) {
                    eprintln!("step {step}/{}: loss {loss:.4}", job.config.steps);
                }
            };
            let (encoder, curve) =
                train(&job.config, &real, &synthetic, &validation, &embeddings, report)?;
            bar.finish();
            encoder.save(&job.out.join("float-encoder.safetensors"))?;
            write_curve_csv(&csv, &curve)?;
            write_curve_png(&png, &curve, "sgreg node encoder: training loss")?;
            (encoder, curve.last().map_or(f64::NAN, |p| p.validation))
        }
    };
    let weights = job.out.join("sgreg-encoder.sgw");
    let calibration: Vec<&PairExample> = real.iter().chain(&synthetic).collect();
    let bytes =
        super::quantize::quantize(&encoder, &built, &embeddings, &calibration, &job.config)?;
    std::fs::write(&weights, &bytes).with_context(|| format!("writing {}", weights.display()))?;
    encoder.label_branch()?.save(&job.out.join(crate::learned::LABEL_BRANCH_FILE))?;
    let model = sgreg_weights::Model::parse(&bytes)
        .map_err(|e| anyhow::anyhow!("the written weights do not parse: {e}"))?;
    let scenes = validation_scenes(&job.data.join("scannet-pairs"))?;
    let quantization = super::compare::compare(&encoder, &embeddings, &model, &ids, &scenes)?;
    Ok(TrainOutcome { weights, csv, png, validation_loss: final_validation, quantization })
}

/// The scene pairs of the validation scenes.
pub fn validation_scenes(
    pairset: &Path,
) -> Result<Vec<(crate::scene::Scene, crate::scene::Scene)>> {
    let set = crate::io::PairSet::open(pairset)?;
    set.pairs
        .iter()
        .filter(|p| !is_training_scene(&p.src) && !is_training_scene(&p.reference))
        .map(|p| Ok((crate::io::read_scene(&p.src_dir)?, crate::io::read_scene(&p.ref_dir)?)))
        .collect()
}
