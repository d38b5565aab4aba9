//! rosbag2 bags with MCAP storage: a generic writer (topic, type, `.msg` definition, CDR
//! bytes, log time) that also writes rosbag2's `metadata.yaml` (format version 9), and a
//! reader of such bags (ours, or any rosbag2/`rosbags` MCAP bag with CDR messages).
//!
//! Layout of a bag directory `DIR`: `DIR/metadata.yaml` and `DIR/<name>_0.mcap`, `<name>` the
//! directory's file name, as `ros2 bag record -s mcap` writes it. MCAP: profile `ros2`, one
//! schema per type (encoding `ros2msg`, the full `.msg` text followed by every dependency as
//! `====…\nMSG: pkg/Type\n…`), one channel per topic (message encoding `cdr`, channel metadata
//! `offered_qos_profiles` = the YAML of the same QoS list as in `metadata.yaml`: readers such
//! as `rosbags` match a topic's connection by comparing the two), chunked and indexed, with a
//! `rosbag2` metadata record holding the serialized `metadata.yaml`.
//!
//! Front-end code (files): used by the CLI, never by the physics core.

use std::collections::BTreeMap;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::messages::{self, HEADER_MSG, TIME_MSG, gearbox_twin_msgs as gm};

/// Errors of bag writing and reading.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// File-system error, with the path concerned.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// MCAP encoding or decoding error.
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// CDR serialisation error.
    #[error("CDR: {0}")]
    Cdr(#[from] cdr_encoding::Error),
    /// `metadata.yaml` missing, unreadable or inconsistent.
    #[error("{0}")]
    Metadata(String),
    /// The caller asked for something the bag does not hold (topic, channel) or misused the
    /// writer (unknown topic id, topic added twice).
    #[error("{0}")]
    Usage(String),
}

pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> BagError + '_ {
    move |source| BagError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A ROS 2 message type as a bag records it: `pkg/msg/Type` and its full `ros2msg` definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageType {
    /// `pkg/msg/Type`, e.g. `gearbox_twin_msgs/msg/VibrationBatch`.
    pub name: String,
    /// The type's `.msg` text followed by each dependency (see [`MessageType::new`]).
    pub definition: String,
}

impl MessageType {
    /// `name` (`pkg/msg/Type`) with the `.msg` text `own` and the dependencies `deps`, each
    /// `(pkg/Type, .msg text)`, concatenated in ROS's format (what rosbag2 and Foxglove read):
    /// `own`, then per dependency a line of 80 `=`, `MSG: pkg/Type`, its text.
    pub fn new(name: &str, own: &str, deps: &[(&str, &str)]) -> MessageType {
        let mut definition = own.trim_end().to_string();
        definition.push('\n');
        for (dep, text) in deps {
            definition.push_str(&"=".repeat(80));
            definition.push_str("\nMSG: ");
            definition.push_str(dep);
            definition.push('\n');
            definition.push_str(text.trim_end());
            definition.push('\n');
        }
        MessageType {
            name: name.to_string(),
            definition,
        }
    }

    /// A type whose only dependency is `std_msgs/Header` (and through it
    /// `builtin_interfaces/Time`), like every stamped message of the node.
    pub fn stamped(name: &str, own: &str) -> MessageType {
        MessageType::new(
            name,
            own,
            &[
                ("std_msgs/Header", HEADER_MSG),
                ("builtin_interfaces/Time", TIME_MSG),
            ],
        )
    }
}

/// Messages with a known ROS 2 type, so that a topic can be added by type:
/// [`BagWriter::add_typed_topic`]. The custom types' texts are `include_str!` of
/// `msg/msg/*.msg` (in [`crate::messages`]), so the bag cannot drift from the package.
pub trait RosMessage: Serialize {
    /// The type and its definition.
    fn message_type() -> MessageType;
}

