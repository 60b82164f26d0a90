//! The device form of a stimulation pattern: what the host sends to the stimulator and
//! the firmware decodes, in `no_std`, without an allocator.
//!
//! ```text
//! [ version: u8 = 2 ][ postcard(DevicePattern) ][ CRC-32 of all before it: u32 LE ]
//! ```
//!
//! The CRC is CRC-32/ISO-HDLC (the IEEE 802.3 polynomial, reflected, as in zlib and
//! PNG). [`decode`] rejects the bytes **whole** on the first problem — too short, bad
//! CRC, unknown version, malformed or trailing postcard data, sample counts that do
//! not add up, a pattern that fails the core's validation, or limits that break the
//! code's ceilings — so nothing of a corrupted pattern is ever played. The values are
//! `f32`, as the MCU computes: a pattern encoded on the host and decoded on the MCU is
//! the same `Pattern<f32>` the host's `pattern supervise` plays.

use crate::pattern::{Channel, Pattern, PatternError, Sample, TrainShape};
use crate::safety::{LimitError, Limits, MAX_CHANNELS};
use crate::units::Micros;

/// The version byte this code reads and writes.
pub const VERSION: u8 = 2;
/// The most samples a device pattern holds (all channels together).
pub const MAX_SAMPLES: usize = 512;

/// One channel of a device pattern: its train shape and how many of the pattern's
/// samples (consecutive, in channel order) are its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct DeviceChannel {
    /// Bursts, ramps, interphase gap.
    pub train: TrainShape,
    /// Number of samples.
    pub sample_count: u16,
}

/// A pattern in the device's fixed-capacity storage.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DevicePattern {
    /// The pattern's end (µs).
    pub end: Micros,
    /// The channels, in output order.
    pub channels: heapless::Vec<DeviceChannel, MAX_CHANNELS>,
    /// Every channel's samples, one channel after the other.
    pub samples: heapless::Vec<Sample<f32>, MAX_SAMPLES>,
    /// The limits the pattern was made for; the device plays it within the stricter of
    /// these and its own.
    pub limits: Option<Limits>,
}

impl Default for DevicePattern {
    /// [`DevicePattern::new`].
    fn default() -> Self {
        Self::new()
    }
}

/// Why bytes were rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DecodeError {
    /// Fewer bytes than a version byte and a CRC.
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// The CRC does not match.
    BadCrc {
        /// The CRC carried by the data.
        saved: u32,
        /// The CRC of the data received.
        computed: u32,
    },
    /// An unknown version byte.
    BadVersion {
        /// The version found.
        found: u8,
        /// The version this code reads.
        expected: u8,
    },
    /// The postcard payload does not decode (or holds more than the capacities).
    Malformed,
    /// Bytes left over after the payload.
    TrailingBytes {
        /// How many.
        count: usize,
    },
    /// The channels' sample counts do not add up to the samples present.
    SampleCountMismatch {
        /// The sum of the channels' counts.
        declared: usize,
        /// The samples present.
        present: usize,
    },
    /// The pattern fails the core's validation.
    Pattern(PatternError),
    /// The limits break the code's ceilings.
    Limits(LimitError),
}

impl core::error::Error for DecodeError {}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::TooShort { len } => write!(f, "{len} bytes: too short for a pattern"),
            DecodeError::BadCrc { saved, computed } => {
                write!(
                    f,
                    "bad CRC: the data says {saved:#010x}, the bytes give {computed:#010x}"
                )
            }
            DecodeError::BadVersion { found, expected } => {
                write!(f, "version {found}: this code reads version {expected}")
            }
            DecodeError::Malformed => write!(f, "malformed payload"),
            DecodeError::TrailingBytes { count } => write!(f, "{count} bytes after the payload"),
            DecodeError::SampleCountMismatch { declared, present } => write!(
                f,
                "the channels declare {declared} samples, {present} are present"
            ),
            DecodeError::Pattern(e) => write!(f, "invalid pattern: {e}"),
            DecodeError::Limits(e) => write!(f, "invalid limits: {e}"),
        }
    }
}

