//! Recovery of a bag whose writer was killed (`kill -9`, power loss) before it finished: the
//! MCAP file then ends in the middle of a chunk, with no summary, no footer and no
//! `metadata.yaml`, and readers that seek through the summary (rosbags, the indexed MCAP
//! reader) refuse it. [`recover`] reads the file front to back, keeps every message up to the
//! first incomplete record, and writes the bag again in full, as `ros2 bag reindex` rebuilds
//! metadata.yaml: a chunked, indexed MCAP of the same file name, and `metadata.yaml`. The
//! damaged file is kept beside it (`<name>.damaged`); nothing is deleted.
//!
//! What can be lost is what was not on disk when the writer died: the chunk being filled
//! (`BagOptions::chunk_size`, 4 MiB uncompressed by default) and the writer's buffer.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use super::bag::{
    BagError, BagInfo, BagOptions, BagWriter, MessageType, QosProfile, TopicId, io_err,
};

/// What [`recover`] found and wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Recovery {
    /// The storage file rewritten.
    pub file: PathBuf,
    /// Where the damaged original was kept.
    pub damaged_copy: PathBuf,
    /// Messages recovered.
    pub messages: u64,
    /// Topics recovered.
    pub topics: usize,
    /// Why the read stopped before the end of the file (the incomplete record), if it did.
    pub stopped_at: Option<String>,
    /// Log time span of the recovered messages [s].
    pub duration_s: f64,
}

/// The one MCAP storage file of bag directory `dir`.
fn storage_file(dir: &Path) -> Result<PathBuf, BagError> {
    let mut found = Vec::new();
    for e in fs::read_dir(dir).map_err(io_err(dir))? {
        let p = e.map_err(io_err(dir))?.path();
        if p.extension().is_some_and(|x| x == "mcap") {
            found.push(p);
        }
    }
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err(BagError::Usage(format!(
            "{}: no .mcap file to recover",
            dir.display()
        ))),
        _ => Err(BagError::Usage(format!(
            "{}: {} .mcap files; recover handles a bag of one storage file",
            dir.display(),
            found.len()
        ))),
    }
}

