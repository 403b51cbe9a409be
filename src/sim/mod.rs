//! The simulator: synthetic rigs with known truth, written through the `sources` writers so that
//! simulated recordings take exactly the path real ones do.