/// Why a pattern could not be put in device form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// More channels or samples than the device holds.
    TooLarge {
        /// Channels asked for.
        channels: usize,
        /// Samples asked for.
        samples: usize,
    },
    /// The output buffer is too small.
    BufferTooSmall,
}

impl core::error::Error for EncodeError {}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::TooLarge { channels, samples } => write!(
                f,
                "{channels} channels and {samples} samples: the device holds at most {MAX_CHANNELS} channels and {MAX_SAMPLES} samples"
            ),
            EncodeError::BufferTooSmall => write!(f, "the output buffer is too small"),
        }
    }
}

// Evaluated at compile time: an index out of bounds would stop the build, not the MCU.
#[allow(clippy::indexing_slicing)]
const fn crc_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

static CRC_TABLE: [u32; 256] = crc_table();

/// CRC-32/ISO-HDLC of `data` (check value: `crc32(b"123456789") == 0xCBF4_3926`).
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(data);
    c.finish()
}

/// [`crc32`] computed piece by piece: `update` with each piece in order, then `finish`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crc32(u32);

impl Default for Crc32 {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc32 {
    /// Nothing hashed yet.
    pub const fn new() -> Self {
        Crc32(0xFFFF_FFFF)
    }

    /// Hashes `data` after what was hashed so far.
    #[inline]
    pub fn update(&mut self, data: &[u8]) {
        let mut c = self.0;
        for &b in data {
            let idx = ((c ^ u32::from(b)) & 0xFF) as usize;
            c = CRC_TABLE.get(idx).copied().unwrap_or(0) ^ (c >> 8);
        }
        self.0 = c;
    }

    /// The CRC of everything hashed.
    pub fn finish(self) -> u32 {
        self.0 ^ 0xFFFF_FFFF
    }
}

impl DevicePattern {
    /// An empty pattern (no channel, no sample, end 0): a `const` initialiser for the
    /// static storage [`decode_into`] fills.
    pub const fn new() -> Self {
        DevicePattern {
            end: Micros(0),
            channels: heapless::Vec::new(),
            samples: heapless::Vec::new(),
            limits: None,
        }
    }

    fn clear(&mut self) {
        self.end = Micros(0);
        self.channels.clear();
        self.samples.clear();
        self.limits = None;
    }

    /// The device form of a pattern (and the limits it was made for).
    pub fn from_pattern(p: &Pattern<'_, f32>, limits: Option<Limits>) -> Result<Self, EncodeError> {
        let total: usize = p.channels.iter().map(|c| c.samples.len()).sum();
        let too_large = EncodeError::TooLarge {
            channels: p.channels.len(),
            samples: total,
        };
        let mut channels = heapless::Vec::new();
        let mut samples = heapless::Vec::new();
        for c in p.channels {
            let sample_count = u16::try_from(c.samples.len()).map_err(|_| too_large)?;
            channels
                .push(DeviceChannel {
                    train: c.train,
                    sample_count,
                })
                .map_err(|_| too_large)?;
            for s in c.samples {
                samples.push(*s).map_err(|_| too_large)?;
            }
        }
        Ok(DevicePattern {
            end: p.end,
            channels,
            samples,
            limits,
        })
    }

    /// The channels as the core's borrowed form (make a [`Pattern`] of them with
    /// [`DevicePattern::end`]).
    pub fn core_channels(&self) -> heapless::Vec<Channel<'_, f32>, MAX_CHANNELS> {
        let mut out = heapless::Vec::new();
        let mut at = 0usize;
        for c in &self.channels {
            let n = usize::from(c.sample_count);
            let samples = self.samples.get(at..at + n).unwrap_or(&[]);
            at += n;
            // Capacity is MAX_CHANNELS, as `channels`': the push cannot fail.
            let _ = out.push(Channel {
                samples,
                train: c.train,
            });
        }
        out
    }

