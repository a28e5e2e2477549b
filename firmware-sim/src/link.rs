//! `sgreg-firmware-sim link`: the reference agent's coarse message crossing a simulated radio
//! link to the registering agent, which then runs the firmware's registration (the same core
//! calls, on the host) with whatever arrived.
//!
//! The link: a named MTU profile, a bit rate, frame loss that is either i.i.d. or bursty
//! (Gilbert–Elliott: a good state that delivers and a bad state that loses every frame, with
//! the mean burst length given), and reordering (each adjacent pair of frames swapped with a
//! probability). The full message is repeated at 1 Hz, as a static map's refreshes are; the
//! report gives, per loss rate, the bytes and airtime on air and the share of trials that
//! registered (pose within 0.2 m and 5° of the sample's truth) after 1, 2 and 3 messages.

use anyhow::{Result, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use sgreg_core::coarse::{CoarseConfig, RemoteWorkspace};
use sgreg_core::graph::{ClassNames, LabelClasses};
use sgreg_core::message::{RemoteMap, ReplayGuard, read_graph_blob, weights_tag};
use sgreg_core::sample::office_t_ref_src;

use crate::scenario::{MATCHES, NODES, OFFICE, frames};

/// Messages sent per trial (the success share is reported after each).
pub const MESSAGES: usize = 3;
/// Translation and rotation limits of a successful registration.
const SUCCESS_M: f32 = 0.2;
const SUCCESS_RAD: f32 = 5.0 * core::f32::consts::PI / 180.0;

/// The frames of the office's full message on `profile` (built by `build.rs`).
fn message_frames(profile: &str) -> Result<&'static [u8]> {
    macro_rules! frames_of {
        ($($name:literal => $file:literal),*) => {
            match profile {
                $($name => include_bytes!(concat!(env!("OUT_DIR"), "/", $file)),)*
                other => bail!("unknown profile {other:?}: esp-now-v1, mavlink-encapsulated, \
                    mavlink-tunnel, ieee-802.15.4, esp-now-v2 or udp"),
            }
        };
    }
    Ok(frames_of!(
        "esp-now-v1" => "frames-office.bin",
        "mavlink-encapsulated" => "frames-office-mavlink-encapsulated.bin",
        "mavlink-tunnel" => "frames-office-mavlink-tunnel.bin",
        "ieee-802.15.4" => "frames-office-ieee-802.15.4.bin",
        "esp-now-v2" => "frames-office-esp-now-v2.bin",
        "udp" => "frames-office-udp.bin"
    ))
}

/// The simulated link.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// Profile name (its MTU shaped the frames).
    pub profile: String,
    /// Bits per second on air.
    pub bitrate_bps: f64,
    /// Mean burst length in frames; 1 (or less) is i.i.d. loss.
    pub burst: f64,
    /// Probability that two adjacent frames arrive swapped.
    pub reorder: f64,
    /// Trials per loss rate.
    pub trials: usize,
    /// Seed of the first trial.
    pub seed: u64,
}

/// Frame loss at rate `loss`: i.i.d. when the mean burst length is 1, else Gilbert–Elliott
/// (bad bursts of mean length `burst`, stationary loss `loss`).
struct Channel {
    loss: f64,
    /// `(to_bad, to_good)` transition probabilities; `None` for i.i.d. loss.
    bursty: Option<(f64, f64)>,
    bad: bool,
}

impl Channel {
    fn new(loss: f64, burst: f64) -> Self {
        let bursty = (burst > 1.0).then(|| {
            let to_good = 1.0 / burst;
            // Stationary P(bad) = to_bad / (to_bad + to_good) = loss.
            let to_bad = if loss >= 1.0 { 1.0 } else { loss * to_good / (1.0 - loss) };
            (to_bad.min(1.0), to_good)
        });
        Self { loss, bursty, bad: false }
    }

