//! Recordings as MCAP files (<https://mcap.dev>), readable by the `mcap` Python package and
//! by Foxglove.
//!
//! Every channel carries JSON messages (`message_encoding = "json"`) with a JSON Schema
//! (`schema encoding = "jsonschema"`). A schema here is *flat*: an object whose fields are
//! numbers, integers or strings, each with a unit-carrying name and a description, so
//! that each channel reads back as columns ([`Recording::read`],
//! `myostim.read_recording`). Log and publish times are nanoseconds since the start of
//! the run (the MCAP spec leaves the epoch to the writer; ours is t = 0 of the
//! simulation or pattern), and the file carries a `myostim` metadata record that says
//! so (`time_base`).
//!
//! Writing: make a [`Recorder`], add channels with their [`Schema`], [`Recorder::log`]
//! messages, then [`Recorder::finish`], which writes the file atomically. The standard
//! channels have ready schemas and helpers:
//!
//! | topic | schema | written by |
//! |---|---|---|
//! | `/knee/state` | [`knee_state_schema`] | [`record_trajectory`] (`simulate`) |
//! | `/muscle/<name>/state` | [`muscle_state_schema`] | [`record_trajectory`], muscle simulations |
//! | `/stim/pulses` | [`pulse_schema`] | [`record_pulses`] (`pattern supervise`) |
//! | `/safety/events` | [`event_schema`] | [`record_events`] (`pattern supervise`) |
//! | `/synthesis/iterations` | [`synthesis_iteration_schema`] | [`record_synthesis_iterations`] (`synthesize`) |
//! | `/coactuation/frame` | [`coactuation_frame_schema`] | [`record_coactuation`] (`coactuate`) |
//!
//! A firmware run's semihosting log becomes a recording with the same `/stim/pulses`
//! and `/safety/events` messages as `pattern supervise --record` ([`FirmwareLog`],
//! `myostim record convert-firmware`).

mod firmware;

pub use firmware::{convert as convert_firmware, Converted, FirmwareLog};

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

use mcap::records::MessageHeader;
use myostim_core::safety::Event;
use myostim_core::stim::BiphasicPulse;
use serde_json::{Map, Value};

use crate::simulate::{MuscleSeries, Trajectory};
use crate::{Error, Result};

/// The `time_base` metadata value: what log times count.
pub const TIME_BASE: &str = "nanoseconds since the start of the run";

/// The type of one field of a flat schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A floating-point number (JSON `number`; non-finite values are written as `null`).
    Number,
    /// A whole number (JSON `integer`).
    Integer,
    /// An optional whole number (`integer` or `null`), e.g. a device-wide event's channel.
    OptionalInteger,
    /// Text (JSON `string`).
    Text,
}

/// One field of a flat schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// The field's name, carrying its unit (`force_N`, `t_us`).
    pub name: String,
    /// Its type.
    pub kind: Kind,
    /// What it is, with its unit.
    pub description: String,
}

impl Field {
    /// A field.
    pub fn new(name: &str, kind: Kind, description: &str) -> Self {
        Field {
            name: name.into(),
            kind,
            description: description.into(),
        }
    }
}

/// A flat JSON Schema: a named object type with typed, described fields, all required.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    /// The schema's name (`myostim.KneeState`).
    pub name: String,
    /// What one message is.
    pub description: String,
    /// The fields, in message order.
    pub fields: Vec<Field>,
}