    fn check(&self) -> Result<(), DecodeError> {
        let declared: usize = self
            .channels
            .iter()
            .map(|c| usize::from(c.sample_count))
            .sum();
        if declared != self.samples.len() {
            return Err(DecodeError::SampleCountMismatch {
                declared,
                present: self.samples.len(),
            });
        }
        let channels = self.core_channels();
        Pattern {
            channels: &channels,
            end: self.end,
        }
        .validate()
        .map_err(DecodeError::Pattern)?;
        if let Some(l) = &self.limits {
            l.check().map_err(DecodeError::Limits)?;
        }
        Ok(())
    }
}

/// Writes the device form of `pattern` into `buf`; returns the number of bytes used.
pub fn encode(pattern: &DevicePattern, buf: &mut [u8]) -> Result<usize, EncodeError> {
    let (first, rest) = buf.split_first_mut().ok_or(EncodeError::BufferTooSmall)?;
    *first = VERSION;
    let used = postcard::to_slice(pattern, rest)
        .map_err(|_| EncodeError::BufferTooSmall)?
        .len();
    let n = 1 + used;
    let crc = crc32(buf.get(..n).ok_or(EncodeError::BufferTooSmall)?);
    buf.get_mut(n..n + 4)
        .ok_or(EncodeError::BufferTooSmall)?
        .copy_from_slice(&crc.to_le_bytes());
    Ok(n + 4)
}

/// Decodes and validates the device form (see the module docs); nothing is returned
/// unless everything is right. The result is about 12 KiB: on an MCU, decode into a
/// pattern that lives in static memory with [`decode_into`] instead.
pub fn decode(bytes: &[u8]) -> Result<DevicePattern, DecodeError> {
    let mut pattern = DevicePattern::new();
    decode_into(bytes, &mut pattern)?;
    Ok(pattern)
}

/// [`decode`] in place: the same checks and the same result, written into `out`
/// element by element, so that no ~12 KiB `DevicePattern` is ever built on the stack
/// and returned by value (the firmware keeps `out` in static memory; its stack stays
/// a few hundred bytes). On any error `out` is left empty (no channel, no sample, end
/// 0), so nothing of a rejected pattern can be played.
pub fn decode_into(bytes: &[u8], out: &mut DevicePattern) -> Result<(), DecodeError> {
    out.clear();
    let r = decode_in_place(bytes, out);
    if r.is_err() {
        out.clear();
    }
    r
}

/// Pushes the elements of a postcard sequence into a `heapless::Vec` (what heapless's
/// own `Deserialize` does, without building the vector on the stack): too many
/// elements is an error.
struct SeqInto<'a, T, const N: usize>(&'a mut heapless::Vec<T, N>);

impl<'de, T: serde::Deserialize<'de>, const N: usize> serde::de::DeserializeSeed<'de>
    for SeqInto<'_, T, N>
{
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de, T: serde::Deserialize<'de>, const N: usize> serde::de::Visitor<'de>
    for SeqInto<'_, T, N>
{
    type Value = ();
    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "a sequence of at most {N} elements")
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while let Some(v) = seq.next_element()? {
            if self.0.push(v).is_err() {
                return Err(serde::de::Error::invalid_length(N + 1, &self));
            }
        }
        Ok(())
    }
}

fn decode_in_place(bytes: &[u8], out: &mut DevicePattern) -> Result<(), DecodeError> {
    use serde::de::{Deserialize, DeserializeSeed};
    let len = bytes.len();
    if len < 5 {
        return Err(DecodeError::TooShort { len });
    }
    let (body, tail) = bytes.split_at(len - 4);
    let mut saved = [0u8; 4];
    saved.copy_from_slice(tail);
    let saved = u32::from_le_bytes(saved);
    let computed = crc32(body);
    if saved != computed {
        return Err(DecodeError::BadCrc { saved, computed });
    }
    let (&version, payload) = body.split_first().ok_or(DecodeError::TooShort { len })?;
    if version != VERSION {
        return Err(DecodeError::BadVersion {
            found: version,
            expected: VERSION,
        });
    }
    // The fields in declaration order, as the derived `Deserialize` reads them (a
    // postcard struct is its fields one after the other).
    let malformed = |_| DecodeError::Malformed;
    let mut de = postcard::Deserializer::from_bytes(payload);
    out.end = Micros::deserialize(&mut de).map_err(malformed)?;
    SeqInto(&mut out.channels)
        .deserialize(&mut de)
        .map_err(malformed)?;
    SeqInto(&mut out.samples)
        .deserialize(&mut de)
        .map_err(malformed)?;
    out.limits = Option::<Limits>::deserialize(&mut de).map_err(malformed)?;
    let rest = de.finalize().map_err(malformed)?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes { count: rest.len() });
    }
    out.check()
}