    /// True when the next frame is lost.
    fn lose(&mut self, rng: &mut ChaCha8Rng) -> bool {
        let Some((to_bad, to_good)) = self.bursty else {
            return rng.random::<f64>() < self.loss;
        };
        let flip = if self.bad { to_good } else { to_bad };
        if rng.random::<f64>() < flip {
            self.bad = !self.bad;
        }
        self.bad
    }
}

/// One loss rate's outcome.
#[derive(Debug, Clone)]
pub struct LossResult {
    /// Frame loss rate.
    pub loss: f64,
    /// Bytes and frames put on air per message.
    pub bytes_per_message: usize,
    pub frames_per_message: usize,
    /// Airtime per message, milliseconds.
    pub airtime_ms: f64,
    /// Mean share of the remote nodes received after each message.
    pub nodes_received: [f64; MESSAGES],
    /// Share of trials that registered after each message.
    pub success: [f64; MESSAGES],
}

/// Runs `config.trials` trials at each loss rate.
pub fn simulate(config: &LinkConfig, losses: &[f64]) -> Result<Vec<LossResult>> {
    let message: Vec<&[u8]> = frames(message_frames(&config.profile)?)
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let bytes: usize = message.iter().map(|f| f.len()).sum();
    let model = sgreg_weights::shipped().map_err(|e| anyhow::anyhow!("weights: {e}"))?;
    let classes = LabelClasses::from_labels(model.names.iter(), &ClassNames::DEFAULT);
    let own = read_graph_blob::<NODES>(OFFICE.own_graph).map_err(|e| anyhow::anyhow!("{e}"))?;
    let truth = office_t_ref_src();
    let mut workspace = Box::new(RemoteWorkspace::<NODES, MATCHES>::new());
    let mut remote = Box::new(RemoteMap::<NODES>::new(weights_tag(&model), None));
    // Nodes in the full message (every frame delivered once).
    let mut guard = ReplayGuard::<4>::new();
    for f in &message {
        remote.apply(f, None, &mut guard).map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let sent_nodes = remote.complete().count().max(1);
    let mut results = Vec::new();
    for &loss in losses {
        let (mut received, mut success) = ([0.0; MESSAGES], [0usize; MESSAGES]);
        for trial in 0..config.trials {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed.wrapping_add(trial as u64));
            let mut channel = Channel::new(loss, config.burst);
            remote.reset(weights_tag(&model), None);
            let mut guard = ReplayGuard::<4>::new();
            for m in 0..MESSAGES {
                let mut arriving: Vec<&[u8]> =
                    message.iter().copied().filter(|_| !channel.lose(&mut rng)).collect();
                for i in 1..arriving.len() {
                    if rng.random::<f64>() < config.reorder {
                        arriving.swap(i - 1, i);
                    }
                }
                for f in arriving {
                    // Every frame that arrives is intact here; loss is the link's only fault.
                    remote.apply(f, None, &mut guard).map_err(|e| anyhow::anyhow!("{e}"))?;
                }
                received[m] += remote.complete().count() as f64 / sent_nodes as f64;
                let config = CoarseConfig::default();
                let ok = workspace
                    .register(&own, remote.nodes(), &classes, &model, &config)
                    .is_ok_and(|pose| {
                        let t = pose.transform;
                        let dt = (t.translation.vector - truth.translation.vector).norm();
                        pose.inlier_count >= 3
                            && dt < SUCCESS_M
                            && t.rotation.angle_to(&truth.rotation) < SUCCESS_RAD
                    });
                success[m] += usize::from(ok);
            }
        }
        let n = config.trials.max(1) as f64;
        results.push(LossResult {
            loss,
            bytes_per_message: bytes,
            frames_per_message: message.len(),
            airtime_ms: bytes as f64 * 8.0 / config.bitrate_bps * 1e3,
            nodes_received: received.map(|r| r / n),
            success: success.map(|s| s as f64 / n),
        });
    }
    Ok(results)
}

