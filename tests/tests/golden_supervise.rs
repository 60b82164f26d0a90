//! The golden corpus of supervised patterns (`tests/golden/supervise/`): each pattern
//! `NAME.json` (with `NAME.limits.toml` when it has its own limits) and the pulses and
//! events the core's scheduler and supervisor emit for it, `NAME.pulses.csv` and
//! `NAME.events.csv`. The same files are replayed by pytest and, bit for bit, by the
//! firmware run. `MYOSTIM_BLESS=1 cargo test --test golden_supervise` rewrites them
//! deliberately after an intended change.

use std::path::{Path, PathBuf};

use myostim_host::pattern::StimPattern;
use myostim_host::supervise::{self, DEFAULT_TICK_US};

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/supervise")
}

fn cases() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(golden_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    v.sort();
    v
}

fn outputs(pattern: &Path) -> (String, String) {
    let p = StimPattern::load(pattern).unwrap();
    let limits_path = pattern.with_extension("limits.toml");
    let limits =
        myostim_host::limits::load(limits_path.exists().then_some(limits_path.as_path())).unwrap();
    let r = supervise::supervise(&p, &limits, DEFAULT_TICK_US).unwrap();
    let mut pulses = Vec::new();
    supervise::write_pulses_csv(&r.pulses, &mut pulses).unwrap();
    let mut events = Vec::new();
    supervise::write_events_csv(&r.events, &mut events).unwrap();
    (
        String::from_utf8(pulses).unwrap(),
        String::from_utf8(events).unwrap(),
    )
}

#[test]
fn supervised_pulses_match_the_golden_corpus() {
    let bless = myostim_integration_tests::bless();
    let cases = cases();
    assert!(cases.len() >= 4, "the corpus has {} patterns", cases.len());
    for case in &cases {
        let (pulses, events) = outputs(case);
        let pp = case.with_extension("pulses.csv");
        let ep = case.with_extension("events.csv");
        if bless {
            std::fs::write(&pp, &pulses).unwrap();
            std::fs::write(&ep, &events).unwrap();
            continue;
        }
        let want_p =
            std::fs::read_to_string(&pp).unwrap_or_else(|_| panic!("missing {}", pp.display()));
        let want_e =
            std::fs::read_to_string(&ep).unwrap_or_else(|_| panic!("missing {}", ep.display()));
        assert!(
            pulses == want_p,
            "{}: pulses differ from the golden file",
            case.display()
        );
        assert!(
            events == want_e,
            "{}: events differ from the golden file",
            case.display()
        );
    }
}

#[test]
fn the_device_form_replays_the_corpus_identically() {
    for case in cases() {
        let p = StimPattern::load(&case).unwrap();
        let bytes = supervise::encode(&p, None).unwrap();
        let (q, _) = supervise::decode(&bytes).unwrap();
        let limits_path = case.with_extension("limits.toml");
        let limits =
            myostim_host::limits::load(limits_path.exists().then_some(limits_path.as_path()))
                .unwrap();
        let a = supervise::supervise(&p, &limits, DEFAULT_TICK_US).unwrap();
        let b = supervise::supervise(&q, &limits, DEFAULT_TICK_US).unwrap();
        assert_eq!(a.pulses, b.pulses, "{}", case.display());
        assert_eq!(a.events, b.events, "{}", case.display());
    }
}