/// The largest element of the device form [`StreamDecoder`] holds while it is
/// incomplete (bytes): `Option<Limits>` with every varint at its longest is 617.
pub const STREAM_CARRY: usize = 640;

/// Where a [`StreamDecoder`] is in the device form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    Version,
    End,
    ChannelCount,
    Channels { left: usize },
    SampleCount,
    Samples { left: usize },
    Limits,
    Done,
}

/// Why a piece of an upload was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeedError {
    /// The piece does not start where the previous one ended.
    BadOffset {
        /// The offset expected (bytes received so far).
        expected: u32,
    },
    /// The piece goes past the length announced at the start.
    PastEnd {
        /// The announced length (bytes).
        len: u32,
    },
}

/// [`decode_into`] for bytes that arrive in pieces (an upload over a link): each piece
/// is hashed and parsed as it comes, element by element, straight into the output
/// pattern, so the device keeps no copy of the encoded bytes (only an incomplete
/// element, at most [`STREAM_CARRY`] bytes). [`StreamDecoder::finish`] gives exactly
/// what [`decode_into`] gives for the same bytes, the same error in the same order of
/// checks (length, CRC, version, payload, trailing bytes, content), and leaves the
/// output empty on any error.
#[derive(Debug, Clone)]
pub struct StreamDecoder {
    len: u32,
    received: u32,
    crc: Crc32,
    saved: [u8; 4],
    version: u8,
    stage: Stage,
    failed: bool,
    trailing: u32,
    carry: [u8; STREAM_CARRY],
    carry_len: usize,
}

/// A postcard sequence's length, read as postcard's own `deserialize_seq` reads it: a
/// varint of the target's `usize` (postcard's `u32` on a 32-bit MCU, `u64` on a 64-bit
/// host, the same limits on the varint's length).
fn seq_len<'de>(
    de: &mut postcard::Deserializer<'de, postcard::de_flavors::Slice<'de>>,
) -> Result<usize, postcard::Error> {
    use serde::de::Deserialize;
    #[cfg(target_pointer_width = "64")]
    let n = u64::deserialize(de)?;
    #[cfg(not(target_pointer_width = "64"))]
    let n = u32::deserialize(de)?;
    usize::try_from(n).map_err(|_| postcard::Error::DeserializeBadVarint)
}

/// What parsing one element from the front of the carried bytes gave.
enum Step {
    /// Parsed; this many bytes used.
    Took(usize),
    /// More bytes are needed.
    More,
    /// The bytes cannot be this element.
    Bad,
}

impl StreamDecoder {
    /// A decoder for `len` bytes (the whole device form, CRC included).
    pub const fn new(len: u32) -> Self {
        StreamDecoder {
            len,
            received: 0,
            crc: Crc32::new(),
            saved: [0; 4],
            version: 0,
            stage: Stage::Version,
            failed: false,
            trailing: 0,
            carry: [0; STREAM_CARRY],
            carry_len: 0,
        }
    }

    /// Starts again for `len` bytes, emptying `out`.
    pub fn restart(&mut self, len: u32, out: &mut DevicePattern) {
        self.len = len;
        self.received = 0;
        self.crc = Crc32::new();
        self.saved = [0; 4];
        self.version = 0;
        self.stage = Stage::Version;
        self.failed = false;
        self.trailing = 0;
        self.carry_len = 0;
        out.clear();
    }

    /// The announced length (bytes).
    pub fn len(&self) -> u32 {
        self.len
    }

