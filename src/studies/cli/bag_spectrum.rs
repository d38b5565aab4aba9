//! `gearbox_twin spectrum --bag`: the spectrum of one channel of a recorded rosbag2 (MCAP)
//! bag. Stages: resolve the topic, read the chosen channel of its batches, join them into the
//! longest gap-free stretch, take the sun speed from `joint_states`, then the shared
//! [`spectrum_report`].

use std::fs;
use std::path::PathBuf;

use anyhow::Result;

use super::spectrum::{
    SPECTRUM_PNG_SIZE, SpectrumReport, SpectrumRequest, basis_from_config, spectrum_report,
};
use crate::messages::from_cdr_le;
use crate::messages::gearbox_twin_msgs::{MeshForceBatch, VibrationBatch};
use crate::messages::sensor_msgs::JointState;
use crate::recording::bag::{BagError, BagReader};
use crate::studies::StudyError;
use crate::studies::peaks::PeakOptions;

/// Options of `gearbox_twin spectrum --bag DIR --topic NAME [--channel C]`.
#[derive(Debug, Clone)]
pub struct BagSpectrumOptions {
    /// rosbag2 bag directory (MCAP storage): `gearbox_twin run`'s `DIR/bag`, or a recording of
    /// the live node.
    pub bag: PathBuf,
    /// Topic: its full name (`/ns/vibration`) or a name that ends exactly one topic of the bag
    /// (`vibration`). Type `gearbox_twin_msgs/msg/VibrationBatch` or `MeshForceBatch`.
    pub topic: String,
    /// Channel (vibration) or mesh (mesh forces) name; `None` = the first.
    pub channel: Option<String>,
    /// Output directory (as [`SpectrumOptions::out`](super::SpectrumOptions::out)).
    pub out: PathBuf,
    /// Leading time excluded, from the first sample [s].
    pub settle_s: f64,
    /// Welch segment length [s].
    pub segment_s: f64,
    /// Config for the gear geometry (embedded default when `None`). The speed is the bag's
    /// mean sun speed from `joint_states` (same namespace) when the bag has it, else the
    /// config's input speed.
    pub config: Option<PathBuf>,
    /// Peak detection and labelling.
    pub peaks: PeakOptions,
}

/// Result of [`bag_spectrum_command`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct BagSpectrum {
    /// The spectrum and its peaks.
    pub report: SpectrumReport,
    /// The topic used.
    pub topic: String,
    /// The channel used.
    pub channel: String,
    /// Sample-index gaps found (the longest gap-free stretch is analysed).
    pub gaps: usize,
    /// Samples analysed.
    pub samples: usize,
    /// Where the sun speed of the labels came from: `joint_states` or `config`.
    pub speed_source: String,
}

/// One sampled batch of a bag: first index, rate, samples of the chosen channel.
struct Stretch {
    first: u64,
    rate: f64,
    x: Vec<f64>,
}

/// The samples of the longest gap-free stretch.
#[derive(Debug, PartialEq)]
struct Contiguous {
    /// Sample rate [Hz].
    rate: f64,
    /// Samples.
    x: Vec<f64>,
    /// Gaps between contiguous stretches (lost messages, rate changes).
    gaps: usize,
}

fn input_err(m: String) -> anyhow::Error {
    anyhow::Error::from(StudyError::Input(m))
}

/// `gearbox_twin spectrum --bag`: the spectrum of one channel of a `VibrationBatch` or
/// `MeshForceBatch` topic of a rosbag2 MCAP bag, with the outputs of [`spectrum_report`].
/// Batches are ordered by their running sample index; at a gap (a lost message) the longest
/// contiguous stretch is used. Missing bag, topic not in the bag, a topic of another type,
/// unknown channel, too few samples → `StudyError::Input` (exit 2).
pub fn bag_spectrum_command(opts: &BagSpectrumOptions) -> Result<BagSpectrum> {
    let bag = BagReader::open(&opts.bag)
        .map_err(|e| input_err(format!("cannot read bag {}: {e}", opts.bag.display())))?;
    let topics = bag.topics();
    let (topic, type_name) = resolve_topic(&topics, opts)?;
    let is_vibration = match type_name.as_str() {
        "gearbox_twin_msgs/msg/VibrationBatch" => true,
        "gearbox_twin_msgs/msg/MeshForceBatch" => false,
        other => {
            return Err(input_err(format!(
                "topic {topic} is of type {other}; a spectrum needs a VibrationBatch or MeshForceBatch topic"
            )));
        }
    };
    let (channel, unit, stretches) = read_channel(&bag, &topic, is_vibration, opts)?;
    let Contiguous {
        rate: fs_hz,
        x,
        gaps,
    } = longest_contiguous(stretches);
    let skip = ((opts.settle_s.max(0.0) * fs_hz).round() as usize).min(x.len());
    let x = &x[skip..];
    let speed = mean_sun_speed(&bag, &topics, &topic, opts)?;
    let speed_source = if speed.is_some() {
        "joint_states"
    } else {
        "config"
    };
    let basis = basis_from_config(opts.config.as_deref(), speed)?;
    let source = format!(
        "bag {}",
        opts.bag
            .file_name()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned())
    );
    let report = spectrum_report(&SpectrumRequest {
        x,
        fs_hz,
        basis,
        channel: &format!("{topic} {channel}"),
        unit: &unit,
        source: &source,
        segment_s: opts.segment_s,
        peaks: &opts.peaks,
        out: &opts.out,
        size: SPECTRUM_PNG_SIZE,
    })?;
    let out = BagSpectrum {
        report,
        topic,
        channel,
        gaps,
        samples: x.len(),
        speed_source: speed_source.into(),
    };
    fs::write(
        opts.out.join("bag_spectrum.json"),
        serde_json::to_string_pretty(&out)? + "\n",
    )?;
    Ok(out)
}

