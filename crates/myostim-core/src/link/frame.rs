//! Frames: `COBS(postcard(message) ‖ CRC-32(postcard(message)) as u32 LE) ‖ 0x00`.
//!
//! COBS leaves no zero byte inside a frame, so `0x00` delimits frames and a receiver
//! that lost bytes finds the next frame at the next `0x00`. The CRC is CRC-32/ISO-HDLC
//! ([`crate::device::crc32`]) over the postcard bytes. [`FrameDecoder`] takes one byte at
//! a time (bounded, constant work per byte) and keeps at most [`MAX_PAYLOAD`] bytes.

use crate::device::crc32;

/// The most bytes of a frame's payload (postcard message and CRC).
pub const MAX_PAYLOAD: usize = 128;
/// The most bytes of an encoded frame (COBS overhead and the delimiter included).
pub const MAX_FRAME: usize = cobs::max_encoding_length(MAX_PAYLOAD) + 1;

/// Why a frame could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The message does not serialize into [`MAX_PAYLOAD`] − 4 bytes.
    TooLarge,
    /// The output buffer is smaller than the frame.
    BufferTooSmall,
}

/// Writes the frame of `message` into `out`; returns its length (delimiter included).
pub fn encode<T: serde::Serialize>(message: &T, out: &mut [u8]) -> Result<usize, EncodeError> {
    let mut payload = [0u8; MAX_PAYLOAD];
    let n = postcard::to_slice(
        message,
        payload.get_mut(..MAX_PAYLOAD - 4).unwrap_or(&mut []),
    )
    .map_err(|_| EncodeError::TooLarge)?
    .len();
    let crc = crc32(payload.get(..n).unwrap_or(&[]));
    payload
        .get_mut(n..n + 4)
        .ok_or(EncodeError::TooLarge)?
        .copy_from_slice(&crc.to_le_bytes());
    let body = payload.get(..n + 4).ok_or(EncodeError::TooLarge)?;
    let m = cobs::try_encode(body, out).map_err(|_| EncodeError::BufferTooSmall)?;
    *out.get_mut(m).ok_or(EncodeError::BufferTooSmall)? = 0;
    Ok(m + 1)
}

/// What one byte did to a [`FrameDecoder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fed {
    /// Nothing complete yet.
    Pending,
    /// A frame with a valid CRC is ready: [`FrameDecoder::payload`].
    Frame,
    /// A frame was dropped: bad COBS, too long, too short or a bad CRC.
    Dropped(Drop),
}

/// Why a frame was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drop {
    /// Not valid COBS (a run cut short by a delimiter).
    Cobs,
    /// More than [`MAX_PAYLOAD`] bytes (the rest up to the delimiter is skipped).
    TooLong,
    /// Fewer than 5 bytes (a message byte and the CRC).
    TooShort,
    /// The CRC does not match.
    Crc,
}

/// Reassembles frames from bytes (see the module docs).
#[derive(Debug)]
pub struct FrameDecoder {
    cobs: cobs::DecoderState,
    buf: [u8; MAX_PAYLOAD],
    len: usize,
    overflow: bool,
    ready: bool,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// Waiting for a frame.
    pub const fn new() -> Self {
        FrameDecoder {
            cobs: cobs::DecoderState::Idle,
            buf: [0; MAX_PAYLOAD],
            len: 0,
            overflow: false,
            ready: false,
        }
    }

    /// True while a frame is ready and not yet [`FrameDecoder::clear`]ed: bytes pushed
    /// meanwhile are ignored (the caller holds them back).
    pub fn is_ready(&self) -> bool {
        self.ready
    }

    /// The ready frame's message bytes (postcard, CRC checked and removed).
    pub fn payload(&self) -> Option<&[u8]> {
        if self.ready {
            self.buf.get(..self.len.saturating_sub(4))
        } else {
            None
        }
    }

    /// Forgets the ready frame; the next byte starts the next one.
    pub fn clear(&mut self) {
        self.ready = false;
        self.len = 0;
    }

    fn reset(&mut self) {
        self.cobs = cobs::DecoderState::Idle;
        self.len = 0;
        self.overflow = false;
    }

    /// Takes one byte.
    #[inline]
    pub fn push(&mut self, byte: u8) -> Fed {
        if self.ready {
            return Fed::Pending;
        }
        match self.cobs.feed(byte) {
            Ok(cobs::DecodeResult::NoData) => Fed::Pending,
            Ok(cobs::DecodeResult::DataContinue(b)) => {
                match self.buf.get_mut(self.len) {
                    Some(slot) => {
                        *slot = b;
                        self.len += 1;
                    }
                    None => self.overflow = true,
                }
                Fed::Pending
            }
            Ok(cobs::DecodeResult::DataComplete) => self.complete(),
            Err(_) => {
                let why = if self.overflow {
                    Drop::TooLong
                } else {
                    Drop::Cobs
                };
                self.reset();
                Fed::Dropped(why)
            }
        }
    }

    fn complete(&mut self) -> Fed {
        let len = self.len;
        let overflow = self.overflow;
        self.reset();
        if overflow {
            return Fed::Dropped(Drop::TooLong);
        }
        if len < 5 {
            return Fed::Dropped(Drop::TooShort);
        }
        let (body, tail) = self.buf.split_at(len - 4);
        let mut saved = [0u8; 4];
        saved.copy_from_slice(tail.get(..4).unwrap_or(&[0; 4]));
        if crc32(body) != u32::from_le_bytes(saved) {
            return Fed::Dropped(Drop::Crc);
        }
        self.len = len;
        self.ready = true;
        Fed::Frame
    }
}

/// The message in a frame's payload ([`FrameDecoder::payload`]): `None` if it does not
/// parse as a `T`.
pub fn parse<'a, T: serde::Deserialize<'a>>(payload: &'a [u8]) -> Option<T> {
    postcard::from_bytes(payload).ok()
}