    /// True when the announced length is 0.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Bytes received so far.
    pub fn received(&self) -> u32 {
        self.received
    }

    /// Takes the piece at `offset` (which must be [`StreamDecoder::received`]), parsing
    /// what it completes into `out`. A refused piece changes nothing.
    pub fn feed(
        &mut self,
        offset: u32,
        data: &[u8],
        out: &mut DevicePattern,
    ) -> Result<(), FeedError> {
        if offset != self.received {
            return Err(FeedError::BadOffset {
                expected: self.received,
            });
        }
        let n = u32::try_from(data.len()).map_err(|_| FeedError::PastEnd { len: self.len })?;
        if n > self.len - self.received {
            return Err(FeedError::PastEnd { len: self.len });
        }
        let body_len = self.len.saturating_sub(4);
        // The body part of the piece, then the CRC's bytes.
        let in_body = body_len.saturating_sub(self.received).min(n) as usize;
        let (body, crc) = data.split_at(in_body);
        self.crc.update(body);
        self.parse(body, out);
        for (k, &b) in crc.iter().enumerate() {
            let at = (self.received as usize + in_body + k).saturating_sub(body_len as usize);
            if let Some(s) = self.saved.get_mut(at) {
                *s = b;
            }
        }
        self.received += n;
        Ok(())
    }

    fn parse(&mut self, mut body: &[u8], out: &mut DevicePattern) {
        while !body.is_empty() {
            if self.failed {
                return;
            }
            if self.stage == Stage::Done {
                self.trailing = self.trailing.saturating_add(body.len() as u32);
                return;
            }
            if self.stage == Stage::Version {
                if let Some((&v, rest)) = body.split_first() {
                    self.version = v;
                    self.stage = Stage::End;
                    body = rest;
                }
                continue;
            }
            let free = STREAM_CARRY - self.carry_len;
            let n = free.min(body.len());
            let (now, rest) = body.split_at(n);
            if let Some(dst) = self.carry.get_mut(self.carry_len..self.carry_len + n) {
                dst.copy_from_slice(now);
            }
            self.carry_len += n;
            body = rest;
            self.drain(out);
            if self.carry_len == STREAM_CARRY && !self.failed && self.stage != Stage::Done {
                // An element larger than any the device form has.
                self.failed = true;
            }
        }
    }

    /// Parses every complete element in the carried bytes.
    fn drain(&mut self, out: &mut DevicePattern) {
        let mut at = 0usize;
        loop {
            let bytes = self.carry.get(at..self.carry_len).unwrap_or(&[]);
            if self.stage == Stage::Done {
                self.trailing = self.trailing.saturating_add(bytes.len() as u32);
                at = self.carry_len;
                break;
            }
            if bytes.is_empty() {
                break;
            }
            match Self::step(&mut self.stage, bytes, out) {
                Step::Took(k) => at += k,
                Step::More => break,
                Step::Bad => {
                    self.failed = true;
                    break;
                }
            }
        }
        self.carry.copy_within(at..self.carry_len, 0);
        self.carry_len -= at;
    }