/// The (name, type) of the bag topic `opts.topic` names: the exact name, else the one topic
/// ending in `/<topic>`. None or several → `StudyError::Input` listing the bag's topics.
fn resolve_topic(
    topics: &[(String, String)],
    opts: &BagSpectrumOptions,
) -> Result<(String, String)> {
    let listing = || {
        topics
            .iter()
            .map(|(n, t)| format!("{n} [{t}]"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let suffix = format!("/{}", opts.topic.trim_start_matches('/'));
    let exact: Vec<_> = topics.iter().filter(|(n, _)| *n == opts.topic).collect();
    let matching: Vec<_> = if exact.is_empty() {
        topics
            .iter()
            .filter(|(n, _)| n.ends_with(&suffix))
            .collect()
    } else {
        exact
    };
    match matching.as_slice() {
        [one] => Ok((*one).clone()),
        [] => Err(input_err(format!(
            "bag {} has no topic `{}` (topics: {})",
            opts.bag.display(),
            opts.topic,
            listing()
        ))),
        _ => Err(input_err(format!(
            "topic `{}` is ambiguous in bag {} (topics: {}); give the full name",
            opts.topic,
            opts.bag.display(),
            listing()
        ))),
    }
}

/// The channel `opts.channel` (default: the first) of every batch of `topic`, with its
/// name. Undecodable or inconsistent batches, an unknown channel, no messages →
/// `StudyError::Input`.
fn read_channel(
    bag: &BagReader,
    topic: &str,
    is_vibration: bool,
    opts: &BagSpectrumOptions,
) -> Result<(String, String, Vec<Stretch>)> {
    let mut names: Option<Vec<String>> = None;
    let mut unit = String::from(if is_vibration { "1" } else { "N" });
    let mut col = 0;
    let mut stretches: Vec<Stretch> = Vec::new();
    let decode_err =
        |e: cdr_encoding::Error| BagError::Metadata(format!("{topic}: undecodable message: {e}"));
    let choose = |list: &[String]| -> Result<usize, BagError> {
        match &opts.channel {
            None => Ok(0),
            Some(c) => list.iter().position(|n| n == c).ok_or_else(|| {
                BagError::Usage(format!(
                    "topic {topic} has no channel `{c}` (channels: {})",
                    list.join(", ")
                ))
            }),
        }
    };
    bag.for_each(Some(topic), |m| {
        let (first, rate, n, list, data): (u64, f64, usize, Vec<String>, Vec<f64>) = if is_vibration
        {
            let v: VibrationBatch = from_cdr_le(m.data).map_err(decode_err)?;
            if let Ok(c) = choose(&v.channel_names)
                && let Some(u) = v.units.get(c)
            {
                unit.clone_from(u);
            }
            (
                v.first_sample_index,
                v.sample_rate_hz,
                v.samples_per_channel as usize,
                v.channel_names,
                v.data,
            )
        } else {
            let f: MeshForceBatch = from_cdr_le(m.data).map_err(decode_err)?;
            (
                f.first_sample_index,
                f.sample_rate_hz,
                f.samples_per_mesh as usize,
                f.mesh_names,
                f.force_n,
            )
        };
        if names.as_ref() != Some(&list) {
            col = choose(&list)?;
            names = Some(list);
        }
        let width = names.as_ref().map_or(1, |l| l.len()).max(1);
        if data.len() != n * width {
            return Err(BagError::Metadata(format!(
                "{topic}: batch at index {first} holds {} values, expected {n} x {width}",
                data.len()
            )));
        }
        stretches.push(Stretch {
            first,
            rate,
            x: data.iter().skip(col).step_by(width).copied().collect(),
        });
        Ok(())
    })
    .map_err(|e| input_err(format!("bag {}: {e}", opts.bag.display())))?;
    let channel = names
        .as_ref()
        .and_then(|l| l.get(col).cloned())
        .ok_or_else(|| input_err(format!("topic {topic} holds no messages")))?;
    Ok((channel, unit, stretches))
}

/// Orders the batches by first sample index and joins contiguous ones (same rate, next
/// index = previous end); returns the longest run (the last of equally long ones) and the
/// number of gaps. `stretches` must not be empty.
fn longest_contiguous(mut stretches: Vec<Stretch>) -> Contiguous {
    stretches.sort_by_key(|s| s.first);
    let mut runs: Vec<(f64, u64, Vec<f64>)> = Vec::new();
    let mut gaps = 0;
    for s in stretches {
        match runs.last_mut() {
            Some((rate, end, x)) if *rate == s.rate && *end == s.first => {
                x.extend_from_slice(&s.x);
                *end += s.x.len() as u64;
            }
            last => {
                if last.is_some() {
                    gaps += 1;
                }
                runs.push((s.rate, s.first + s.x.len() as u64, s.x));
            }
        }
    }
    let (rate, _, x) = runs
        .into_iter()
        .max_by_key(|r| r.2.len())
        .expect("at least one batch");
    Contiguous { rate, x, gaps }
}

/// The namespace of a topic name, with its trailing `/` (`/ns/vibration` → `/ns/`).
fn namespace_of(topic: &str) -> &str {
    &topic[..topic.len() - topic.rsplit('/').next().map_or(0, str::len)]
}

/// The mean finite sun speed [rad/s] of the `joint_states` topic in `topic`'s namespace,
/// `None` when the bag has no such topic or it holds no sun speed.
fn mean_sun_speed(
    bag: &BagReader,
    topics: &[(String, String)],
    topic: &str,
    opts: &BagSpectrumOptions,
) -> Result<Option<f64>> {
    let js_topic = format!("{}joint_states", namespace_of(topic));
    let mut speeds = Vec::new();
    if topics.iter().any(|(n, _)| *n == js_topic) {
        bag.for_each(Some(&js_topic), |m| {
            if let Ok(j) = from_cdr_le::<JointState>(m.data)
                && let Some(k) = j.name.iter().position(|n| n == "sun")
                && let Some(w) = j.velocity.get(k)
                && w.is_finite()
            {
                speeds.push(*w);
            }
            Ok(())
        })
        .map_err(|e| input_err(format!("bag {}: {e}", opts.bag.display())))?;
    }
    Ok((!speeds.is_empty()).then(|| speeds.iter().sum::<f64>() / speeds.len() as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stretch(first: u64, rate: f64, n: usize) -> Stretch {
        Stretch {
            first,
            rate,
            x: (0..n).map(|k| (first as usize + k) as f64).collect(),
        }
    }

    #[test]
    fn joins_batches_in_index_order_and_keeps_the_longest_run() {
        // out of order; a lost batch at 30..40; a rate change at 60
        let s = vec![
            stretch(10, 100.0, 10),
            stretch(0, 100.0, 10),
            stretch(20, 100.0, 10),
            stretch(40, 100.0, 10),
            stretch(50, 100.0, 10),
            stretch(60, 200.0, 40),
        ];
        let c = longest_contiguous(s);
        assert_eq!(c.gaps, 2);
        assert_eq!(c.rate, 200.0);
        assert_eq!(c.x.len(), 40);
        let c = longest_contiguous(vec![stretch(20, 100.0, 10), stretch(0, 100.0, 20)]);
        assert_eq!(c.gaps, 0);
        assert_eq!(c.x, (0..30).map(f64::from).collect::<Vec<_>>());
    }

    #[test]
    fn namespace_keeps_the_trailing_slash() {
        assert_eq!(namespace_of("/ns/vibration"), "/ns/");
        assert_eq!(namespace_of("/vibration"), "/");
        assert_eq!(namespace_of("vibration"), "");
    }

    #[test]
    fn topics_resolve_exactly_or_by_unique_suffix() {
        let topics: Vec<(String, String)> = [
            ("/a/vibration", "V"),
            ("/b/vibration", "V"),
            ("/a/mesh_forces", "M"),
        ]
        .iter()
        .map(|(n, t)| (n.to_string(), t.to_string()))
        .collect();
        let opts = |t: &str| BagSpectrumOptions {
            bag: PathBuf::from("bag"),
            topic: t.into(),
            channel: None,
            out: PathBuf::from("out"),
            settle_s: 0.0,
            segment_s: 0.1,
            config: None,
            peaks: PeakOptions::default(),
        };
        assert_eq!(
            resolve_topic(&topics, &opts("mesh_forces")).unwrap().0,
            "/a/mesh_forces"
        );
        assert_eq!(
            resolve_topic(&topics, &opts("/b/vibration")).unwrap().1,
            "V"
        );
        let e = resolve_topic(&topics, &opts("vibration")).unwrap_err();
        assert!(e.to_string().contains("ambiguous"), "{e}");
        assert!(e.downcast_ref::<StudyError>().is_some());
        let e = resolve_topic(&topics, &opts("joint_states")).unwrap_err();
        assert!(e.to_string().contains("has no topic `joint_states`"), "{e}");
    }
}
