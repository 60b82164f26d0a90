//! Arbitrary bytes, with the CRC re-computed so that the postcard and validation
//! layers are reached, decoded and (when they decode) played for up to 2 s through
//! the stimulator under the stricter of the default limits and the pattern's own.
//! Every emitted pulse is checked against the limits; nothing may panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use myostim_core::device::{crc32, decode};
use myostim_core::pattern::Pattern;
use myostim_core::safety::{Limits, MAX_CHANNELS, WIDTH_CEILING_US};
use myostim_core::stim::BiphasicPulse;
use myostim_core::stimulator::Stimulator;

fuzz_target!(|data: &[u8]| {
    let mut bytes = data.to_vec();
    if bytes.len() >= 5 {
        let n = bytes.len() - 4;
        let c = crc32(&bytes[..n]);
        bytes[n..].copy_from_slice(&c.to_le_bytes());
    }
    let Ok(dp) = decode(&bytes) else { return };
    let limits = dp
        .limits
        .map_or(Limits::default(), |l| Limits::default().tighten(&l));
    let channels = dp.core_channels();
    let pattern = Pattern {
        channels: &channels,
        end: dp.end,
    };
    let Ok(mut stim) = Stimulator::new(&pattern, limits) else { return };
    let mut stage_end: Option<u64> = None;
    let mut last = [None::<u64>; MAX_CHANNELS];
    let mut check = |p: &BiphasicPulse| {
        let lim = limits.channel(p.channel).expect("a channel in use");
        assert_eq!(p.first, p.second, "balanced");
        assert!(p.first.width_us <= lim.max_phase_width_us.min(WIDTH_CEILING_US));
        assert!(p.first.amplitude_ua <= lim.max_amplitude_ua);
        assert!(p.interphase_gap_us <= lim.max_interphase_gap_us);
        assert!(p.charge_pc() <= lim.max_charge_pc());
        if let Some(end) = stage_end {
            assert!(p.t_us >= end + u64::from(limits.min_channel_gap_us), "overlap");
        }
        let c = usize::from(p.channel);
        if let Some(t) = last[c] {
            assert!(p.t_us - t >= u64::from(lim.min_interval_us), "too soon");
        }
        last[c] = Some(p.t_us);
        stage_end = Some(p.end_us());
    };
    let mut now = 0u64;
    while now < dp.end.0.min(2_000_000) {
        stim.supervisor().feed(now);
        stim.tick(now, 1_000, &mut check, &mut |_: &_| {});
        now += 1_000;
    }
});