impl Schema {
    /// The JSON Schema document.
    pub fn to_json_schema(&self) -> Value {
        let mut props = Map::new();
        for f in &self.fields {
            let ty = match f.kind {
                Kind::Number => serde_json::json!(["number", "null"]),
                Kind::Integer => serde_json::json!("integer"),
                Kind::OptionalInteger => serde_json::json!(["integer", "null"]),
                Kind::Text => serde_json::json!("string"),
            };
            props.insert(
                f.name.clone(),
                serde_json::json!({"type": ty, "description": f.description}),
            );
        }
        let required: Vec<&str> = self.fields.iter().map(|f| f.name.as_str()).collect();
        serde_json::json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": self.name,
            "description": self.description,
            "type": "object",
            "properties": props,
            "required": required,
            "additionalProperties": false,
        })
    }

    /// Reads a flat schema back from its JSON Schema text (as stored in a recording).
    pub fn from_json_schema(name: &str, text: &[u8]) -> Option<Self> {
        let v: Value = serde_json::from_slice(text).ok()?;
        let props = v.get("properties")?.as_object()?;
        let fields = props
            .iter()
            .map(|(k, p)| {
                let ty = p.get("type")?;
                let types: Vec<&str> = match ty {
                    Value::String(s) => vec![s.as_str()],
                    Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
                    _ => return None,
                };
                let kind = if types.contains(&"string") {
                    Kind::Text
                } else if types.contains(&"integer") {
                    if types.contains(&"null") {
                        Kind::OptionalInteger
                    } else {
                        Kind::Integer
                    }
                } else if types.contains(&"number") {
                    Kind::Number
                } else {
                    return None;
                };
                let description = p
                    .get("description")
                    .and_then(Value::as_str)
                    .unwrap_or("")
                    .to_string();
                Some(Field {
                    name: k.clone(),
                    kind,
                    description,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Schema {
            name: name.into(),
            description: v
                .get("description")
                .and_then(Value::as_str)
                .unwrap_or("")
                .into(),
            fields,
        })
    }
}

fn num(n: &str, d: &str) -> Field {
    Field::new(n, Kind::Number, d)
}

/// `/knee/state`: the knee's angle and velocity.
pub fn knee_state_schema() -> Schema {
    Schema {
        name: "myostim.KneeState".into(),
        description: "State of the seated knee at one instant".into(),
        fields: vec![
            num("t_s", "time since the start (s)"),
            num(
                "knee_flexion_deg",
                "knee flexion (degrees; 0 = full extension)",
            ),
            num("knee_velocity_deg_s", "knee flexion velocity (degrees/s)"),
        ],
    }
}

/// `/muscle/<name>/state`: one muscle's state; `fields` are the model's quantities
/// (unit-carrying name, description with unit), after `t_s`.
pub fn muscle_state_schema(fields: &[(&str, &str)]) -> Schema {
    let mut f = vec![num("t_s", "time since the start (s)")];
    f.extend(fields.iter().map(|(n, d)| num(n, d)));
    Schema {
        name: "myostim.MuscleState".into(),
        description: "State of one stimulated muscle at one instant".into(),
        fields: f,
    }
}

/// The fields of the knee model's muscles in `/muscle/<name>/state`.
pub const KNEE_MUSCLE_FIELDS: [(&str, &str); 6] = [
    ("force_N", "muscle force (N)"),
    (
        "recruitment",
        "recruitment commanded by the pattern (fraction of fibres, 0–1)",
    ),
    ("torque_N_m", "torque about the knee (N·m)"),
    ("pi_c", "chemical control Πc (0–1)"),
    ("stiffness_N_per_m", "contractile element stiffness (N/m)"),
    ("ce_strain", "contractile element strain (dimensionless)"),
];

/// `/stim/pulses`: one biphasic pulse that left the safety supervisor.
pub fn pulse_schema() -> Schema {
    Schema {
        name: "myostim.StimPulse".into(),
        description: "One biphasic pulse emitted by the supervisor".into(),
        fields: vec![
            Field::new(
                "t_us",
                Kind::Integer,
                "leading edge (µs since the start of the pattern)",
            ),
            Field::new("channel", Kind::Integer, "output channel (0-based)"),
            Field::new("muscle", Kind::Text, "the stimulated muscle"),
            Field::new("phase_width_us", Kind::Integer, "width of each phase (µs)"),
            Field::new(
                "interphase_gap_us",
                Kind::Integer,
                "gap between the phases (µs)",
            ),
            num("amplitude_mA", "amplitude of the phases (mA)"),
            num("charge_nC", "charge of one phase (nC)"),
        ],
    }
}

/// `/safety/events`: one clamp, refusal or trip of the supervisor.
pub fn event_schema() -> Schema {
    Schema {
        name: "myostim.SafetyEvent".into(),
        description: "One clamp, refusal or trip of the safety supervisor".into(),
        fields: vec![
            Field::new("t_us", Kind::Integer, "when (µs since the start)"),
            Field::new(
                "channel",
                Kind::OptionalInteger,
                "output channel (0-based), null for device-wide events",
            ),
            Field::new("event", Kind::Text, "what happened"),
            num(
                "requested",
                "the requested value (in unit; null where it was not a number)",
            ),
            num("applied", "the applied value (in unit; 0 for a refusal)"),
            num(
                "limit",
                "the limit involved (in unit, nC for a charge limit; 0 if none)",
            ),
            Field::new("unit", Kind::Text, "unit of requested, applied and limit"),
        ],
    }
}

/// `/synthesis/iterations`: one iteration of a pattern synthesis's solver; `criteria` are
/// further terms (unit-carrying name, description with unit) after the solver's own.
pub fn synthesis_iteration_schema(criteria: &[(&str, &str)]) -> Schema {
    let mut f = vec![
        Field::new(
            "iteration",
            Kind::Integer,
            "iteration number (from 1; the polishing rounds continue the count)",
        ),
        num(
            "cost",
            "the objective's value at the current point (deg²·s + s)",
        ),
        num(
            "violation_tolerances",
            "largest constraint violation, in tolerances (≤ 1: met)",
        ),
        num(
            "step",
            "largest component of the proposed step, |Δx|∞ (x = PW/PWmax, dimensionless)",
        ),
        num(
            "trust_radius",
            "trust-region radius after the iteration (x = PW/PWmax, dimensionless)",
        ),
        num("penalty", "the merit function's penalty ρ (dimensionless)"),
        Field::new(
            "accepted",
            Kind::Integer,
            "1 if the step was accepted, 0 if rejected (or the final check)",
        ),
    ];
    f.extend(criteria.iter().map(|(n, d)| num(n, d)));
    Schema {
        name: "myostim.SynthesisIteration".into(),
        description: "One iteration of a stimulation-pattern synthesis".into(),
        fields: f,
    }
}

/// Records a synthesis's solver history on `/synthesis/iterations`; `t_ns[i]` is when
/// iteration `i` ended (wall-clock ns since the synthesis started).
pub fn record_synthesis_iterations(
    rec: &mut Recorder,
    history: &[crate::synthesis::solver::Iteration],
    t_ns: &[u64],
) -> Result<()> {
    if history.len() != t_ns.len() {
        return Err(rec_error(format!(
            "/synthesis/iterations: {} iterations but {} times",
            history.len(),
            t_ns.len()
        )));
    }
    let id = rec.add_channel("/synthesis/iterations", &synthesis_iteration_schema(&[]))?;
    for (h, &t) in history.iter().zip(t_ns) {
        rec.log(
            id,
            t,
            &[
                h.iteration.into(),
                number(h.cost),
                number(h.violation),
                number(h.step),
                number(h.radius),
                number(h.penalty),
                u8::from(h.accepted).into(),
            ],
        )?;
    }
    Ok(())
}

/// `/coactuation/frame`: one frame of a co-actuated gait cycle: its status, per joint the
/// net moment and its share between orthosis and muscles (`<joint>_moment_N_m`,
/// `<joint>_orthosis_N_m`, `<joint>_muscles_N_m`), and per muscle its activation
/// (`<muscle>_activation`). Values of frames without a solution are `null`.
pub fn coactuation_frame_schema(joints: &[&str], muscles: &[&str]) -> Schema {
    let mut f = vec![
        num("t_s", "time of the frame (s; the gait data's clock)"),
        Field::new(
            "status",
            Kind::Text,
            "solved, almost_solved, infeasible or failed",
        ),
        Field::new(
            "status_code",
            Kind::Integer,
            "0 solved, 1 almost solved, 2 infeasible, 3 failed",
        ),
    ];
    for j in joints {
        f.push(num(
            &format!("{j}_moment_N_m"),
            &format!("net {j} moment required (N·m)"),
        ));
        f.push(num(
            &format!("{j}_orthosis_N_m"),
            &format!("torque delivered by the orthosis at {j} (N·m)"),
        ));
        f.push(num(
            &format!("{j}_muscles_N_m"),
            &format!("torque delivered by the muscles at {j}, Σ r·F (N·m)"),
        ));
    }
    for m in muscles {
        f.push(num(
            &format!("{m}_activation"),
            &format!("activation of {m} (0–1)"),
        ));
    }
    Schema {
        name: "myostim.CoactuationFrame".into(),
        description: "Joint moments shared between muscles and orthosis at one frame".into(),
        fields: f,
    }
}

/// A co-actuation run as series, for [`record_coactuation`]: `[joint][frame]` and
/// `[muscle][frame]`, all on `t_s`.
#[derive(Debug, Clone, Copy)]
pub struct CoactuationSeries<'a> {
    /// Joint names.
    pub joints: &'a [String],
    /// Muscle names.
    pub muscles: &'a [String],
    /// Frame times (s).
    pub t_s: &'a [f64],
    /// Status per frame.
    pub status: &'a [crate::coactuation::qp::FrameStatus],
    /// Net moments (N·m).
    pub moment_nm: &'a [Vec<f64>],
    /// Orthosis torques (N·m).
    pub orthosis_nm: &'a [Vec<f64>],
    /// Muscles' torques (N·m).
    pub muscle_torque_nm: &'a [Vec<f64>],
    /// Activations (0–1).
    pub activation: &'a [Vec<f64>],
    /// Forces (N).
    pub force_n: &'a [Vec<f64>],
    /// Fatigue factors ψ (0–1), for a fatigue run.
    pub psi: Option<&'a [Vec<f64>]>,
    /// FES profiles on the same frames.
    pub fes: Option<&'a crate::coactuation::fes::FesProfiles>,
}

/// Records a co-actuation run: `/coactuation/frame` per frame, and per muscle
/// `/muscle/<name>/state` (activation, force, and ψ and the FES stimulus and excitation
/// when given). Log times count from the first frame.
pub fn record_coactuation(rec: &mut Recorder, s: &CoactuationSeries<'_>) -> Result<()> {
    let n = s.t_s.len();
    let bad = |what: &str| {
        rec_error(format!(
            "co-actuation recording: {what} do not match the {n} frames"
        ))
    };
    let per_frame = |v: &[Vec<f64>], k: usize| v.len() == k && v.iter().all(|r| r.len() == n);
    if s.status.len() != n
        || !per_frame(s.moment_nm, s.joints.len())
        || !per_frame(s.orthosis_nm, s.joints.len())
        || !per_frame(s.muscle_torque_nm, s.joints.len())
    {
        return Err(bad("the joint series"));
    }
    if !per_frame(s.activation, s.muscles.len())
        || !per_frame(s.force_n, s.muscles.len())
        || s.psi.is_some_and(|p| !per_frame(p, s.muscles.len()))
        || s.fes.is_some_and(|f| {
            !per_frame(&f.stimulus, s.muscles.len()) || !per_frame(&f.excitation, s.muscles.len())
        })
    {
        return Err(bad("the muscle series"));
    }
    let joints: Vec<&str> = s.joints.iter().map(String::as_str).collect();
    let muscles: Vec<&str> = s.muscles.iter().map(String::as_str).collect();
    let frame = rec.add_channel(
        "/coactuation/frame",
        &coactuation_frame_schema(&joints, &muscles),
    )?;
    let stim_name = s.fes.map(|f| format!("stimulus_{}", f.unit));
    let stim_desc = s
        .fes
        .map(|f| format!("FES stimulus that produces the activation ({})", f.unit));
    let mut fields: Vec<(&str, &str)> = vec![
        ("activation", "activation (0–1)"),
        ("force_N", "force along the tendon (N)"),
    ];
    if s.psi.is_some() {
        fields.push(("psi", "fatigue factor ψ (0–1; 1 = fresh)"));
    }
    if let (Some(n), Some(d)) = (&stim_name, &stim_desc) {
        fields.push((n, d));
        fields.push(("excitation", "FES excitation (0–1)"));
    }
    let state = muscle_state_schema(&fields);
    let mut ids = Vec::new();
    for m in &muscles {
        ids.push(rec.add_channel(&format!("/muscle/{m}/state"), &state)?);
    }
    let t0 = s.t_s.first().copied().unwrap_or(0.0);
    let task = crate::progress::Task::start("recording frames", n as u64, "frames");
    for k in 0..n {
        task.set(k as u64);
        let t = s.t_s[k];
        let ns = ns_of_s(t - t0);
        let mut v = vec![
            number(t),
            s.status[k].name().into(),
            (s.status[k].code() as u8).into(),
        ];
        for j in 0..joints.len() {
            v.push(number(s.moment_nm[j][k]));
            v.push(number(s.orthosis_nm[j][k]));
            v.push(number(s.muscle_torque_nm[j][k]));
        }
        v.extend(s.activation.iter().map(|a| number(a[k])));
        rec.log(frame, ns, &v)?;
        for (i, id) in ids.iter().enumerate() {
            let mut v = vec![
                number(t),
                number(s.activation[i][k]),
                number(s.force_n[i][k]),
            ];
            if let Some(p) = s.psi {
                v.push(number(p[i][k]));
            }
            if let Some(f) = s.fes {
                v.push(number(f.stimulus[i][k]));
                v.push(number(f.excitation[i][k]));
            }
            rec.log(*id, ns, &v)?;
        }
    }
    Ok(())
}

/// A channel added to a [`Recorder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelId(u16);

fn rec_error(message: String) -> Error {
    Error::Recording {
        origin: None,
        message,
    }
}

fn mcap_error(e: mcap::McapError) -> Error {
    rec_error(format!("MCAP: {e}"))
}

/// Writes an MCAP recording in memory; [`Recorder::finish`] puts it in its file.
pub struct Recorder {
    writer: mcap::Writer<Cursor<Vec<u8>>>,
    channels: Vec<(String, Schema, u32)>,
    metadata: BTreeMap<String, String>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field(
                "channels",
                &self.channels.iter().map(|c| &c.0).collect::<Vec<_>>(),
            )
            .finish()
    }
}