/// Rebuilds the bag in `dir` from the complete records of its MCAP file (see the module
/// docs). Works on a finished bag too (it is rewritten with the same messages).
pub fn recover(dir: &Path) -> Result<(BagInfo, Recovery), BagError> {
    let path = storage_file(dir)?;
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let damaged = dir.join(format!("{file_name}.damaged"));
    if damaged.exists() {
        return Err(BagError::Usage(format!(
            "{} exists: an earlier recovery's copy; move it away first",
            damaged.display()
        )));
    }
    let bytes = fs::read(&path).map_err(io_err(&path))?;
    fs::rename(&path, &damaged).map_err(io_err(&path))?;
    let mut w = BagWriter::create_file(dir, &file_name, BagOptions::default())?;
    let mut topics: BTreeMap<String, TopicId> = BTreeMap::new();
    let (mut messages, mut stopped_at) = (0u64, None);
    let (mut first, mut last) = (u64::MAX, 0u64);
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())?;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                stopped_at = Some(e.to_string());
                break;
            }
        };
        let id = match topics.get(&m.channel.topic) {
            Some(id) => *id,
            None => {
                let ty = m.channel.schema.as_ref().map_or(
                    MessageType {
                        name: String::new(),
                        definition: String::new(),
                    },
                    |s| MessageType {
                        name: s.name.clone(),
                        definition: String::from_utf8_lossy(&s.data).into_owned(),
                    },
                );
                let qos: Vec<QosProfile> = m
                    .channel
                    .metadata
                    .get("offered_qos_profiles")
                    .and_then(|t| serde_saphyr::from_str(t).ok())
                    .unwrap_or_default();
                let id = w.add_topic(&m.channel.topic, &ty, &qos)?;
                topics.insert(m.channel.topic.clone(), id);
                id
            }
        };
        w.write_cdr(id, m.log_time, &m.data)?;
        messages += 1;
        first = first.min(m.log_time);
        last = last.max(m.log_time);
    }
    let info = w.finish()?;
    let duration_s = if messages > 0 {
        (last - first) as f64 * 1e-9
    } else {
        0.0
    };
    Ok((
        info,
        Recovery {
            file: path,
            damaged_copy: damaged,
            messages,
            topics: topics.len(),
            stopped_at,
            duration_s,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::bag::BagReader;

    /// A bag of `n` messages on two topics, finished, with small chunks.
    fn finished_bag(dir: &Path, n: u64) -> Vec<u8> {
        let opts = BagOptions {
            compression: Some(mcap::Compression::Lz4),
            chunk_size: 4096,
        };
        let mut w = BagWriter::create(dir, opts).unwrap();
        let ty = MessageType::new("std_msgs/msg/Float64", "float64 data", &[]);
        let a = w.add_topic("/a", &ty, &[QosProfile::reliable(10)]).unwrap();
        let b = w.add_topic("/b", &ty, &[QosProfile::reliable(10)]).unwrap();
        for k in 0..n {
            let mut cdr = vec![0u8, 1, 0, 0];
            cdr.extend_from_slice(&(k as f64).to_le_bytes());
            w.write_cdr(
                if k.is_multiple_of(3) { b } else { a },
                1_000 + k * 1_000_000,
                &cdr,
            )
            .unwrap();
        }
        w.finish().unwrap();
        let file = storage_file(dir).unwrap();
        fs::read(file).unwrap()
    }

    /// A writer killed at any byte (the file cut there, no metadata.yaml) leaves a bag that
    /// [`BagReader`] refuses; recovered, it opens, has a summary, and holds the messages of
    /// every complete chunk before the cut, in order, with their values.
    #[test]
    fn a_bag_cut_at_any_byte_is_recovered_up_to_its_last_complete_chunk() {
        let tmp = std::env::temp_dir().join(format!("gt_recover_{}", std::process::id()));
        let _ = fs::remove_dir_all(&tmp);
        let n = 2000;
        let full = finished_bag(&tmp.join("ref"), n);
        let mut prev = 0;
        for frac in [0.1, 0.35, 0.6, 0.85, 0.99] {
            let dir = tmp.join(format!("cut_{frac}"));
            fs::create_dir_all(&dir).unwrap();
            let cut = (full.len() as f64 * frac) as usize;
            fs::write(dir.join("cut_0.mcap"), &full[..cut]).unwrap();
            let err = BagReader::open(&dir)
                .err()
                .expect("no metadata.yaml")
                .to_string();
            assert!(err.contains("bag recover"), "{err}");
            let (info, r) = recover(&dir).unwrap();
            // a cut in the data section stops the read at an incomplete record (one in the
            // summary section after the data-end record does not)
            assert!(r.stopped_at.is_some() || r.messages == n, "{r:?}");
            assert_eq!(info.message_count, r.messages);
            // exactly the messages of the chunks that end before the cut (from the full
            // file's chunk index: message k is logged at 1000 + k ms)
            let summary = mcap::Summary::read(&full).unwrap().unwrap();
            let expected = summary
                .chunk_indexes
                .iter()
                .filter(|c| (c.chunk_start_offset + c.chunk_length) as usize <= cut)
                .map(|c| (c.message_end_time - 1_000) / 1_000_000 + 1)
                .max()
                .unwrap_or(0);
            assert_eq!(r.messages, expected, "cut at {frac}");
            assert!(
                expected > 0 || frac < 0.2,
                "{frac}: nothing before the cut?"
            );
            assert!(r.messages >= prev, "a later cut recovers more");
            prev = r.messages;
            let bag = BagReader::open(&dir).unwrap();
            assert_eq!(bag.summaries().unwrap().len(), 1);
            let mut k = 0u64;
            bag.for_each(None, |m| {
                let v = f64::from_le_bytes(m.data[4..12].try_into().unwrap());
                assert_eq!(v, k as f64);
                assert_eq!(m.topic, if k.is_multiple_of(3) { "/b" } else { "/a" });
                k += 1;
                Ok(())
            })
            .unwrap();
            assert_eq!(k, r.messages);
            assert!(r.damaged_copy.exists());
        }
        // a finished bag is rewritten whole
        let (_, r) = recover(&tmp.join("ref")).unwrap();
        assert_eq!((r.messages, r.stopped_at.as_deref()), (n, None));
        let _ = fs::remove_dir_all(&tmp);
    }
}