impl RosMessage for gm::VibrationBatch {
    fn message_type() -> MessageType {
        MessageType::stamped(
            "gearbox_twin_msgs/msg/VibrationBatch",
            gm::VIBRATION_BATCH_MSG,
        )
    }
}
impl RosMessage for gm::MeshForceBatch {
    fn message_type() -> MessageType {
        MessageType::stamped(
            "gearbox_twin_msgs/msg/MeshForceBatch",
            gm::MESH_FORCE_BATCH_MSG,
        )
    }
}
impl RosMessage for gm::BearingForceBatch {
    fn message_type() -> MessageType {
        MessageType::stamped(
            "gearbox_twin_msgs/msg/BearingForceBatch",
            gm::BEARING_FORCE_BATCH_MSG,
        )
    }
}
impl RosMessage for gm::LoadSharing {
    fn message_type() -> MessageType {
        MessageType::stamped("gearbox_twin_msgs/msg/LoadSharing", gm::LOAD_SHARING_MSG)
    }
}
impl RosMessage for gm::Energies {
    fn message_type() -> MessageType {
        MessageType::stamped("gearbox_twin_msgs/msg/Energies", gm::ENERGIES_MSG)
    }
}
impl RosMessage for gm::ConditionFeatures {
    fn message_type() -> MessageType {
        MessageType::stamped(
            "gearbox_twin_msgs/msg/ConditionFeatures",
            gm::CONDITION_FEATURES_MSG,
        )
    }
}
impl RosMessage for gm::FaultState {
    fn message_type() -> MessageType {
        MessageType::new(
            "gearbox_twin_msgs/msg/FaultState",
            gm::FAULT_STATE_MSG,
            &[
                ("std_msgs/Header", HEADER_MSG),
                ("builtin_interfaces/Time", TIME_MSG),
                ("gearbox_twin_msgs/Fault", gm::FAULT_MSG),
            ],
        )
    }
}
impl RosMessage for messages::sensor_msgs::JointState {
    fn message_type() -> MessageType {
        MessageType::stamped("sensor_msgs/msg/JointState", JOINT_STATE_MSG)
    }
}

/// `sensor_msgs/msg/JointState` definition (ROS 2 Jazzy, comments shortened).
pub const JOINT_STATE_MSG: &str = "\
# The state of a set of torque controlled joints: position [rad or m], velocity [rad/s or m/s],
# effort [Nm or N]; all arrays empty or of the length of name.
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
";

/// A rosbag2 duration / time in its YAML form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosTime {
    /// Seconds.
    pub sec: i64,
    /// Nanoseconds.
    pub nsec: i64,
}

impl QosTime {
    /// rmw's "infinite" (`RMW_DURATION_INFINITE` as rosbag2 writes it).
    pub const INFINITE: QosTime = QosTime {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
}

/// One offered QoS profile as rosbag2 (format 9) records it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosProfile {
    /// `keep_last` | `keep_all`.
    pub history: String,
    /// History depth.
    pub depth: u32,
    /// `reliable` | `best_effort`.
    pub reliability: String,
    /// `volatile` | `transient_local`.
    pub durability: String,
    /// Deadline.
    pub deadline: QosTime,
    /// Lifespan.
    pub lifespan: QosTime,
    /// `automatic` | `manual_by_topic`.
    pub liveliness: String,
    /// Liveliness lease.
    pub liveliness_lease_duration: QosTime,
    /// ROS namespace conventions off.
    pub avoid_ros_namespace_conventions: bool,
}

impl QosProfile {
    /// The node's publishers: reliable, volatile, keep last `depth`, no deadline/lifespan.
    pub fn reliable(depth: u32) -> QosProfile {
        QosProfile {
            history: "keep_last".into(),
            depth,
            reliability: "reliable".into(),
            durability: "volatile".into(),
            deadline: QosTime::INFINITE,
            lifespan: QosTime::INFINITE,
            liveliness: "automatic".into(),
            liveliness_lease_duration: QosTime::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// `metadata.yaml` of a rosbag2 bag: `rosbag2_bagfile_information`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetadataFile {
    /// The information.
    pub rosbag2_bagfile_information: BagInfo,
}

/// Nanoseconds as rosbag2 writes a duration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Nanoseconds {
    /// Duration [ns].
    pub nanoseconds: u64,
}

/// Nanoseconds since the epoch as rosbag2 writes a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct NanosecondsSinceEpoch {
    /// Time [ns].
    pub nanoseconds_since_epoch: u64,
}

/// The contents of `metadata.yaml` (rosbag2 format version 9; older versions read too).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagInfo {
    /// Format version (9).
    pub version: u32,
    /// `mcap`.
    pub storage_identifier: String,
    /// Last minus first log time.
    pub duration: Nanoseconds,
    /// First log time.
    pub starting_time: NanosecondsSinceEpoch,
    /// All messages.
    pub message_count: u64,
    /// Per topic.
    pub topics_with_message_count: Vec<TopicWithCount>,
    /// `''` (chunk compression is inside MCAP, not rosbag2's).
    #[serde(default)]
    pub compression_format: String,
    /// `''`.
    #[serde(default)]
    pub compression_mode: String,
    /// Storage files, relative to the bag directory.
    pub relative_file_paths: Vec<String>,
    /// Per file.
    #[serde(default)]
    pub files: Vec<FileInfo>,
    /// Free-form key/value pairs.
    #[serde(default)]
    pub custom_data: Option<BTreeMap<String, String>>,
    /// ROS distribution of the writer.
    #[serde(default)]
    pub ros_distro: String,
}