impl Recorder {
    /// A new recording; `command` (e.g. `simulate`) goes into its `myostim` metadata.
    pub fn new(command: &str) -> Result<Self> {
        let options = mcap::WriteOptions::new()
            .compression(None)
            .library(format!("myostim {}", env!("CARGO_PKG_VERSION")));
        let writer = options
            .create(Cursor::new(Vec::new()))
            .map_err(mcap_error)?;
        let mut metadata = BTreeMap::new();
        metadata.insert("command".into(), command.into());
        metadata.insert("time_base".into(), TIME_BASE.into());
        metadata.insert("version".into(), env!("CARGO_PKG_VERSION").into());
        Ok(Recorder {
            writer,
            channels: Vec::new(),
            metadata,
        })
    }

    /// Adds a `key=value` pair to the `myostim` metadata record.
    pub fn set_metadata(&mut self, key: &str, value: &str) {
        self.metadata.insert(key.into(), value.into());
    }

    /// Adds a channel on `topic` with `schema`; a topic can be added once.
    pub fn add_channel(&mut self, topic: &str, schema: &Schema) -> Result<ChannelId> {
        if self.channels.iter().any(|c| c.0 == topic) {
            return Err(rec_error(format!("channel '{topic}' added twice")));
        }
        let data = serde_json::to_vec(&schema.to_json_schema())
            .map_err(|e| rec_error(format!("schema of '{topic}': {e}")))?;
        let sid = self
            .writer
            .add_schema(&schema.name, "jsonschema", &data)
            .map_err(mcap_error)?;
        let cid = self
            .writer
            .add_channel(sid, topic, "json", &BTreeMap::new())
            .map_err(mcap_error)?;
        self.channels.push((topic.into(), schema.clone(), 0));
        debug_assert_eq!(usize::from(cid), self.channels.len());
        Ok(ChannelId(cid))
    }

