//! Test-only helpers shared by integration tests and examples.

pub mod nist;
