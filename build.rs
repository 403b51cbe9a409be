//! Links the system OpenBLAS for clarabel's PSD cone.
//!
//! clarabel's `sdp` feature calls BLAS/LAPACK through the `blas`/`lapack` FFI crates, which need
//! a provider at link time. The `sdp-openblas` feature would build OpenBLAS from a download,
//! which is not possible offline, so we link Debian's `libopenblas-dev` instead and fail early,
//! with the package to install, when it is missing.

use std::path::Path;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=OPENBLAS_LIB_DIR");
    let mut dirs: Vec<String> = Vec::new();
    if let Ok(dir) = std::env::var("OPENBLAS_LIB_DIR") {
        dirs.push(dir);
    }
    dirs.extend(
        [
            "/usr/lib/x86_64-linux-gnu",
            "/usr/lib/aarch64-linux-gnu",
            "/usr/lib64",
            "/usr/lib",
            "/usr/local/lib",
            "/opt/homebrew/opt/openblas/lib",
            "/usr/local/opt/openblas/lib",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    let found = dirs.iter().find(|d| {
        let d = Path::new(d);
        d.join("libopenblas.so").exists()
            || d.join("libopenblas.a").exists()
            || d.join("libopenblas.dylib").exists()
    });
    match found {
        Some(dir) => {
            println!("cargo:rustc-link-search=native={dir}");
            println!("cargo:rustc-link-lib=dylib=openblas");
        }
        None => {
            println!(
                "cargo:warning=OpenBLAS not found (searched {}); install it: \
                 `sudo apt-get install libopenblas-dev` (Debian/Ubuntu), \
                 `brew install openblas` (macOS), or set OPENBLAS_LIB_DIR",
                dirs.join(", ")
            );
            panic!(
                "rigcal needs the system OpenBLAS for clarabel's SDP cone: \
                 install `libopenblas-dev` (Debian/Ubuntu) or set OPENBLAS_LIB_DIR"
            );
        }
    }
}