    /// Logs one message on a channel at `t_ns` (ns since the start). `values` are the
    /// schema's fields in order; a value of the wrong type is an error naming the field.
    pub fn log(&mut self, channel: ChannelId, t_ns: u64, values: &[Value]) -> Result<()> {
        let idx = usize::from(channel.0)
            .checked_sub(1)
            .filter(|&i| i < self.channels.len())
            .ok_or_else(|| rec_error(format!("no channel {}", channel.0)))?;
        let (topic, schema, seq) = &mut self.channels[idx];
        if values.len() != schema.fields.len() {
            return Err(rec_error(format!(
                "channel '{topic}': {} values for {} fields",
                values.len(),
                schema.fields.len()
            )));
        }
        let mut obj = Map::new();
        for (f, v) in schema.fields.iter().zip(values) {
            let ok = match f.kind {
                Kind::Number => v.is_number() || v.is_null(),
                Kind::Integer => v.is_i64() || v.is_u64(),
                Kind::OptionalInteger => v.is_i64() || v.is_u64() || v.is_null(),
                Kind::Text => v.is_string(),
            };
            if !ok {
                return Err(rec_error(format!(
                    "channel '{topic}', field '{}': {v} is not of type {:?}",
                    f.name, f.kind
                )));
            }
            obj.insert(f.name.clone(), v.clone());
        }
        let data = serde_json::to_vec(&Value::Object(obj))
            .map_err(|e| rec_error(format!("channel '{topic}': {e}")))?;
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: channel.0,
                    sequence: *seq,
                    log_time: t_ns,
                    publish_time: t_ns,
                },
                &data,
            )
            .map_err(mcap_error)?;
        *seq = seq.wrapping_add(1);
        Ok(())
    }

    /// Finishes the recording (summary, statistics, indexes) and returns its bytes.
    pub fn finish_bytes(mut self) -> Result<Vec<u8>> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: "myostim".into(),
                metadata: self.metadata.clone(),
            })
            .map_err(mcap_error)?;
        self.writer.finish().map_err(mcap_error)?;
        Ok(self.writer.into_inner().into_inner())
    }

    /// Finishes the recording and writes it to `path` atomically.
    pub fn finish(self, path: &Path) -> Result<()> {
        let bytes = self.finish_bytes().map_err(|e| e.with_origin(path))?;
        crate::io::write_atomic(path, |w| w.write_all(&bytes))
    }
}

