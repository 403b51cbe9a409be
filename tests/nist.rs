//! NIST StRD regression problems in `cargo test`: a fast subset, both starts, with LRE bounds
//! a little below what the solver reaches (the full run is `cargo run --release --example
//! nist`).

mod nist_common;

use nist_common::nist;

/// (problem, minimum LRE from start 1, minimum LRE from start 2), for both the dense-QR and the
/// normal-equations Cholesky paths: about one digit below the lower of the two measured (see
/// the report of `cargo run --release --example nist [-- cholesky]`), far above NIST's 4.
const SUBSET: &[(&str, f64, f64)] = &[
    ("Misra1a", 10.0, 7.5),
    ("Thurber", 7.5, 6.5),
    ("MGH09", 6.0, 7.0),
    ("Eckerle4", 9.5, 9.5),
    ("Rat43", 7.0, 7.0),
    ("DanWood", 10.0, 9.5),
    // Fails from start 1 unless the Jacobi scaling is kept from the first iteration (Ceres).
    ("MGH10", 9.0, 9.0),
];

fn check_subset(options: &rigcal::solve::SolverOptions) {
    let Some(dir) = rigcal::testing::data_dir() else {
        return;
    };
    for &(name, lre1, lre2) in SUBSET {
        let data = nist::parse(&dir.join("nist").join(format!("{name}.dat"))).unwrap();
        for (start, bound) in [(0, lre1), (1, lre2)] {
            let (lre, b, summary) = nist::solve_dataset(&data, start, options).unwrap();
            assert!(
                summary.termination.is_converged(),
                "{name} start {}: {}",
                start + 1,
                summary.termination
            );
            assert!(
                lre >= bound,
                "{name} start {}: LRE {lre:.2} < {bound} (b = {b:?}, certified {:?})",
                start + 1,
                data.certified
            );
        }
    }
}

#[test]
fn nist_subset_reaches_certified_values_from_both_starts_with_dense_qr() {
    check_subset(&nist::nist_options());
}

#[test]
fn nist_subset_reaches_certified_values_from_both_starts_with_cholesky() {
    check_subset(&nist::nist_options_with(
        rigcal::solve::LinearSolverKind::Dense,
    ));
}

#[test]
fn nist_parser_reads_starts_certified_values_and_data() {
    let Some(dir) = rigcal::testing::data_dir() else {
        return;
    };
    let d = nist::parse(&dir.join("nist/Misra1a.dat")).unwrap();
    assert_eq!(d.starts[0], vec![500.0, 0.0001]);
    assert_eq!(d.starts[1], vec![250.0, 0.0005]);
    assert_eq!(d.certified, vec![2.3894212918E+02, 5.5015643181E-04]);
    assert_eq!(d.rows.len(), 14);
    assert_eq!(d.rows[0], vec![10.07, 77.6]);
    let n = nist::parse(&dir.join("nist/Nelson.dat")).unwrap();
    assert_eq!(n.rows.len(), 128);
    assert_eq!(n.rows[0].len(), 3);
}