    fn step(stage: &mut Stage, bytes: &[u8], out: &mut DevicePattern) -> Step {
        use serde::de::Deserialize;
        let mut de = postcard::Deserializer::from_bytes(bytes);
        let r: Result<Stage, postcard::Error> = (|| {
            Ok(match *stage {
                Stage::Version | Stage::Done => *stage,
                Stage::End => {
                    out.end = Micros::deserialize(&mut de)?;
                    Stage::ChannelCount
                }
                Stage::ChannelCount => match seq_len(&mut de)? {
                    n if n > MAX_CHANNELS => return Err(postcard::Error::DeserializeBadEncoding),
                    0 => Stage::SampleCount,
                    n => Stage::Channels { left: n },
                },
                Stage::Channels { left } => {
                    let c = DeviceChannel::deserialize(&mut de)?;
                    out.channels
                        .push(c)
                        .map_err(|_| postcard::Error::DeserializeBadEncoding)?;
                    if left > 1 {
                        Stage::Channels { left: left - 1 }
                    } else {
                        Stage::SampleCount
                    }
                }
                Stage::SampleCount => match seq_len(&mut de)? {
                    n if n > MAX_SAMPLES => return Err(postcard::Error::DeserializeBadEncoding),
                    0 => Stage::Limits,
                    n => Stage::Samples { left: n },
                },
                Stage::Samples { left } => {
                    let s = Sample::<f32>::deserialize(&mut de)?;
                    out.samples
                        .push(s)
                        .map_err(|_| postcard::Error::DeserializeBadEncoding)?;
                    if left > 1 {
                        Stage::Samples { left: left - 1 }
                    } else {
                        Stage::Limits
                    }
                }
                Stage::Limits => {
                    out.limits = Option::<Limits>::deserialize(&mut de)?;
                    Stage::Done
                }
            })
        })();
        match r {
            Ok(next) => match de.finalize() {
                Ok(rest) => {
                    *stage = next;
                    Step::Took(bytes.len() - rest.len())
                }
                Err(_) => Step::Bad,
            },
            Err(postcard::Error::DeserializeUnexpectedEnd) => Step::More,
            Err(_) => Step::Bad,
        }
    }

    /// The whole upload checked as [`decode_into`] checks it: `Ok` leaves the pattern
    /// in `out`, an error leaves `out` empty. Fewer bytes than announced is
    /// [`FinishError::Incomplete`].
    pub fn finish(&mut self, out: &mut DevicePattern) -> Result<(), FinishError> {
        if self.received != self.len {
            out.clear();
            return Err(FinishError::Incomplete {
                received: self.received,
                len: self.len,
            });
        }
        let r = self.verdict(out);
        if r.is_err() {
            out.clear();
        }
        r.map_err(FinishError::Decode)
    }

    fn verdict(&self, out: &DevicePattern) -> Result<(), DecodeError> {
        let len = self.len as usize;
        if len < 5 {
            return Err(DecodeError::TooShort { len });
        }
        let saved = u32::from_le_bytes(self.saved);
        let computed = self.crc.finish();
        if saved != computed {
            return Err(DecodeError::BadCrc { saved, computed });
        }
        if self.version != VERSION {
            return Err(DecodeError::BadVersion {
                found: self.version,
                expected: VERSION,
            });
        }
        if self.failed || self.stage != Stage::Done {
            return Err(DecodeError::Malformed);
        }
        if self.trailing > 0 {
            return Err(DecodeError::TrailingBytes {
                count: self.trailing as usize,
            });
        }
        out.check()
    }
}

