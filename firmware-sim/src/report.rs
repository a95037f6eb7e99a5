//! The report of one closed-loop run, computed from its decoded telemetry
//! stream (what a ground station would know), plus host timing and memory.

use std::fmt::Write as _;

use cb_onboard::StepTiming;
use cb_onboard::link::{EndRecord, Hello};
use serde::Serialize;

use crate::decode::{DecodeStats, Decoded};
use crate::simulate::Memory;

/// Why a stream gives no report.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ReportError {
    /// No Hello message decoded.
    #[error("the telemetry stream has no Hello message")]
    NoHello,
    /// No End message decoded.
    #[error("the telemetry stream has no End message (truncated run?)")]
    NoEnd,
}

/// Percentiles of a per-step cost, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
}

/// Host compute per step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Compute {
    /// Policy forward pass and action choice.
    pub policy: Percentiles,
    /// Compressor forward pass, bonus, normaliser and trigger.
    pub compressor: Percentiles,
    /// Whole step (world and link included).
    pub step: Percentiles,
}

/// Everything the run's report says.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// What produced the stream.
    pub hello: Hello,
    /// Its totals as the device counted them.
    pub end: EndRecord,
    /// Step records decoded.
    pub steps: usize,
    /// Items collected (sum of the decoded rewards).
    pub items: f64,
    /// Steps whose new frame was clean.
    pub clean_frames: usize,
    /// Steps whose new frame carried the distraction.
    pub distracted_frames: usize,
    /// Mean raw bonus on clean frames, nats.
    pub mean_bonus_clean: f64,
    /// Mean raw bonus on distracted frames, nats.
    pub mean_bonus_distracted: f64,
    /// Steps whose bonus was not finite (left out of the means).
    pub nonfinite_bonuses: usize,
    /// 10th, 50th and 90th percentiles of the raw bonus over all frames.
    pub bonus_percentiles: [f64; 3],
    /// Share of clean frames the trigger kept.
    pub trigger_rate_clean: f64,
    /// Share of distracted frames the trigger kept.
    pub trigger_rate_distracted: f64,
    /// Kept frames whose pixels arrived.
    pub frames_received: usize,
    /// Link bytes per step.
    pub link_bytes_per_step: f64,
    /// The decoder's counters.
    pub decode: DecodeStats,
    /// Host compute per step, when measured.
    pub compute: Option<Compute>,
    /// Memory, when known.
    pub memory: Option<Memory>,
}

/// The `q` quantile of sorted values (nearest rank), NaN for none.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len().max(1) - 1) as f64 * q).round() as usize;
    sorted.get(i).copied().unwrap_or(f64::NAN)
}

fn percentiles(ns: impl Iterator<Item = u64>) -> Percentiles {
    let mut us: Vec<f64> = ns.map(|t| t as f64 / 1e3).collect();
    us.sort_unstable_by(f64::total_cmp);
    Percentiles {
        p50_us: quantile(&us, 0.5),
        p99_us: quantile(&us, 0.99),
    }
}

/// Host timing (nanosecond ticks) as percentiles.
pub fn compute(timing: &[StepTiming]) -> Compute {
    Compute {
        policy: percentiles(timing.iter().map(|t| t.policy)),
        compressor: percentiles(timing.iter().map(|t| t.compressor)),
        step: percentiles(timing.iter().map(|t| t.total)),
    }
}