/// A number as JSON (`null` when not finite, which JSON cannot hold).
pub fn number(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

fn ns_of_s(t_s: f64) -> u64 {
    // Simulation times are whole µs (the core's clock), so this is exact.
    (t_s * 1e6).round().max(0.0) as u64 * 1000
}

/// Records a knee trajectory: `/knee/state` and `/muscle/<name>/state` for both
/// muscles, one message per row.
pub fn record_trajectory(rec: &mut Recorder, traj: &Trajectory) -> Result<()> {
    let knee = rec.add_channel("/knee/state", &knee_state_schema())?;
    let ms = muscle_state_schema(&KNEE_MUSCLE_FIELDS);
    let muscles: [(&str, &MuscleSeries); 2] = [
        ("quadriceps", &traj.quadriceps),
        ("hamstrings", &traj.hamstrings),
    ];
    let mut ids = Vec::new();
    for (name, _) in &muscles {
        ids.push(rec.add_channel(&format!("/muscle/{name}/state"), &ms)?);
    }
    let task = crate::progress::Task::start("recording states", traj.t_s.len() as u64, "rows");
    for i in 0..traj.t_s.len() {
        task.set(i as u64);
        let t = traj.t_s[i];
        let ns = ns_of_s(t);
        rec.log(
            knee,
            ns,
            &[
                number(t),
                number(traj.knee_flexion_deg[i]),
                number(traj.knee_velocity_deg_s[i]),
            ],
        )?;
        for ((_, m), id) in muscles.iter().zip(&ids) {
            rec.log(
                *id,
                ns,
                &[
                    number(t),
                    number(m.force_n[i]),
                    number(m.recruitment[i]),
                    number(m.torque_n_m[i]),
                    number(m.pi_c[i]),
                    number(m.stiffness_n_per_m[i]),
                    number(m.ce_strain[i]),
                ],
            )?;
        }
    }
    Ok(())
}

/// Records pulses on `/stim/pulses`; `muscles` names the channels (index = channel).
pub fn record_pulses(
    rec: &mut Recorder,
    pulses: &[BiphasicPulse],
    muscles: &[String],
) -> Result<()> {
    let id = rec.add_channel("/stim/pulses", &pulse_schema())?;
    let task = crate::progress::Task::start("recording pulses", pulses.len() as u64, "pulses");
    for (k, p) in pulses.iter().enumerate() {
        task.set(k as u64);
        let muscle = muscles
            .get(usize::from(p.channel))
            .cloned()
            .unwrap_or_else(|| format!("channel{}", p.channel));
        rec.log(
            id,
            p.t_us.saturating_mul(1000),
            &[
                p.t_us.into(),
                p.channel.into(),
                muscle.into(),
                p.first.width_us.into(),
                p.interphase_gap_us.into(),
                number(f64::from(p.first.amplitude_ua) / 1000.0),
                number(p.charge_pc() as f64 / 1000.0),
            ],
        )?;
    }
    Ok(())
}

/// Records supervisor events on `/safety/events`.
pub fn record_events(rec: &mut Recorder, events: &[Event]) -> Result<()> {
    let id = rec.add_channel("/safety/events", &event_schema())?;
    for e in events {
        rec.log(
            id,
            e.t_us.saturating_mul(1000),
            &[
                e.t_us.into(),
                e.channel.map_or(Value::Null, Value::from),
                e.reason.name().into(),
                number(e.requested()),
                number(e.applied()),
                number(e.limit()),
                e.reason.unit().into(),
            ],
        )?;
    }
    Ok(())
}

/// The values of one field of a recorded channel, one per message.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Numbers and integers (`null` read as NaN).
    Numbers(Vec<f64>),
    /// Text.
    Texts(Vec<String>),
}

impl Column {
    /// The number of values.
    pub fn len(&self) -> usize {
        match self {
            Column::Numbers(v) => v.len(),
            Column::Texts(v) => v.len(),
        }
    }

