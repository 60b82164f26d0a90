//! `Device`: the stimulator over its serial link (`myostim_host::link`), or a simulated
//! one. Every request, retransmission, refusal and the telemetry's collection is
//! myostim-host's; this only converts.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use myostim_core::link::{Command, Reply};
use myostim_core::safety::Event;
use myostim_core::stim::BiphasicPulse;
use myostim_host::link::{self, Client, LinkError, SimDevice, Telemetry};
use myostim_host::supervise;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::errors::{to_py, DeviceError};
use crate::safety::{or_default, PyLimits};
use crate::Pattern;

struct Shared {
    client: Mutex<Client>,
    telemetry: Mutex<Telemetry>,
    running: AtomicBool,
    closed: AtomicBool,
    port: String,
}

impl Shared {
    fn err(&self, e: LinkError) -> PyErr {
        to_py(myostim_host::Error::from((self.port.clone(), e)))
    }

    fn call(&self, c: Command<'_>) -> PyResult<Reply> {
        // Telemetry that arrives meanwhile stays queued in the client for `telemetry()`.
        let mut cl = self
            .client
            .lock()
            .map_err(|_| DeviceError::new_err("link poisoned"))?;
        cl.call(c).map_err(|e| self.err(e))
    }
}

/// The stimulator over its serial port: `Device(port)` or `Device.sim()`, best used as
/// a context manager (`with Device(port) as d:`), which sends an emergency stop when the
/// block is left while a pattern plays. With `auto_heartbeat` (the default) a thread
/// feeds the device's watchdog every 100 ms while a pattern plays.
#[pyclass(module = "myostim._native")]
pub(crate) struct Device {
    shared: Arc<Shared>,
    _sim: Option<SimDevice>,
    beat: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Device({})", self.shared.port)
    }
}

fn open(port: &str, sim: Option<SimDevice>, auto_heartbeat: bool) -> PyResult<Device> {
    let p = link::open_port(port)
        .map_err(|e| to_py(myostim_host::Error::from((port.to_string(), e))))?;
    let shared = Arc::new(Shared {
        client: Mutex::new(Client::new(p)),
        telemetry: Mutex::new(Telemetry::default()),
        running: AtomicBool::new(false),
        closed: AtomicBool::new(false),
        port: port.to_string(),
    });
    let beat = auto_heartbeat.then(|| {
        let s = shared.clone();
        std::thread::spawn(move || {
            while !s.closed.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(100));
                if s.running.load(Ordering::SeqCst) {
                    let _ = s.call(Command::Heartbeat);
                }
            }
        })
    });
    let d = Device {
        shared,
        _sim: sim,
        beat,
    };
    d.shared.call(Command::Hello {
        protocol: myostim_core::link::PROTOCOL_VERSION,
    })?;
    Ok(d)
}

fn pulses_dict<'py>(py: Python<'py>, p: &[BiphasicPulse]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&BiphasicPulse) -> i64| -> Vec<i64> { p.iter().map(f).collect() };
    d.set_item(
        "t_us",
        PyArray1::from_vec(py, col(&|x| i64::try_from(x.t_us).unwrap_or(i64::MAX))),
    )?;
    d.set_item(
        "channel",
        PyArray1::from_vec(py, col(&|x| i64::from(x.channel))),
    )?;
    d.set_item(
        "phase_width_us",
        PyArray1::from_vec(py, col(&|x| i64::from(x.first.width_us))),
    )?;
    d.set_item(
        "interphase_gap_us",
        PyArray1::from_vec(py, col(&|x| i64::from(x.interphase_gap_us))),
    )?;
    let a: Vec<f64> = p
        .iter()
        .map(|x| f64::from(x.first.amplitude_ua) / 1000.0)
        .collect();
    d.set_item("amplitude_mA", PyArray1::from_vec(py, a))?;
    let q: Vec<f64> = p.iter().map(|x| x.charge_pc() as f64 / 1000.0).collect();
    d.set_item("charge_nC", PyArray1::from_vec(py, q))?;
    Ok(d)
}