/// One entry of `topics_with_message_count`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithCount {
    /// The topic.
    pub topic_metadata: TopicMetadata,
    /// Its messages.
    pub message_count: u64,
}

/// `topic_metadata` of one topic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    /// Topic name, e.g. `/vibration`.
    pub name: String,
    /// `pkg/msg/Type`.
    #[serde(rename = "type")]
    pub type_name: String,
    /// `cdr`.
    pub serialization_format: String,
    /// Version 9: a list; up to 8: a YAML string (read as [`OfferedQos::Text`]).
    pub offered_qos_profiles: OfferedQos,
    /// RIHS01 type hash, `''` when not computed (ours).
    #[serde(default)]
    pub type_description_hash: String,
}

/// `offered_qos_profiles` in either format.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OfferedQos {
    /// Version 9.
    List(Vec<QosProfile>),
    /// Versions up to 8: the YAML text of the list.
    Text(String),
}

/// One entry of `files`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileInfo {
    /// Relative path.
    pub path: String,
    /// First log time.
    pub starting_time: NanosecondsSinceEpoch,
    /// Last minus first log time.
    pub duration: Nanoseconds,
    /// Messages in the file.
    pub message_count: u64,
}

/// Writer options.
#[derive(Debug, Clone, Copy)]
pub struct BagOptions {
    /// Chunk compression: `None`, `Some(Lz4)` (default: fast, ~2x on our data) or
    /// `Some(Zstd)`.
    pub compression: Option<mcap::Compression>,
    /// Target uncompressed chunk size [bytes] (default 4 MiB).
    pub chunk_size: u64,
}

impl Default for BagOptions {
    fn default() -> Self {
        BagOptions {
            compression: Some(mcap::Compression::Lz4),
            chunk_size: 4 << 20,
        }
    }
}

/// A topic added to a [`BagWriter`] (index into its topics).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicId(usize);

struct TopicState {
    name: String,
    type_name: String,
    qos: Vec<QosProfile>,
    channel_id: u16,
    count: u64,
}

/// Writes one bag directory. Add topics, write messages (any order of log times), then
/// [`BagWriter::finish`]; a writer dropped without `finish` leaves an unindexed MCAP and no
/// `metadata.yaml`.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap: mcap::Writer<BufWriter<fs::File>>,
    topics: Vec<TopicState>,
    schemas: BTreeMap<String, u16>,
    first_ns: Option<u64>,
    last_ns: u64,
    sequence: u32,
    buf: Vec<u8>,
}

impl BagWriter {
    /// Create the bag directory `dir` (it must not exist or be empty, as for `ros2 bag
    /// record -o`) and its MCAP file.
    pub fn create(dir: &Path, opts: BagOptions) -> Result<BagWriter, BagError> {
        if dir.exists() {
            let non_empty = fs::read_dir(dir).map_err(io_err(dir))?.next().is_some();
            if non_empty {
                return Err(BagError::Usage(format!(
                    "bag directory {} exists and is not empty",
                    dir.display()
                )));
            }
        }
        fs::create_dir_all(dir).map_err(io_err(dir))?;
        let base = dir
            .file_name()
            .map_or("bag".into(), |n| n.to_string_lossy().into_owned());
        Self::create_file(dir, &format!("{base}_0.mcap"), opts)
    }

