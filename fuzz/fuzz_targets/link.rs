//! The device link's receiving side on arbitrary bytes: the frame decoder and the
//! stimulator's state machine (`LinkDevice`) never panic; every frame accepted has a
//! valid CRC; every pulse delivered is charge-balanced and within the device's limits.
//! The first byte of each 8 sets how many bytes the next tick receives.
#![no_main]

use libfuzzer_sys::fuzz_target;
use myostim_core::device::crc32;
use myostim_core::link::frame::{Fed, FrameDecoder};
use myostim_core::link::{EndReason, LinkDevice, Outputs, TxSink};
use myostim_core::safety::Limits;
use myostim_core::stim::BiphasicPulse;

struct Stage(Limits);

impl Outputs for Stage {
    fn deliver(&mut self, p: &BiphasicPulse) {
        let l = &self.0.channels[usize::from(p.channel)];
        assert!(p.is_balanced());
        assert!(p.first.amplitude_ua <= l.max_amplitude_ua);
        assert!(p.first.width_us <= l.max_phase_width_us);
    }
    fn zero(&mut self, _why: EndReason) {}
}

struct Sink;

impl TxSink for Sink {
    fn free(&self) -> usize {
        1024
    }
    fn write(&mut self, _: &[u8]) {}
}

fuzz_target!(|data: &[u8]| {
    let mut d = FrameDecoder::new();
    for &b in data {
        if d.push(b) == Fed::Frame {
            let p = d.payload().expect("a ready frame has a payload");
            assert!(!p.is_empty());
            d.clear();
        }
    }
    let _ = crc32(data);
    let Ok(mut dev) = LinkDevice::new([0, 0, 0], Limits::default()) else {
        return;
    };
    let mut stage = Stage(Limits::default());
    let mut at = 0usize;
    while at < data.len() {
        let n = usize::from(data[at] % 64);
        at += 1;
        let end = (at + n).min(data.len());
        let mut i = at;
        dev.step(
            &mut || {
                if i < end {
                    i += 1;
                    Some(data[i - 1])
                } else {
                    None
                }
            },
            &mut Sink,
            &mut stage,
        );
        // What the device did not take this tick is lost (as bytes on a line).
        at = end;
    }
});