fn events_dict<'py>(py: Python<'py>, e: &[Event]) -> PyResult<Bound<'py, PyDict>> {
    let np = py.import("numpy")?;
    let strs = |v: Vec<&str>| -> PyResult<Bound<'py, PyAny>> {
        let kw = PyDict::new(py);
        kw.set_item("dtype", np.getattr("str_")?)?;
        np.call_method("array", (v,), Some(&kw))
    };
    let d = PyDict::new(py);
    let t: Vec<i64> = e
        .iter()
        .map(|x| i64::try_from(x.t_us).unwrap_or(i64::MAX))
        .collect();
    d.set_item("t_us", PyArray1::from_vec(py, t))?;
    let ch: Vec<i64> = e.iter().map(|x| x.channel.map_or(-1, i64::from)).collect();
    d.set_item("channel", PyArray1::from_vec(py, ch))?;
    d.set_item("reason", strs(e.iter().map(|x| x.reason.name()).collect())?)?;
    for (name, f) in [
        ("requested", Event::requested as fn(&Event) -> f64),
        ("applied", Event::applied),
        ("limit", Event::limit),
    ] {
        let v: Vec<f64> = e.iter().map(f).collect();
        d.set_item(name, PyArray1::from_vec(py, v))?;
    }
    d.set_item("unit", strs(e.iter().map(|x| x.reason.unit()).collect())?)?;
    Ok(d)
}

#[pymethods]
impl Device {
    /// Connects to the device on serial port `port` and opens the session.
    #[new]
    #[pyo3(signature = (port, *, auto_heartbeat=true))]
    fn new(port: &str, auto_heartbeat: bool) -> PyResult<Self> {
        open(port, None, auto_heartbeat)
    }

    /// A simulated device (the firmware's link code on a pseudo-terminal, ticking every
    /// 1 ms), connected.
    #[staticmethod]
    #[pyo3(signature = (limits=None, *, auto_heartbeat=true))]
    fn sim(limits: Option<&PyLimits>, auto_heartbeat: bool) -> PyResult<Self> {
        let s = SimDevice::start(or_default(limits)).map_err(|e| {
            to_py(myostim_host::Error::from((
                "simulated device".to_string(),
                e,
            )))
        })?;
        let port = s.port().to_string();
        open(&port, Some(s), auto_heartbeat)
    }

    /// The serial port.
    #[getter]
    fn port(&self) -> String {
        self.shared.port.clone()
    }