    /// Whether it has no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One channel of a recording, as columns.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedChannel {
    /// The topic (`/knee/state`).
    pub topic: String,
    /// The schema's name, and its fields when it is a flat JSON Schema.
    pub schema_name: String,
    /// The schema's encoding (`jsonschema`).
    pub schema_encoding: String,
    /// The messages' encoding (`json`).
    pub message_encoding: String,
    /// Each message's log time (ns since the start).
    pub log_time_ns: Vec<u64>,
    /// Per field (in schema order; fields of messages not in the schema after them), its
    /// values. Empty when the messages are not JSON objects.
    pub fields: Vec<(String, Column)>,
}

/// A recording read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The `myostim` metadata (command, time base, version), if present.
    pub metadata: BTreeMap<String, String>,
    /// The channels, by topic order of first appearance.
    pub channels: Vec<RecordedChannel>,
    /// The MCAP library that wrote the file.
    pub library: String,
}

/// What [`check_structure`] found in a file's records.
struct Structure {
    /// The header's library.
    library: String,
    /// The metadata records, in file order.
    metadata: Vec<mcap::records::Metadata>,
}

/// Walks every record of an MCAP file with every check the format allows, and
/// cross-checks the summary against the data: the magic at both ends and nothing after
/// it; each record's length within the file; the chunk CRCs, the data section's CRC (in
/// the data end record) and the summary section's CRC (in the footer, which covers the
/// footer's own offsets); one header first and one footer last; the footer's summary
/// offset pointing at the summary that [`mcap::Summary::read`] parses; the statistics
/// record's message, channel, schema and metadata counts and its time span equal to what
/// the data holds; every metadata index pointing at a metadata record of its name. A CRC
/// of 0 means the writer computed none (MCAP specification) and is not checked.
fn check_structure(bytes: &[u8]) -> Result<Structure> {
    use mcap::records::Record;
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let bad = |what: String| rec_error(format!("malformed MCAP: {what}"));
    // The records inside each chunk must fit it before the strict pass walks them (the
    // mcap crate's reader would otherwise underflow on an inner length past the chunk).
    for record in mcap::read::LinearReader::new(bytes).map_err(|e| bad(e.to_string()))? {
        if let Record::Chunk { header, data } = record.map_err(|e| bad(e.to_string()))? {
            if header.compression.is_empty() && header.uncompressed_size != data.len() as u64 {
                return Err(bad(format!(
                    "a chunk of {} bytes says it holds {}",
                    data.len(),
                    header.uncompressed_size
                )));
            }
            let mut at = 0usize;
            while at < data.len() {
                let fits = data
                    .get(at + 1..at + 9)
                    .and_then(|b| <[u8; 8]>::try_from(b).ok())
                    .map(u64::from_le_bytes)
                    .and_then(|len| usize::try_from(len).ok())
                    .and_then(|len| (at + 9).checked_add(len))
                    .filter(|&end| end <= data.len());
                match fits {
                    Some(end) => at = end,
                    None => {
                        return Err(bad(format!(
                            "a record at byte {at} of a chunk runs past the chunk's end"
                        )))
                    }
                }
            }
        }
    }
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_check_finishes_after_end_magic(true)
            .with_record_length_limit(bytes.len()),
    );
    let mut pos = 0usize;
    let mut library: Option<String> = None;
    let mut records = 0usize;
    let mut metadata = Vec::new();
    let mut messages = 0u64;
    let mut channels = std::collections::BTreeSet::new();
    let mut schemas = std::collections::BTreeSet::new();
    let mut span: Option<(u64, u64)> = None;
    let mut footer = None;
    let mut data_end = false;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| bad(e.to_string()))? {
            LinearReadEvent::ReadRequest(need) => {
                let take = need.min(bytes.len() - pos);
                reader.insert(take).copy_from_slice(&bytes[pos..pos + take]);
                reader.notify_read(take);
                pos += take;
            }
            LinearReadEvent::Record { opcode, data } => {
                let record = mcap::parse_record(opcode, data).map_err(|e| bad(e.to_string()))?;
                if footer.is_some() {
                    return Err(bad("a record after the footer".into()));
                }
                match (&record, records) {
                    (Record::Header(h), 0) => library = Some(h.library.clone()),
                    (Record::Header(_), _) => return Err(bad("a second header record".into())),
                    (_, 0) => return Err(bad("the first record is not the header".into())),
                    _ => {}
                }
                records += 1;
                match record {
                    Record::Message { header, .. } => {
                        if data_end {
                            return Err(bad("a message after the data end record".into()));
                        }
                        messages += 1;
                        let t = header.log_time;
                        span = Some(span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
                    }
                    Record::Channel(c) => {
                        channels.insert(c.id);
                    }
                    Record::Schema { header, .. } => {
                        schemas.insert(header.id);
                    }
                    Record::Metadata(m) if !data_end => metadata.push(m),
                    Record::DataEnd(_) => data_end = true,
                    Record::Footer(f) => footer = Some(f),
                    _ => {}
                }
            }
        }
    }
    let footer = footer.ok_or_else(|| bad("no footer record".into()))?;
    let library = library.ok_or_else(|| bad("no header record".into()))?;
    if !data_end {
        return Err(bad("no data end record".into()));
    }
    let summary = mcap::Summary::read(bytes).map_err(|e| bad(format!("summary: {e}")))?;
    match (&summary, footer.summary_start) {
        (None, 0) => {}
        (None, at) => {
            return Err(bad(format!(
                "the footer puts a summary at byte {at}, there is none"
            )))
        }
        (Some(_), 0) => return Err(bad("a summary the footer does not point to".into())),
        (Some(_), _) => {}
    }
    if let Some(summary) = &summary {
        if let Some(st) = &summary.stats {
            let (start, end) = span.unwrap_or((0, 0));
            let found = [
                ("messages", st.message_count, messages),
                (
                    "channels",
                    u64::from(st.channel_count),
                    channels.len() as u64,
                ),
                ("schemas", u64::from(st.schema_count), schemas.len() as u64),
                (
                    "metadata records",
                    u64::from(st.metadata_count),
                    metadata.len() as u64,
                ),
                ("first message time (ns)", st.message_start_time, start),
                ("last message time (ns)", st.message_end_time, end),
            ];
            for (what, said, counted) in found {
                if said != counted {
                    return Err(bad(format!(
                        "the statistics record says {said} {what}, the data has {counted}"
                    )));
                }
            }
        }
        if !summary.metadata_indexes.is_empty() && summary.metadata_indexes.len() != metadata.len()
        {
            return Err(bad(format!(
                "{} metadata index records for {} metadata records",
                summary.metadata_indexes.len(),
                metadata.len()
            )));
        }
        for (k, ix) in summary.metadata_indexes.iter().enumerate() {
            let m = mcap::read::metadata(bytes, ix)
                .map_err(|e| bad(format!("metadata index {k} (byte {}): {e}", ix.offset)))?;
            if m.name != ix.name || metadata.get(k) != Some(&m) {
                return Err(bad(format!(
                    "metadata index {k} names {:?}, the record at byte {} is {:?}",
                    ix.name, ix.offset, m.name
                )));
            }
        }
    }
    Ok(Structure { library, metadata })
}

