//! Benchmarks for gentrack live in `benches/`; see README.md.