    /// Versions and capacities: `protocol`, `firmware` (a "major.minor.patch" string),
    /// `channels`, `max_samples`, `max_chunk`, `max_upload` (bytes), `tick_us`.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let Reply::Info(i) = self.shared.call(Command::Hello {
            protocol: myostim_core::link::PROTOCOL_VERSION,
        })?
        else {
            return Err(DeviceError::new_err("unexpected answer to Hello"));
        };
        let d = PyDict::new(py);
        d.set_item("protocol", i.protocol)?;
        let [a, b, c] = i.firmware;
        d.set_item("firmware", format!("{a}.{b}.{c}"))?;
        d.set_item("channels", i.channels)?;
        d.set_item("max_samples", i.max_samples)?;
        d.set_item("max_chunk", i.max_chunk)?;
        d.set_item("max_upload", i.max_upload)?;
        d.set_item("tick_us", i.tick_us)?;
        Ok(d)
    }

    /// Uploads `pattern` (a `Pattern`, with `limits` embedded if given, or device-form
    /// `bytes`); the device checks it whole and commits it. Returns `channels`,
    /// `samples`, `end_us`.
    #[pyo3(signature = (pattern, limits=None))]
    fn upload<'py>(
        &self,
        py: Python<'py>,
        pattern: &Bound<'py, PyAny>,
        limits: Option<&PyLimits>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let bytes = if let Ok(p) = pattern.cast::<Pattern>() {
            let l = limits.map(|l| l.inner);
            supervise::encode(&p.get().inner, l.as_ref()).map_err(to_py)?
        } else if let Ok(b) = pattern.cast::<PyBytes>() {
            b.as_bytes().to_vec()
        } else {
            return Err(DeviceError::new_err(
                "upload: pattern must be a Pattern or device-form bytes",
            ));
        };
        let shared = self.shared.clone();
        let r = py.detach(move || -> Result<Reply, LinkError> {
            let mut cl = shared
                .client
                .lock()
                .map_err(|_| LinkError::Io("link poisoned".into()))?;
            link::upload(&mut cl, &bytes)
        });
        let r = r.map_err(|e| self.shared.err(e))?;
        let d = PyDict::new(py);
        if let Reply::Committed {
            channels,
            samples,
            end_us,
        } = r
        {
            d.set_item("channels", channels)?;
            d.set_item("samples", samples)?;
            d.set_item("end_us", end_us)?;
        }
        Ok(d)
    }

    /// Plays the committed pattern from its start; the telemetry collected so far is
    /// discarded.
    fn start(&self) -> PyResult<()> {
        // What is left of an earlier run is not this one's.
        if let Ok(mut cl) = self.shared.client.lock() {
            cl.take_reports();
        }
        let n = match self.shared.call(Command::Start)? {
            Reply::Started { n } => n,
            _ => return Err(DeviceError::new_err("unexpected answer to Start")),
        };
        if let Ok(mut t) = self.shared.telemetry.lock() {
            *t = Telemetry::starting_at(n);
        }
        self.shared.running.store(true, Ordering::SeqCst);
        Ok(())
    }

    /// Stops playing (outputs to zero).
    fn stop(&self) -> PyResult<()> {
        self.shared.call(Command::Stop)?;
        self.shared.running.store(false, Ordering::SeqCst);
        Ok(())
    }

    /// The emergency stop: outputs to zero at once, latched until `rearm()`. Returns the
    /// time from sending it to its acknowledgement (s).
    fn estop(&self) -> PyResult<f64> {
        self.shared.running.store(false, Ordering::SeqCst);
        let mut cl = self
            .shared
            .client
            .lock()
            .map_err(|_| DeviceError::new_err("link poisoned"))?;
        let d = cl.emergency_stop().map_err(|e| self.shared.err(e))?;
        Ok(d.as_secs_f64())
    }

    /// Clears a latched emergency stop or a watchdog trip.
    fn rearm(&self) -> PyResult<()> {
        self.shared.call(Command::Rearm).map(|_| ())
    }

    /// Feeds the watchdog (needed only with `auto_heartbeat=False`).
    fn heartbeat(&self) -> PyResult<()> {
        self.shared.call(Command::Heartbeat).map(|_| ())
    }

    /// What the device delivered since `start()`, waiting at most `timeout_s` (s) for the
    /// run's end: `pulses` and `events` as `supervise` returns them, `ended` (`None` or
    /// a tuple of the reason, "Finished", "Stopped", "EmergencyStop" or "Watchdog", and
    /// the time in µs) and `lost` (telemetry records lost).
    #[pyo3(signature = (timeout_s=0.0))]
    fn telemetry<'py>(&self, py: Python<'py>, timeout_s: f64) -> PyResult<Bound<'py, PyDict>> {
        if !(timeout_s.is_finite() && timeout_s >= 0.0) {
            return Err(DeviceError::new_err(format!(
                "telemetry: timeout_s = {timeout_s} must be a finite number of seconds ≥ 0"
            )));
        }
        let shared = self.shared.clone();
        let until = Instant::now() + Duration::from_secs_f64(timeout_s);
        let t = py.detach(move || -> Result<Telemetry, LinkError> {
            loop {
                {
                    let mut cl = shared
                        .client
                        .lock()
                        .map_err(|_| LinkError::Io("link poisoned".into()))?;
                    cl.poll(Duration::from_millis(5))?;
                    let reps = cl.take_reports();
                    drop(cl);
                    let mut t = shared
                        .telemetry
                        .lock()
                        .map_err(|_| LinkError::Io("link poisoned".into()))?;
                    for r in &reps {
                        t.absorb(r);
                    }
                    if t.ended.is_some() || Instant::now() >= until {
                        if t.ended.is_some() {
                            shared.running.store(false, Ordering::SeqCst);
                        }
                        return Ok(t.clone());
                    }
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        });
        let t = t.map_err(|e| self.shared.err(e))?;
        let d = PyDict::new(py);
        d.set_item("pulses", pulses_dict(py, &t.pulses)?)?;
        d.set_item("events", events_dict(py, &t.events)?)?;
        match t.ended {
            Some((why, at)) => d.set_item("ended", (format!("{why:?}"), at))?,
            None => d.set_item("ended", py.None())?,
        }
        d.set_item("lost", t.lost)?;
        Ok(d)
    }

    /// Ends the session: an emergency stop if a pattern plays, then the port is closed.
    fn close(&mut self) -> PyResult<()> {
        let was_running = self.shared.running.swap(false, Ordering::SeqCst);
        self.shared.closed.store(true, Ordering::SeqCst);
        if let Some(b) = self.beat.take() {
            let _ = b.join();
        }
        if was_running {
            self.estop()?;
        }
        Ok(())
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&mut self, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.close()?;
        Ok(false)
    }

    fn __repr__(&self) -> String {
        format!("Device(port={:?})", self.shared.port)
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // Dropped without `close()`: the emergency stop, as the context manager does.
        if self.shared.running.load(Ordering::SeqCst) {
            let _ = self.close();
        }
        self.shared.closed.store(true, Ordering::SeqCst);
    }
}

/// Adds `Device` to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Device>()
}
