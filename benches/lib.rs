//! Criterion benchmarks of myostim live in `benches/benches/*.rs`.
#![deny(missing_docs)]