impl Recording {
    /// Reads and checks an MCAP file (magic, records, CRCs, summary; see
    /// [`check_structure`]).
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|error| Error::Io {
            action: "cannot read",
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_bytes(&bytes).map_err(|e| e.with_origin(path))
    }

    /// Reads a recording from its bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let mut channels: Vec<RecordedChannel> = Vec::new();
        let mut index: BTreeMap<u16, usize> = BTreeMap::new();
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(rec_error(
                "not an MCAP file (it does not start with the MCAP magic bytes)".into(),
            ));
        }
        let checked = check_structure(bytes)?;
        let library = checked.library;
        let metadata = checked
            .metadata
            .into_iter()
            .find(|m| m.name == "myostim")
            .map(|m| m.metadata)
            .unwrap_or_default();
        for m in mcap::MessageStream::new(bytes)
            .map_err(|e| rec_error(format!("not an MCAP file: {e}")))?
        {
            let m = m.map_err(|e| rec_error(format!("malformed MCAP: {e}")))?;
            let i = *index.entry(m.channel.id).or_insert_with(|| {
                let (schema_name, schema_encoding, fields) = match &m.channel.schema {
                    Some(s) => {
                        let fields = Schema::from_json_schema(&s.name, &s.data)
                            .map(|sc| {
                                sc.fields
                                    .into_iter()
                                    .map(|f| {
                                        let col = match f.kind {
                                            Kind::Text => Column::Texts(Vec::new()),
                                            _ => Column::Numbers(Vec::new()),
                                        };
                                        (f.name, col)
                                    })
                                    .collect()
                            })
                            .unwrap_or_default();
                        (s.name.clone(), s.encoding.clone(), fields)
                    }
                    None => (String::new(), String::new(), Vec::new()),
                };
                channels.push(RecordedChannel {
                    topic: m.channel.topic.clone(),
                    schema_name,
                    schema_encoding,
                    message_encoding: m.channel.message_encoding.clone(),
                    log_time_ns: Vec::new(),
                    fields,
                });
                channels.len() - 1
            });
            let ch = &mut channels[i];
            let n = ch.log_time_ns.len();
            ch.log_time_ns.push(m.log_time);
            if ch.message_encoding != "json" {
                continue;
            }
            let v: Value = serde_json::from_slice(&m.data).map_err(|e| {
                rec_error(format!(
                    "channel '{}', message {n}: not JSON: {e}",
                    ch.topic
                ))
            })?;
            let obj = v.as_object().ok_or_else(|| {
                rec_error(format!(
                    "channel '{}', message {n}: not a JSON object",
                    ch.topic
                ))
            })?;
            for (k, _) in obj {
                if !ch.fields.iter().any(|(f, _)| f == k) {
                    let col = if obj[k].is_string() {
                        Column::Texts(vec![String::new(); n])
                    } else {
                        Column::Numbers(vec![f64::NAN; n])
                    };
                    ch.fields.push((k.clone(), col));
                }
            }
            for (f, col) in &mut ch.fields {
                let x = obj.get(f.as_str()).unwrap_or(&Value::Null);
                match col {
                    Column::Numbers(v) => v.push(x.as_f64().unwrap_or(f64::NAN)),
                    Column::Texts(v) => v.push(match x {
                        Value::String(s) => s.clone(),
                        Value::Null => String::new(),
                        other => other.to_string(),
                    }),
                }
            }
        }
        Ok(Recording {
            metadata,
            channels,
            library,
        })
    }

    /// The channel on `topic`, if any.
    pub fn channel(&self, topic: &str) -> Option<&RecordedChannel> {
        self.channels.iter().find(|c| c.topic == topic)
    }

    /// A summary: per channel its topic, schema, message count and time span (s), as
    /// JSON (`record info --json`).
    pub fn summary_json(&self) -> Value {
        let chans: Vec<Value> = self
            .channels
            .iter()
            .map(|c| {
                serde_json::json!({
                    "topic": c.topic,
                    "schema": c.schema_name,
                    "schema_encoding": c.schema_encoding,
                    "message_encoding": c.message_encoding,
                    "messages": c.log_time_ns.len(),
                    "start_s": c.log_time_ns.first().map(|t| *t as f64 / 1e9),
                    "end_s": c.log_time_ns.last().map(|t| *t as f64 / 1e9),
                    "fields": c.fields.iter().map(|(f, _)| f.clone()).collect::<Vec<_>>(),
                })
            })
            .collect();
        serde_json::json!({
            "library": self.library,
            "metadata": self.metadata,
            "messages": self.channels.iter().map(|c| c.log_time_ns.len()).sum::<usize>(),
            "channels": chans,
        })
    }
}

