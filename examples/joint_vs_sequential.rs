//! Joint versus sequential on the demo rig's simulated data (issue 9): is the one joint
//! Levenberg–Marquardt at least as accurate as the pairwise sequence, and where is it better?
//!
//! Both start from the same stages of `rigcal solve` ([`rigcal::pipeline::calibrate_stages`]
//! with [`SolveMode::JointAndSequential`]):
//! - **sequential**: each camera's own bundle adjustment (intrinsics, per-view poses); stereo
//!   from the per-view poses (the camera consensus); the lidar from the certified SDP, then
//!   one lidar–camera LM per camera with that camera held fixed;
//! - **joint**: the full solve (every intrinsic, extrinsic and target pose; with `--with-mi`
//!   also the MI refinement and MI terms, which the rig file's `[solve] mutual_information`
//!   turns on for `rigcal solve`).
//!
//! It prints, per parameter, the absolute error against the simulator's truth for both and
//! which is better (ties within 2 %).
//!
//! With `--seeds 7,8,9` it runs once per seed (the rig's `[simulation] seed` replaced) and
//! ends with the root-mean-square error of every parameter over the seeds: one seed's table
//! compares single draws, and either estimator wins some of them by chance.
//!
//! Run: `RIGCAL_CACHE=/tmp/cache cargo run --release --example joint_vs_sequential -- \
//! [rigs/demo-stereo-evk4-os1.toml] [--with-mi] [--seeds 7,8,9]` (the first run of a seed
//! simulates its recording).

use std::path::PathBuf;
use std::time::Instant;

use rigcal::geometry::SE3;
use rigcal::pipeline::{NoProgress, PipelineOptions, SolveMode, calibrate_stages};

fn rel(a: &SE3, b: &SE3) -> SE3 {
    a.inverse().compose(b)
}

fn pose_err(est: &SE3, truth: &SE3) -> (f64, f64) {
    let d = rel(truth, est);
    (
        d.rotation().angle().to_degrees(),
        d.translation().norm() * 1e3,
    )
}

/// One parameter's errors against the truth: (name, unit, sequential, joint).
type Row = (String, &'static str, f64, f64);

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut rig = PathBuf::from("rigs/demo-stereo-evk4-os1.toml");
    let mut mi = false;
    let mut seeds: Vec<u64> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--with-mi" {
            mi = true;
        } else if a == "--seeds" {
            let list = args
                .next()
                .ok_or("--seeds needs a list, e.g. --seeds 7,8,9")?;
            for s in list.split(',') {
                seeds.push(
                    s.trim()
                        .parse()
                        .map_err(|_| format!("--seeds: `{s}` is not a seed"))?,
                );
            }
        } else {
            rig = PathBuf::from(a);
        }
    }
    let loaded = rigcal::config::load(&rig)?;
    if seeds.is_empty() {
        seeds.push(
            loaded
                .rig
                .simulation
                .as_ref()
                .ok_or("the rig has no [simulation] table: there is no truth to compare with")?
                .seed,
        );
    }
    let mut runs: Vec<Vec<Row>> = Vec::new();
    for &seed in &seeds {
        let mut loaded = loaded.clone();
        if let Some(sim) = loaded.rig.simulation.as_mut() {
            sim.seed = seed;
        }
        let t0 = Instant::now();
        let rows = compare(&loaded, mi)?;
        println!(
            "joint vs sequential on {} ({}; seed {seed}; MI {}), errors vs the simulator's truth, {:.1} s",
            rig.display(),
            loaded.rig.name.as_str(),
            if mi { "on" } else { "off" },
            t0.elapsed().as_secs_f64()
        );
        print_table(&rows);
        runs.push(rows);
    }
    if runs.len() > 1 {
        // Root-mean-square error of each parameter over the seeds: one seed's errors are one
        // draw each, so a single table says little about which estimator is more accurate.
        let mut rms: Vec<Row> = Vec::new();
        let mut partial: Vec<&str> = Vec::new();
        for (name, unit, _, _) in &runs[0] {
            let found: Vec<(f64, f64)> = runs
                .iter()
                .filter_map(|r| {
                    r.iter()
                        .find(|(n, ..)| n == name)
                        .map(|(_, _, s, j)| (*s, *j))
                })
                .collect();
            if found.len() < runs.len() {
                partial.push(name);
                continue;
            }
            let k = found.len() as f64;
            let ms =
                |f: fn(&(f64, f64)) -> f64| found.iter().map(|x| f(x).powi(2)).sum::<f64>() / k;
            rms.push((name.clone(), unit, ms(|x| x.0).sqrt(), ms(|x| x.1).sqrt()));
        }
        for r in &runs[1..] {
            for (name, ..) in r {
                if !runs[0].iter().any(|(n, ..)| n == name) {
                    partial.push(name);
                }
            }
        }
        println!(
            "root-mean-square errors over seeds {}:",
            seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        );
        print_table(&rms);
        if !partial.is_empty() {
            partial.sort_unstable();
            partial.dedup();
            println!("not in every seed, left out: {}", partial.join(", "));
        }
    }
    Ok(())
}

