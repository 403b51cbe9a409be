//! Test-only helpers shared by the NIST test and example.

pub mod nist;