impl RecordedChannel {
    /// The numeric field `name`, if any.
    pub fn numbers(&self, name: &str) -> Option<&[f64]> {
        self.fields.iter().find_map(|(f, c)| match c {
            Column::Numbers(v) if f == name => Some(v.as_slice()),
            _ => None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_in_memory() {
        let mut r = Recorder::new("test").unwrap();
        let s = muscle_state_schema(&[("force_N", "force (N)")]);
        let a = r.add_channel("/muscle/soleus/state", &s).unwrap();
        let e = r.add_channel("/safety/events", &event_schema()).unwrap();
        for i in 0..5u64 {
            r.log(
                a,
                i * 1_000_000,
                &[number(i as f64 * 1e-3), number(10.0 * i as f64)],
            )
            .unwrap();
        }
        r.log(
            e,
            7,
            &[
                7u64.into(),
                Value::Null,
                "watchdog".into(),
                number(1.0),
                number(0.0),
                number(0.0),
                "".into(),
            ],
        )
        .unwrap();
        assert!(r.log(a, 0, &[number(0.0)]).is_err());
        assert!(r.log(a, 0, &["x".into(), number(0.0)]).is_err());
        assert!(r.add_channel("/safety/events", &event_schema()).is_err());
        let bytes = r.finish_bytes().unwrap();
        let rec = Recording::from_bytes(&bytes).unwrap();
        assert_eq!(rec.metadata["command"], "test");
        assert_eq!(rec.metadata["time_base"], TIME_BASE);
        let m = rec.channel("/muscle/soleus/state").unwrap();
        assert_eq!(m.schema_name, "myostim.MuscleState");
        assert_eq!(
            m.log_time_ns,
            vec![0, 1_000_000, 2_000_000, 3_000_000, 4_000_000]
        );
        assert_eq!(
            m.numbers("force_N").unwrap(),
            &[0.0, 10.0, 20.0, 30.0, 40.0]
        );
        let ev = rec.channel("/safety/events").unwrap();
        assert!(ev.numbers("channel").unwrap()[0].is_nan());
        assert!(Recording::from_bytes(&bytes[..bytes.len() - 3]).is_err());
        assert!(Recording::from_bytes(b"not mcap").is_err());
    }

    #[test]
    fn every_flipped_bit_is_refused() {
        // Data section, summary, footer and metadata: one flipped bit anywhere in the
        // file is refused (CRCs, lengths, magic, the summary's cross-checks).
        let mut r = Recorder::new("test").unwrap();
        r.set_metadata("note", "flip");
        let a = r
            .add_channel(
                "/muscle/soleus/state",
                &muscle_state_schema(&[("force_N", "force (N)")]),
            )
            .unwrap();
        for i in 0..3u64 {
            r.log(a, i * 1000, &[number(i as f64), number(2.0 * i as f64)])
                .unwrap();
        }
        let bytes = r.finish_bytes().unwrap();
        Recording::from_bytes(&bytes).unwrap();
        let mut accepted = Vec::new();
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 1 << (i % 8);
            if Recording::from_bytes(&b).is_ok() {
                accepted.push(i);
            }
        }
        assert!(
            accepted.is_empty(),
            "{} of {} flips accepted, at bytes {:?}",
            accepted.len(),
            bytes.len(),
            &accepted[..accepted.len().min(20)]
        );
    }

    #[test]
    fn schema_round_trips_through_json_schema() {
        for s in [
            knee_state_schema(),
            pulse_schema(),
            event_schema(),
            synthesis_iteration_schema(&[("tracking_deg2", "tracking error (deg²)")]),
            coactuation_frame_schema(&["hip", "knee"], &["vasti", "hamstrings"]),
        ] {
            let text = serde_json::to_vec(&s.to_json_schema()).unwrap();
            let back = Schema::from_json_schema(&s.name, &text).unwrap();
            assert_eq!(back, s);
        }
    }
}