    /// The storage file `file_name` in the existing directory `dir` (created or replaced),
    /// for [`BagWriter::create`] and the recovery of a damaged bag.
    pub(crate) fn create_file(
        dir: &Path,
        file_name: &str,
        opts: BagOptions,
    ) -> Result<BagWriter, BagError> {
        let file_name = file_name.to_string();
        let path = dir.join(&file_name);
        let file = fs::File::create(&path).map_err(io_err(&path))?;
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("gearbox_twin ", env!("CARGO_PKG_VERSION")))
            .compression(opts.compression)
            .chunk_size(Some(opts.chunk_size))
            .create(BufWriter::with_capacity(1 << 20, file))?;
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            file_name,
            mcap,
            topics: Vec::new(),
            schemas: BTreeMap::new(),
            first_ns: None,
            last_ns: 0,
            sequence: 0,
            buf: Vec::new(),
        })
    }

    /// Add a topic of type `ty` offered with `qos` (one profile per publisher).
    pub fn add_topic(
        &mut self,
        topic: &str,
        ty: &MessageType,
        qos: &[QosProfile],
    ) -> Result<TopicId, BagError> {
        if self.topics.iter().any(|t| t.name == topic) {
            return Err(BagError::Usage(format!("topic {topic} added twice")));
        }
        let schema_id = match self.schemas.get(&ty.name) {
            Some(id) => *id,
            None => {
                let id = self
                    .mcap
                    .add_schema(&ty.name, "ros2msg", ty.definition.as_bytes())?;
                self.schemas.insert(ty.name.clone(), id);
                id
            }
        };
        let qos_text = serde_saphyr::to_string(&qos.to_vec())
            .map_err(|e| BagError::Metadata(format!("QoS YAML: {e}")))?;
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_string(),
            qos_text.trim_end().to_string(),
        );
        let channel_id = self.mcap.add_channel(schema_id, topic, "cdr", &meta)?;
        self.topics.push(TopicState {
            name: topic.to_string(),
            type_name: ty.name.clone(),
            qos: qos.to_vec(),
            channel_id,
            count: 0,
        });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// [`BagWriter::add_topic`] for a [`RosMessage`] type, offered as the node does
    /// ([`QosProfile::reliable`] with depth 10).
    pub fn add_typed_topic<T: RosMessage>(&mut self, topic: &str) -> Result<TopicId, BagError> {
        self.add_topic(topic, &T::message_type(), &[QosProfile::reliable(10)])
    }

    /// Write one message already serialised as CDR (encapsulation header included), received
    /// (logged) at `log_time_ns`.
    pub fn write_cdr(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        let t = self
            .topics
            .get_mut(topic.0)
            .ok_or_else(|| BagError::Usage(format!("unknown topic id {}", topic.0)))?;
        t.count += 1;
        self.sequence = self.sequence.wrapping_add(1);
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |f| f.min(log_time_ns)));
        self.last_ns = self.last_ns.max(log_time_ns);
        self.mcap.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: t.channel_id,
                sequence: self.sequence,
                log_time: log_time_ns,
                publish_time: log_time_ns,
            },
            cdr,
        )?;
        Ok(())
    }

    /// Serialise `msg` (into a reused buffer) and write it.
    pub fn write<T: Serialize>(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<(), BagError> {
        let mut buf = std::mem::take(&mut self.buf);
        messages::to_cdr_le_into(msg, &mut buf)?;
        let r = self.write_cdr(topic, log_time_ns, &buf);
        self.buf = buf;
        r
    }

    /// The metadata as it stands (what [`BagWriter::finish`] writes).
    pub fn info(&self) -> BagInfo {
        let start = self.first_ns.unwrap_or(0);
        let duration = self.last_ns.saturating_sub(start);
        let total = self.topics.iter().map(|t| t.count).sum();
        BagInfo {
            version: 9,
            storage_identifier: "mcap".into(),
            duration: Nanoseconds {
                nanoseconds: duration,
            },
            starting_time: NanosecondsSinceEpoch {
                nanoseconds_since_epoch: start,
            },
            message_count: total,
            topics_with_message_count: self
                .topics
                .iter()
                .map(|t| TopicWithCount {
                    topic_metadata: TopicMetadata {
                        name: t.name.clone(),
                        type_name: t.type_name.clone(),
                        serialization_format: "cdr".into(),
                        offered_qos_profiles: OfferedQos::List(t.qos.clone()),
                        type_description_hash: String::new(),
                    },
                    message_count: t.count,
                })
                .collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: vec![self.file_name.clone()],
            files: vec![FileInfo {
                path: self.file_name.clone(),
                starting_time: NanosecondsSinceEpoch {
                    nanoseconds_since_epoch: start,
                },
                duration: Nanoseconds {
                    nanoseconds: duration,
                },
                message_count: total,
            }],
            custom_data: None,
            ros_distro: "jazzy".into(),
        }
    }

    /// Finish the MCAP (summary, indexes, the `rosbag2` metadata record) and write
    /// `metadata.yaml`. Returns the metadata.
    pub fn finish(mut self) -> Result<BagInfo, BagError> {
        let info = self.info();
        let text = serde_saphyr::to_string(&MetadataFile {
            rosbag2_bagfile_information: info.clone(),
        })
        .map_err(|e| BagError::Metadata(format!("metadata.yaml: {e}")))?;
        let inner = serde_saphyr::to_string(&info)
            .map_err(|e| BagError::Metadata(format!("metadata.yaml: {e}")))?;
        self.mcap.write_metadata(&mcap::records::Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::from([("serialized_metadata".to_string(), inner)]),
        })?;
        self.mcap.finish()?;
        let path = self.dir.join(&self.file_name);
        self.mcap.into_inner().flush().map_err(io_err(&path))?;
        let meta = self.dir.join("metadata.yaml");
        fs::write(&meta, text).map_err(io_err(&meta))?;
        Ok(info)
    }
}