impl Report {
    /// The report of a decoded stream.
    pub fn from_stream(messages: &[Decoded], decode: DecodeStats) -> Result<Self, ReportError> {
        let mut hello = None;
        let mut end = None;
        let (mut n, mut items) = ([0usize; 2], 0.0f64);
        let (mut sum, mut kept) = ([0.0f64; 2], [0usize; 2]);
        let mut frames = 0;
        let mut bonuses = Vec::new();
        let mut nonfinite = 0;
        for m in messages {
            match m {
                Decoded::Hello(h) => hello = Some(*h),
                Decoded::End(e) => end = Some(*e),
                Decoded::Frame { .. } => frames += 1,
                Decoded::Step(s) => {
                    items += f64::from(s.reward);
                    if !s.bonus.is_finite() {
                        nonfinite += 1;
                        continue;
                    }
                    let i = usize::from(s.distracted);
                    n[i] += 1;
                    sum[i] += f64::from(s.bonus);
                    kept[i] += usize::from(s.keep);
                    bonuses.push(f64::from(s.bonus));
                }
            }
        }
        let hello = hello.ok_or(ReportError::NoHello)?;
        let end = end.ok_or(ReportError::NoEnd)?;
        let ratio = |a: f64, b: usize| if b > 0 { a / b as f64 } else { f64::NAN };
        let steps = n[0] + n[1] + nonfinite;
        bonuses.sort_unstable_by(f64::total_cmp);
        let q = |p: f64| quantile(&bonuses, p);
        Ok(Self {
            hello,
            end,
            steps,
            items,
            clean_frames: n[0],
            distracted_frames: n[1],
            mean_bonus_clean: ratio(sum[0], n[0]),
            mean_bonus_distracted: ratio(sum[1], n[1]),
            nonfinite_bonuses: nonfinite,
            bonus_percentiles: [q(0.1), q(0.5), q(0.9)],
            trigger_rate_clean: ratio(kept[0] as f64, n[0]),
            trigger_rate_distracted: ratio(kept[1] as f64, n[1]),
            frames_received: frames,
            link_bytes_per_step: ratio(decode.bytes as f64, steps),
            decode,
            compute: None,
            memory: None,
        })
    }

    /// The report as a few lines of text.
    pub fn to_text(&self) -> String {
        let h = &self.hello;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} agent, seed {}, {} steps: {} items ({:.1} per 1,000 steps)",
            h.precision,
            h.seed,
            self.steps,
            self.items,
            self.items * 1000.0 / self.steps.max(1) as f64
        );
        // "-" where a class of frames is empty (e.g. onset none)
        let num = |v: f64, digits: usize| {
            if v.is_finite() {
                format!("{v:.digits$}")
            } else {
                "-".to_string()
            }
        };
        let pct = |v: f64| {
            if v.is_finite() {
                format!("{:.1}%", 100.0 * v)
            } else {
                "-".to_string()
            }
        };
        let _ = writeln!(
            s,
            "bonus (KL, nats): clean {} on {} frames, distracted {} on {} frames (ratio {}); all frames p10 / p50 / p90 {} / {} / {}",
            num(self.mean_bonus_clean, 3),
            self.clean_frames,
            num(self.mean_bonus_distracted, 3),
            self.distracted_frames,
            num(self.mean_bonus_distracted / self.mean_bonus_clean, 2),
            num(self.bonus_percentiles[0], 3),
            num(self.bonus_percentiles[1], 3),
            num(self.bonus_percentiles[2], 3)
        );
        let _ = writeln!(
            s,
            "trigger (bonus above its running {:.0}th percentile): keeps {} of clean frames, {} of distracted frames",
            100.0 * h.trigger_quantile,
            pct(self.trigger_rate_clean),
            pct(self.trigger_rate_distracted)
        );
        let l = &self.end.link;
        let _ = writeln!(
            s,
            "link: {:.1} bytes/step; {} frames kept, {} sent, {} dropped for budget; decoder: {} messages, {} rejected",
            self.link_bytes_per_step,
            self.end.kept,
            l.frames_sent,
            l.frames_dropped,
            self.decode.decoded,
            self.decode.rejected()
        );
        if self.nonfinite_bonuses > 0 {
            let _ = writeln!(
                s,
                "{} steps had a non-finite bonus (not kept, left out of the means)",
                self.nonfinite_bonuses
            );
        }
        if let Some(c) = &self.compute {
            let _ = writeln!(
                s,
                "compute per step (host): policy p50 {:.1} us / p99 {:.1} us ({} MACs), compressor p50 {:.1} us / p99 {:.1} us ({} MACs), whole step p50 {:.1} us / p99 {:.1} us",
                c.policy.p50_us,
                c.policy.p99_us,
                h.policy_macs,
                c.compressor.p50_us,
                c.compressor.p99_us,
                h.compressor_macs,
                c.step.p50_us,
                c.step.p99_us
            );
        }
        if let Some(m) = &self.memory {
            let _ = writeln!(
                s,
                "memory: blobs {} + {} bytes, scratch {} bytes (f32) + {} bytes (i8), frames {} bytes, agent state {} bytes, world {} bytes, link {} bytes",
                m.policy_blob,
                m.compressor_blob,
                m.scratch_f32,
                m.scratch_i8,
                m.frame_buffers,
                m.agent_state,
                m.world_state,
                m.link_state
            );
        }
        s
    }
}