/// Why [`StreamDecoder::finish`] refused an upload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FinishError {
    /// Fewer bytes arrived than were announced.
    Incomplete {
        /// Bytes received.
        received: u32,
        /// Bytes announced.
        len: u32,
    },
    /// The bytes are refused, as [`decode_into`] refuses them.
    Decode(DecodeError),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::{Current, Frequency, PulseWidth};

    fn sample(t: u64, pw: f32) -> Sample<f32> {
        Sample {
            start: Micros(t),
            pulse_width: PulseWidth::new(pw).unwrap(),
            amplitude: Current::new(40.0).unwrap(),
            frequency: Frequency::new(20.0).unwrap(),
        }
    }

    fn example() -> DevicePattern {
        let a = [sample(0, 100.0), sample(250_000, 420.0)];
        let b = [sample(0, 0.0)];
        let ch = [
            Channel::new(&a),
            Channel {
                samples: &b,
                train: TrainShape {
                    burst: 2,
                    ..TrainShape::default()
                },
            },
        ];
        DevicePattern::from_pattern(
            &Pattern {
                channels: &ch,
                end: Micros(1_000_000),
            },
            Some(Limits::default()),
        )
        .unwrap()
    }

    /// The former decoder: postcard's derived `Deserialize` building the pattern by value.
    fn decode_by_value(bytes: &[u8]) -> Result<DevicePattern, DecodeError> {
        let body = &bytes[..bytes.len() - 4];
        let (pattern, rest): (DevicePattern, &[u8]) =
            postcard::take_from_bytes(&body[1..]).map_err(|_| DecodeError::Malformed)?;
        if !rest.is_empty() {
            return Err(DecodeError::TrailingBytes { count: rest.len() });
        }
        pattern.check()?;
        Ok(pattern)
    }

    fn with_crc(body: &[u8]) -> std::vec::Vec<u8> {
        let mut b = body.to_vec();
        b.extend_from_slice(&crc32(body).to_le_bytes());
        b
    }

    /// The in-place decoder reads what the derived one reads: every payload byte set
    /// to each of a spread of values (CRC made valid again), every truncation and
    /// extension of the payload, give the same pattern or the same error; on an error
    /// the output is left empty.
    #[test]
    fn in_place_decoding_equals_the_derived_decoder() {
        let p = example();
        let mut buf = [0u8; 4096];
        let n = encode(&p, &mut buf).unwrap();
        let body = &buf[..n - 4];
        let mut out = DevicePattern::new();
        let mut check = |bytes: &[u8]| {
            let r = decode_into(bytes, &mut out);
            let reference = decode_by_value(bytes);
            match (&r, &reference) {
                (Ok(()), Ok(q)) => assert_eq!(&out, q),
                (Err(e), Err(f)) => {
                    assert_eq!(e, f);
                    assert_eq!(out, DevicePattern::new());
                }
                _ => panic!("in place {r:?}, by value {reference:?}"),
            }
            r.is_ok()
        };
        assert!(check(&with_crc(body)));
        let mut cases = 0;
        for i in 1..body.len() {
            for v in [
                0u8,
                1,
                2,
                3,
                0x7f,
                0x80,
                0xff,
                body[i] ^ 1,
                body[i].wrapping_add(1),
            ] {
                let mut b = body.to_vec();
                b[i] = v;
                check(&with_crc(&b));
                cases += 1;
            }
        }
        for k in 1..body.len() {
            check(&with_crc(&body[..k]));
            cases += 1;
        }
        for extra in [&[0u8][..], &[1, 2, 3]] {
            let mut b = body.to_vec();
            b.extend_from_slice(extra);
            assert!(!check(&with_crc(&b)));
            cases += 1;
        }
        assert!(cases > 1000, "{cases} cases");
        // More samples than the device holds: refused, not truncated.
        let mut big = body[..1].to_vec();
        big.push(0); // end = 0 µs
        big.push(0); // no channel
        big.extend_from_slice(&[0x81, 0x04]); // 513 samples (varint)
        assert_eq!(
            decode_into(&with_crc(&big), &mut out),
            Err(DecodeError::Malformed)
        );
    }

    #[test]
    fn crc_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn round_trip_and_every_corruption_is_rejected() {
        let p = example();
        let mut buf = [0u8; 4096];
        let n = encode(&p, &mut buf).unwrap();
        let bytes = &buf[..n];
        assert_eq!(decode(bytes).unwrap(), p);
        // Any single flipped bit is caught (by the CRC at the latest).
        for i in 0..n {
            for bit in 0..8 {
                let mut b = bytes.to_vec();
                b[i] ^= 1 << bit;
                assert!(decode(&b).is_err(), "flip at byte {i} bit {bit} accepted");
            }
        }
        // Every truncation is rejected.
        for k in 0..n {
            assert!(decode(&bytes[..k]).is_err());
        }
        // A wrong version with a valid CRC is named.
        let mut b = bytes.to_vec();
        b[0] = VERSION - 1;
        let crc = crc32(&b[..n - 4]);
        b[n - 4..].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(
            decode(&b),
            Err(DecodeError::BadVersion {
                found: VERSION - 1,
                expected: VERSION
            })
        );
    }

    #[test]
    fn invalid_content_with_a_valid_crc_is_rejected() {
        let mut p = example();
        p.channels[0].sample_count = 3;
        let mut buf = [0u8; 4096];
        let n = encode(&p, &mut buf).unwrap();
        assert!(matches!(
            decode(&buf[..n]),
            Err(DecodeError::SampleCountMismatch {
                declared: 4,
                present: 3
            })
        ));
        let mut p = example();
        p.samples[1].start = Micros(2_000_000); // after the end
        let n = encode(&p, &mut buf).unwrap();
        assert!(matches!(decode(&buf[..n]), Err(DecodeError::Pattern(_))));
        let mut p = example();
        if let Some(l) = p.limits.as_mut() {
            l.channels[0].max_phase_width_us = 500;
        }
        let n = encode(&p, &mut buf).unwrap();
        assert!(matches!(decode(&buf[..n]), Err(DecodeError::Limits(_))));
    }

    #[test]
    fn nan_in_the_payload_is_malformed() {
        let p = example();
        let mut buf = [0u8; 4096];
        let n = encode(&p, &mut buf).unwrap();
        // Find the f32 420.0 and replace it by NaN, then fix the CRC.
        let needle = 420.0f32.to_le_bytes();
        let at = buf[..n].windows(4).position(|w| w == needle).unwrap();
        buf[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        let crc = crc32(&buf[..n - 4]);
        buf[n - 4..n].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(decode(&buf[..n]), Err(DecodeError::Malformed));
    }

    /// The streaming decoder gives what `decode_into` gives, for every corruption of
    /// the example's bytes (each byte set to a spread of values, CRC fixed or not),
    /// every truncation and extension, fed in pieces of 1 to 64 bytes.
    #[test]
    fn streaming_decoding_equals_decode_into() {
        let p = example();
        let mut buf = [0u8; 4096];
        let n = encode(&p, &mut buf).unwrap();
        let good = buf[..n].to_vec();
        let body = &good[..n - 4];
        let mut a = DevicePattern::new();
        let mut b = DevicePattern::new();
        let mut dec = StreamDecoder::new(0);
        let mut piece = 1usize;
        let mut check = |bytes: &[u8]| {
            let want = decode_into(bytes, &mut a);
            dec.restart(bytes.len() as u32, &mut b);
            let mut at = 0;
            while at < bytes.len() {
                let k = piece.min(bytes.len() - at);
                dec.feed(at as u32, &bytes[at..at + k], &mut b).unwrap();
                at += k;
                piece = piece % 64 + 1;
            }
            let got = dec.finish(&mut b);
            assert_eq!(got, want.map_err(FinishError::Decode), "{bytes:?}");
            assert_eq!(a, b);
        };
        check(&good);
        let mut cases = 0;
        for i in 0..body.len() {
            for v in [0u8, 1, 2, 0x7f, 0x80, 0xff, body[i] ^ 1] {
                let mut m = body.to_vec();
                m[i] = v;
                check(&with_crc(&m));
                let mut raw = good.clone();
                raw[i] = v;
                check(&raw);
                cases += 2;
            }
        }
        for k in 0..n {
            check(&good[..k]);
            check(&with_crc(&body[..k.min(body.len())]));
            cases += 2;
        }
        for extra in [&[0u8][..], &[1, 2, 3], &[0x80; 700]] {
            let mut m = body.to_vec();
            m.extend_from_slice(extra);
            check(&with_crc(&m));
            cases += 1;
        }
        assert!(cases > 2000, "{cases} cases");
    }

    #[test]
    fn a_stream_refuses_misplaced_pieces_and_an_early_finish() {
        let p = example();
        let mut buf = [0u8; 4096];
        let n = encode(&p, &mut buf).unwrap();
        let mut out = DevicePattern::new();
        let mut dec = StreamDecoder::new(n as u32);
        dec.feed(0, &buf[..10], &mut out).unwrap();
        assert_eq!(
            dec.feed(5, &buf[5..20], &mut out),
            Err(FeedError::BadOffset { expected: 10 })
        );
        assert_eq!(
            dec.feed(10, &buf[10..n + 1], &mut out),
            Err(FeedError::PastEnd { len: n as u32 })
        );
        assert_eq!(
            dec.finish(&mut out),
            Err(FinishError::Incomplete {
                received: 10,
                len: n as u32
            })
        );
        assert_eq!(out, DevicePattern::new());
    }
}