/// A bag opened for reading: its metadata and the bytes of its MCAP files.
pub struct BagReader {
    /// The bag directory.
    pub dir: PathBuf,
    /// `metadata.yaml`.
    pub info: BagInfo,
    files: Vec<(PathBuf, Vec<u8>)>,
}

/// One message read from a bag.
#[derive(Debug, Clone)]
pub struct BagMessage<'a> {
    /// Topic name.
    pub topic: &'a str,
    /// `pkg/msg/Type` (the MCAP schema name).
    pub type_name: &'a str,
    /// Log time [ns].
    pub log_time_ns: u64,
    /// CDR bytes (encapsulation header included).
    pub data: &'a [u8],
}

impl BagReader {
    /// Open the bag directory `dir` (`metadata.yaml` and the MCAP files it lists).
    pub fn open(dir: &Path) -> Result<BagReader, BagError> {
        if !dir.is_dir() {
            return Err(BagError::Usage(format!(
                "{} is not a bag directory (no such directory)",
                dir.display()
            )));
        }
        let meta = dir.join("metadata.yaml");
        if !meta.exists() {
            return Err(BagError::Metadata(format!(
                "{}: no metadata.yaml (a recording that was killed before it finished? \
                 `gearbox_twin bag recover {}` rebuilds it from the complete records)",
                dir.display(),
                dir.display()
            )));
        }
        let text = fs::read_to_string(&meta).map_err(io_err(&meta))?;
        let file: MetadataFile = serde_saphyr::from_str(&text)
            .map_err(|e| BagError::Metadata(format!("{}: {e}", meta.display())))?;
        let info = file.rosbag2_bagfile_information;
        if info.storage_identifier != "mcap" {
            return Err(BagError::Metadata(format!(
                "{}: storage `{}`, only mcap is read",
                meta.display(),
                info.storage_identifier
            )));
        }
        let mut files = Vec::new();
        for rel in &info.relative_file_paths {
            let p = dir.join(rel);
            let bytes = fs::read(&p).map_err(io_err(&p))?;
            files.push((p, bytes));
        }
        Ok(BagReader {
            dir: dir.to_path_buf(),
            info,
            files,
        })
    }

    /// Topic names and types from `metadata.yaml`.
    pub fn topics(&self) -> Vec<(String, String)> {
        self.info
            .topics_with_message_count
            .iter()
            .map(|t| {
                (
                    t.topic_metadata.name.clone(),
                    t.topic_metadata.type_name.clone(),
                )
            })
            .collect()
    }

    /// The MCAP summary (statistics, channels, schemas) of each storage file.
    pub fn summaries(&self) -> Result<Vec<mcap::Summary>, BagError> {
        self.files
            .iter()
            .map(|(p, b)| {
                mcap::Summary::read(b)?.ok_or_else(|| {
                    BagError::Metadata(format!("{}: MCAP without a summary", p.display()))
                })
            })
            .collect()
    }

    /// Call `f` on every message of `topic` (all topics when `None`), in file order.
    pub fn for_each(
        &self,
        topic: Option<&str>,
        mut f: impl FnMut(&BagMessage<'_>) -> Result<(), BagError>,
    ) -> Result<(), BagError> {
        for (_, bytes) in &self.files {
            for m in mcap::MessageStream::new(bytes)? {
                let m = m?;
                if topic.is_some_and(|t| t != m.channel.topic) {
                    continue;
                }
                let type_name = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
                f(&BagMessage {
                    topic: &m.channel.topic,
                    type_name,
                    log_time_ns: m.log_time,
                    data: &m.data,
                })?;
            }
        }
        Ok(())
    }
}