/// Runs both estimators on one rig and returns every compared parameter's errors.
fn compare(
    loaded: &rigcal::config::LoadedRig,
    mi: bool,
) -> Result<Vec<Row>, Box<dyn std::error::Error>> {
    let options = PipelineOptions {
        mode: SolveMode::JointAndSequential,
        mutual_information: mi,
        ..PipelineOptions::default()
    };
    let (calib, stages) = calibrate_stages(loaded, &options, &NoProgress)?;
    let truth = calib
        .truth
        .as_ref()
        .ok_or("the rig is not simulated: there is no truth to compare with")?;
    let seq = stages
        .sequential
        .as_ref()
        .ok_or("the sequence was not run")?;
    let joint = &stages.joint;
    let t_ref_truth = |n: &str| truth.extrinsic(n).and_then(|e| e.pose());
    let t_ref_joint = |n: &str| -> Option<SE3> {
        if let Some(c) = joint.cameras.iter().find(|c| c.name == n) {
            return Some(c.t_rig_cam.unwrap_or(SE3::IDENTITY));
        }
        joint
            .lidars
            .iter()
            .find(|l| l.name == n)
            .map(|l| l.t_rig_lidar.unwrap_or(SE3::IDENTITY))
    };
    let mut rows: Vec<Row> = Vec::new();
    for s in &stages.cameras {
        let (Some(tc), Some(jc)) = (
            truth.camera(&s.name),
            joint.cameras.iter().find(|c| c.name == s.name),
        ) else {
            continue;
        };
        for (i, n) in s.kind.param_names().iter().enumerate() {
            if !["fx", "fy", "cx", "cy", "k1"].contains(n) {
                continue;
            }
            let Some(t) = tc.intrinsics.get(n).or_else(|| tc.distortion.get(n)) else {
                continue;
            };
            let unit = if *n == "k1" { "" } else { "px" };
            rows.push((
                format!("{} {n}", s.name),
                unit,
                (s.params[i] - t).abs(),
                (jc.params[i] - t).abs(),
            ));
        }
    }
    for (a, b) in &loaded_stereo(loaded) {
        let (Some(ta), Some(tb)) = (t_ref_truth(a), t_ref_truth(b)) else {
            continue;
        };
        let (Some(sa), Some(sb)) = (stages.t_ref_init.get(a), stages.t_ref_init.get(b)) else {
            continue;
        };
        let (Some(ja), Some(jb)) = (t_ref_joint(a), t_ref_joint(b)) else {
            continue;
        };
        let t = rel(&ta, &tb);
        let (sr, st) = pose_err(&rel(sa, sb), &t);
        let (jr, jt) = pose_err(&rel(&ja, &jb), &t);
        rows.push((format!("stereo T_{a}_{b} rotation"), "deg", sr, jr));
        rows.push((format!("stereo T_{a}_{b} translation"), "mm", st, jt));
    }
    for ((cam, lidar), s) in &seq.t_cam_lidar {
        let (Some(tc), Some(tl)) = (t_ref_truth(cam), t_ref_truth(lidar)) else {
            continue;
        };
        let (Some(jc), Some(jl)) = (t_ref_joint(cam), t_ref_joint(lidar)) else {
            continue;
        };
        let t = rel(&tc, &tl);
        let (sr, st) = pose_err(s, &t);
        let (jr, jt) = pose_err(&rel(&jc, &jl), &t);
        rows.push((format!("T_{cam}_{lidar} rotation"), "deg", sr, jr));
        rows.push((format!("T_{cam}_{lidar} translation"), "mm", st, jt));
    }
    for s in &stages.mi_steps {
        println!("{}", s.describe());
    }
    Ok(rows)
}

/// Prints one comparison table and its tally (ties: within 2 % of each other).
fn print_table(rows: &[Row]) {
    println!(
        "| parameter | unit | sequential | joint | better |\n| --- | --- | ---: | ---: | --- |"
    );
    let (mut joint_wins, mut seq_wins) = (0, 0);
    for (name, unit, s, j) in rows {
        let better = if (s - j).abs() <= 0.02 * s.max(*j) {
            "tie"
        } else if j < s {
            joint_wins += 1;
            "joint"
        } else {
            seq_wins += 1;
            "sequential"
        };
        println!("| {name} | {unit} | {s:.4} | {j:.4} | {better} |");
    }
    println!(
        "joint better in {joint_wins}, sequential better in {seq_wins}, ties {} of {} parameters",
        rows.len() - joint_wins - seq_wins,
        rows.len()
    );
}

/// The rig's stereo pairs.
fn loaded_stereo(loaded: &rigcal::config::LoadedRig) -> Vec<(String, String)> {
    rigcal::plan::Plan::load(loaded)
        .map(|p| p.stereo)
        .unwrap_or_default()
}