/// The results as a table.
pub fn render(config: &LinkConfig, results: &[LossResult]) -> String {
    let mut out = format!(
        "link {} at {:.0} kbit/s, mean burst {:.1} frames, reorder {:.2}, {} trials per rate\n",
        config.profile,
        config.bitrate_bps / 1e3,
        config.burst,
        config.reorder,
        config.trials
    );
    if let Some(r) = results.first() {
        out += &format!(
            "one full message: {} frames, {} B, {:.2} ms on air (payload bits / bit rate)\n",
            r.frames_per_message, r.bytes_per_message, r.airtime_ms
        );
    }
    out += "  loss   nodes after 1/2/3 msgs     registered after 1/2/3 msgs\n";
    for r in results {
        let pct = |v: &[f64; MESSAGES]| {
            v.iter().map(|x| format!("{:>5.1}", 100.0 * x)).collect::<Vec<_>>().join(" ")
        };
        out += &format!(
            "  {:>4.0}%  {}          {}\n",
            100.0 * r.loss,
            pct(&r.nodes_received),
            pct(&r.success)
        );
    }
    out
}

/// The results as JSON.
pub fn to_json(config: &LinkConfig, results: &[LossResult]) -> serde_json::Value {
    json!({
        "profile": config.profile, "bitrate_bps": config.bitrate_bps, "burst": config.burst,
        "reorder": config.reorder, "trials": config.trials, "seed": config.seed,
        "per_loss": results.iter().map(|r| json!({
            "loss": r.loss, "bytes_per_message": r.bytes_per_message,
            "frames_per_message": r.frames_per_message, "airtime_ms": r.airtime_ms,
            "nodes_received": r.nodes_received, "success": r.success,
        })).collect::<Vec<_>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(burst: f64) -> LinkConfig {
        LinkConfig {
            profile: "esp-now-v1".into(),
            bitrate_bps: 1e6,
            burst,
            reorder: 0.2,
            trials: 8,
            seed: 1,
        }
    }

    #[test]
    fn a_clean_link_registers_every_trial_and_a_dead_one_none() {
        let results = simulate(&config(1.0), &[0.0, 1.0]).unwrap();
        assert_eq!(results[0].success, [1.0; MESSAGES]);
        assert_eq!(results[0].nodes_received, [1.0; MESSAGES]);
        assert_eq!(results[1].success, [0.0; MESSAGES]);
        assert!(results[0].airtime_ms > 0.0 && results[0].bytes_per_message > 1000);
    }

    #[test]
    fn repeated_messages_recover_from_loss_and_runs_are_seeded() {
        let a = simulate(&config(4.0), &[0.3]).unwrap();
        let b = simulate(&config(4.0), &[0.3]).unwrap();
        assert_eq!(a[0].success, b[0].success);
        assert!(a[0].nodes_received[2] > a[0].nodes_received[0]);
        assert!(a[0].nodes_received[0] < 1.0);
    }

    #[test]
    fn both_loss_models_have_the_asked_rate_and_bursts_are_longer() {
        for burst in [1.0, 5.0] {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mut channel = Channel::new(0.2, burst);
            let lost: Vec<bool> = (0..200_000).map(|_| channel.lose(&mut rng)).collect();
            let rate = lost.iter().filter(|&&l| l).count() as f64 / lost.len() as f64;
            assert!((rate - 0.2).abs() < 0.01, "burst {burst}: {rate}");
            let runs = lost.windows(2).filter(|w| w[0] && !w[1]).count().max(1);
            let mean_run = lost.iter().filter(|&&l| l).count() as f64 / runs as f64;
            let expected = if burst > 1.0 { burst } else { 1.0 / 0.8 };
            assert!((mean_run - expected).abs() < 0.2, "burst {burst}: runs of {mean_run}");
        }
    }

    #[test]
    fn unknown_profiles_are_refused() {
        let mut c = config(1.0);
        c.profile = "lora".into();
        assert!(simulate(&c, &[0.1]).is_err());
    }
}
