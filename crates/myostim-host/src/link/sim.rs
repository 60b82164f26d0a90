//! A simulated device: the core's `LinkDevice` (exactly what the firmware runs) on the
//! master side of a pseudo-terminal, ticking every 1 ms of wall time in a thread. A
//! client opens the terminal's other side ([`SimDevice::port`]) as it would a board's
//! serial port.

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use myostim_core::link::{EndReason, LinkDevice, Outputs, TxSink, TICK_US};
use myostim_core::safety::Limits;
use myostim_core::stim::BiphasicPulse;
use serialport::{SerialPort, TTYPort};

use super::LinkError;

/// The simulated device's firmware version: the host crate's.
fn version() -> [u8; 3] {
    let v: Vec<u8> = env!("CARGO_PKG_VERSION")
        .split('.')
        .map(|p| p.parse().unwrap_or(0))
        .collect();
    [
        v.first().copied().unwrap_or(0),
        v.get(1).copied().unwrap_or(0),
        v.get(2).copied().unwrap_or(0),
    ]
}

/// A simulated device running in a thread (stopped when dropped).
#[derive(Debug)]
pub struct SimDevice {
    port: String,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

struct Out;

impl Outputs for Out {
    fn deliver(&mut self, _: &BiphasicPulse) {}
    fn zero(&mut self, _: EndReason) {}
}

struct Tx(Vec<u8>);

impl TxSink for Tx {
    fn free(&self) -> usize {
        4096usize.saturating_sub(self.0.len())
    }
    fn write(&mut self, b: &[u8]) {
        self.0.extend_from_slice(b);
    }
}

impl SimDevice {
    /// Starts a device with the built-in limits `limits`.
    pub fn start(limits: Limits) -> Result<Self, LinkError> {
        let mut dev = LinkDevice::new(version(), limits)
            .map_err(|e| LinkError::Io(format!("the simulated device's limits: {e}")))?;
        let (mut master, slave) =
            TTYPort::pair().map_err(|e| LinkError::Io(format!("cannot open a pty: {e}")))?;
        let port = slave
            .name()
            .ok_or_else(|| LinkError::Io("the pty has no name".into()))?;
        // Closed here: a client opens it (exclusively, as a board's port). Until one
        // does, and between clients, the master reads and writes nothing.
        drop(slave);
        master
            .set_timeout(Duration::from_millis(0))
            .map_err(|e| LinkError::Io(format!("pty: {e}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut rx = std::collections::VecDeque::<u8>::new();
            let mut buf = [0u8; 512];
            let mut tx = Tx(Vec::new());
            let start = Instant::now();
            let mut ticks: u64 = 0;
            while !flag.load(Ordering::SeqCst) {
                if let Ok(n) = master.bytes_to_read() {
                    if n > 0 {
                        if let Ok(k) = master.read(&mut buf) {
                            rx.extend(&buf[..k]);
                        }
                    }
                }
                dev.step(&mut || rx.pop_front(), &mut tx, &mut Out);
                if !tx.0.is_empty() {
                    // A pty with no reader fills up: what does not fit is lost, as
                    // on a line nobody listens to.
                    if let Ok(k) = master.write(&tx.0) {
                        tx.0.drain(..k);
                    }
                }
                ticks += 1;
                let due = start + Duration::from_micros(ticks * u64::from(TICK_US));
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
            }
        });
        Ok(SimDevice {
            port,
            stop,
            thread: Some(thread),
        })
    }

    /// The terminal a client opens (`/dev/pts/N`).
    pub fn port(&self) -> &str {
        &self.port
    }
}

impl Drop for SimDevice {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
