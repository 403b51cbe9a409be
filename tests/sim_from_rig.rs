//! Rig file → simulated recording: the files `rigcal simulate` and the cache write, read back
//! through the `sources` readers; determinism across runs and thread counts; the cache's hits,
//! misses and key.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;

use rigcal::config::{LoadedRig, Spanned, load_str};
use rigcal::sim::cache::{cache_key, simulated_recording_in};
use rigcal::sim::{Recording, Truth, recording_from_rig};
use rigcal::sources::EventChunk;
use rigcal::sources::bag::{for_each_event_chunk, for_each_pointcloud, open_bag};
use rigcal::sources::events::EventStream;
use rigcal::sources::pcd::read_pcd;
use rigcal::sources::raw_file::RawFileReader;

/// A small simulated rig: a DAVIS346 and a VLP-16 (the reference) sweeping for 0.4 s in front
/// of a box.
const RIG: &str = r#"
version = 1
name = "small-sim"
reference = "vlp"

[[event_camera]]
name = "davis"
resolution = [346, 260]
model = "pinhole-radtan"
guess = { fx = 240, fy = 240 }
source = { simulate = { preset = "davis346", intrinsics = { fx = 250.0, fy = 249.0, cx = 172.0, cy = 130.5, k1 = -0.1 }, xyz_m = [0.05, 0.0, -0.08], rpy_deg = [-90.0, 0.0, -90.0] } }

[[lidar]]
name = "vlp"
source = { simulate = { preset = "vlp-16" } }

[target]
kind = "box"
size_m = [0.6, 0.4, 0.3]

[simulation]
seed = 3
duration_s = 0.4
scene = { room_size_m = [6.0, 5.0, 3.0], target_xyz_m = [2.0, 0.0, -0.3], target_rpy_deg = [0.0, 0.0, 30.0] }

[[simulation.motion]]
span_s = [0.0, 0.4]
kind = "sweep"
period_s = 1.0
"#;

fn load(text: &str) -> LoadedRig {
    load_str(Path::new("small.toml"), text).expect("a valid rig file")
}

fn recording() -> Recording {
    recording_from_rig(&load(RIG).rig).expect("simulatable")
}

fn raw_events(path: &Path) -> EventChunk {
    let mut r = RawFileReader::open(path).expect("readable raw file");
    let mut all = EventChunk::default();
    let mut chunk = EventChunk::default();
    while r.read_chunk(&mut chunk).expect("valid EVT3") {
        for k in 0..chunk.len() {
            all.push(chunk.x[k], chunk.y[k], chunk.t_ns[k], chunk.polarity[k]);
        }
    }
    all
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("readable dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).expect("readable");
                out.push((p.strip_prefix(dir).expect("inside").to_path_buf(), bytes));
            }
        }
    }
    out.sort();
    out
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
}

#[test]
fn raw_and_pcd_files_are_identical_across_runs_and_thread_counts() {
    let rec = recording();
    let a = tempfile::tempdir().expect("temp dir");
    let b = tempfile::tempdir().expect("temp dir");
    let sa = pool(2).install(|| rec.write(a.path())).expect("written");
    pool(1).install(|| rec.write(b.path())).expect("written");
    let (fa, fb) = (files(a.path()), files(b.path()));
    assert_eq!(fa.len(), 1 + 4 + 2, "davis.raw, 4 sweeps, truth files");
    for ((pa, ba), (pb, bb)) in fa.iter().zip(&fb) {
        assert_eq!(pa, pb);
        assert!(ba == bb, "{} differs between 2 and 1 threads", pa.display());
    }
    // What was written is what was simulated: events, points on their rings, the truth.
    let ev = raw_events(&a.path().join("davis.raw"));
    assert_eq!(ev.len() as u64, sa.event_cameras[0].1.emitted);
    assert!(ev.len() > 1000, "only {} events", ev.len());
    assert!(ev.x.iter().all(|x| *x < 346) && ev.y.iter().all(|y| *y < 260));
    let cloud = read_pcd(a.path().join("vlp/sweep_000000.pcd")).expect("a PCD");
    assert!(cloud.ring.as_ref().expect("rings").iter().all(|r| *r < 16));
    assert!(cloud.len() > 10_000, "{} points", cloud.len());
    let truth = Truth::read(&a.path().join("truth.toml")).expect("a truth file");
    assert_eq!(truth, rec.truth());
    let cam = truth.sensor("davis").expect("present");
    assert_eq!(
        cam.camera.as_ref().expect("a camera").intrinsics,
        vec![250.0, 249.0, 172.0, 130.5, -0.1, 0.0, 0.0, 0.0, 0.0]
    );
    assert_eq!(truth.reference, "vlp");
    let calib = std::fs::read_to_string(a.path().join("truth.calib.toml")).expect("readable");
    assert!(calib.contains("rig = \"small-sim\"") && calib.contains("reference = \"vlp\""));
}

#[test]
fn mcap_holds_the_same_events_and_clouds_and_is_deterministic() {
    let rec = recording();
    let raw = tempfile::tempdir().expect("temp dir");
    let a = tempfile::tempdir().expect("temp dir");
    let b = tempfile::tempdir().expect("temp dir");
    rec.write(raw.path()).expect("written");
    let s = pool(2)
        .install(|| rec.write_mcap(a.path()))
        .expect("written");
    pool(1)
        .install(|| rec.write_mcap(b.path()))
        .expect("written");
    let bag_a = a.path().join("recording.mcap");
    assert!(
        std::fs::read(&bag_a).expect("a bag")
            == std::fs::read(b.path().join("recording.mcap")).expect("a bag"),
        "the MCAP differs between 2 and 1 threads"
    );
    assert_eq!(files(a.path()).len(), 3, "no spool left behind");
    let mut bag = open_bag(&bag_a).expect("an MCAP bag");
    let mut got = EventChunk::default();
    for_each_event_chunk(bag.as_mut(), "/davis/events", None, &mut |info, c| {
        assert_eq!(
            (info.width, info.height, info.encoding.as_str()),
            (346, 260, "evt3")
        );
        for k in 0..c.len() {
            got.push(c.x[k], c.y[k], c.t_ns[k], c.polarity[k]);
        }
        Ok(ControlFlow::Continue(()))
    })
    .expect("decodable events");
    let want = raw_events(&raw.path().join("davis.raw"));
    assert_eq!(got.len(), want.len());
    assert!(got.x == want.x && got.y == want.y && got.t_ns == want.t_ns);
    assert!(got.polarity == want.polarity);
    let mut sweeps = Vec::new();
    for_each_pointcloud(bag.as_mut(), "/vlp/points", &mut |i, cloud| {
        let pcd = read_pcd(raw.path().join(format!("vlp/sweep_{i:06}.pcd"))).expect("a PCD");
        assert_eq!(
            (cloud.x.clone(), cloud.z.clone()),
            (pcd.x, pcd.z),
            "sweep {i}"
        );
        sweeps.push(cloud.len());
        Ok(ControlFlow::Continue(()))
    })
    .expect("decodable clouds");
    assert_eq!(sweeps.len(), 4);
    assert_eq!(sweeps.iter().sum::<usize>() as u64, s.lidars[0].2);
}

#[test]
fn cache_misses_then_hits_and_its_key_follows_the_inputs() {
    let root = tempfile::tempdir().expect("temp dir");
    // A killed run's leftover is never read.
    std::fs::create_dir_all(root.path().join(".tmpdead")).expect("mkdir");
    let rig = load(RIG).rig;
    let lines = std::cell::RefCell::new(Vec::new());
    let progress = |m: &str| lines.borrow_mut().push(m.to_string());
    let first = simulated_recording_in(root.path(), &rig, Path::new("small.toml"), &progress)
        .expect("simulated");
    assert!(!first.hit);
    assert_eq!(first.dir, root.path().join(&first.key));
    assert_eq!(first.sensors["davis"], first.dir.join("davis.raw"));
    assert_eq!(first.sensors["vlp"], first.dir.join("vlp"));
    assert!(
        first.sensors["davis"].is_file() && first.sensors["vlp"].join("sweep_000003.pcd").is_file()
    );
    let truth = Truth::read(&first.truth).expect("a truth file");
    assert_eq!(
        truth,
        recording().truth(),
        "the truth is what the rig file says"
    );
    let modified = std::fs::metadata(&first.sensors["davis"])
        .and_then(|m| m.modified())
        .expect("mtime");
    let second =
        simulated_recording_in(root.path(), &rig, Path::new("other/small.toml"), &progress)
            .expect("cached");
    assert!(second.hit);
    assert_eq!(second.dir, first.dir);
    let again = std::fs::metadata(&second.sensors["davis"])
        .and_then(|m| m.modified())
        .expect("mtime");
    assert_eq!(modified, again, "a hit does not simulate again");
    assert!(
        lines.borrow()[0].starts_with("simulating")
            && lines.borrow()[1].starts_with("using the cached")
    );
    let entries = std::fs::read_dir(root.path()).expect("readable").count();
    assert_eq!(entries, 2, "one entry and the dead temp dir");
    // The key: the seed and true parameters change it; defaults written out, guesses and
    // solver options do not.
    let key = cache_key(&rig).expect("a key");
    assert_eq!(key, first.key);
    let changed = |from: &str, to: &str| {
        let text = RIG.replacen(from, to, 1);
        assert_ne!(text, RIG, "`{from}` is in the rig");
        cache_key(&load(&text).rig).expect("a key")
    };
    assert_ne!(changed("seed = 3", "seed = 4"), key);
    assert_ne!(changed("fx = 250.0", "fx = 250.5"), key);
    assert_ne!(
        changed("size_m = [0.6, 0.4, 0.3]", "size_m = [0.6, 0.4, 0.31]"),
        key
    );
    assert_ne!(
        changed(
            "target_rpy_deg = [0.0, 0.0, 30.0]",
            "target_rpy_deg = [0.0, 0.0, 31.0]"
        ),
        key
    );
    assert_eq!(changed("seed = 3", "seed = 3\nnoise_scale = 1.0"), key);
    assert_eq!(
        changed(
            "guess = { fx = 240, fy = 240 }",
            "guess = { fx = 260, fy = 260 }"
        ),
        key
    );
    let mut other = rig.clone();
    if let Some(s) = other.simulation.as_mut() {
        s.duration_s = Spanned::new(0..0, 0.5);
    }
    assert_ne!(cache_key(&other).expect("a key"), key);
}

#[test]
fn cli_simulates_a_rig_file_and_rejects_one_it_cannot() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = dir.path().join("small.toml");
    std::fs::write(&rig, RIG).expect("writable");
    let out = dir.path().join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .args(["simulate"])
        .arg(&rig)
        .arg("--out")
        .arg(&out)
        .args(["--duration-s", "0.2", "--mcap"])
        .output()
        .expect("rigcal runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("vlp: 2 revolutions"), "{stdout}");
    let truth = Truth::read(&out.join("truth.toml")).expect("a truth file");
    assert_eq!(truth.duration_s, 0.2);
    assert!(out.join("recording.mcap").is_file());
    // A recorded sensor in a rig without [simulation]: nothing to simulate.
    let recorded = RIG
        .replace(
            r#"source = { simulate = { preset = "vlp-16" } }"#,
            r#"source = { pcd_dir = "scans" }"#,
        )
        .replace(
            r#"source = { simulate = { preset = "davis346", intrinsics = { fx = 250.0, fy = 249.0, cx = 172.0, cy = 130.5, k1 = -0.1 }, xyz_m = [0.05, 0.0, -0.08], rpy_deg = [-90.0, 0.0, -90.0] } }"#,
            r#"source = { raw = "davis.raw" }"#,
        );
    let recorded = &recorded[..recorded.find("[simulation]").expect("a simulation table")];
    std::fs::write(&rig, recorded).expect("writable");
    let run = Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .args(["simulate"])
        .arg(&rig)
        .arg("--out")
        .arg(dir.path().join("out2"))
        .output()
        .expect("rigcal runs");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("[simulation]"), "{stderr}");
}

#[test]
fn frame_cameras_are_written_as_timestamped_pngs_with_their_truth() {
    use rigcal::sim::{
        FRAME_RATE_HZ, FrameCameraConfig, FrameCameraSim, RigCamera, SimFrameCamera,
    };
    let mut rec = recording();
    let cam = RigCamera::from_kalibr(
        "pinhole-radtan",
        &[120.0, 119.0, 80.0, 60.0, -0.05, 0.0, 0.0, 0.0, 0.0],
        [160, 120],
    )
    .expect("valid intrinsics");
    let t_ref_cam = rec.event_cameras[0].t_ref_cam;
    rec.frame_cameras.push(SimFrameCamera {
        name: "gray".into(),
        camera: cam,
        t_ref_cam,
        config: FrameCameraConfig {
            seed: 11,
            ..FrameCameraConfig::default()
        },
        rate_hz: FRAME_RATE_HZ,
    });
    let dir = tempfile::tempdir().expect("temp dir");
    rec.write(dir.path()).expect("written");
    let mut names: Vec<String> = std::fs::read_dir(dir.path().join("gray"))
        .expect("a PNG folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "0000000000000000000.png",
            "0000000000100000000.png",
            "0000000000200000000.png",
            "0000000000300000000.png"
        ]
    );
    // The file is the image the frame camera renders at that time.
    let sim = FrameCameraSim {
        camera: &rec.frame_cameras[0].camera,
        t_rig_cam: t_ref_cam,
        config: rec.frame_cameras[0].config.clone(),
        index: 0,
    };
    let want = sim.render(&rec.scene, &rec.rig, 0.2, 2);
    let got =
        rigcal::sources::image_file::read_gray_image(&dir.path().join("gray").join(&names[2]))
            .expect("a readable PNG");
    assert_eq!((got.width, got.height), (160, 120));
    for y in 0..120 {
        for x in 0..160 {
            assert_eq!(
                (got.at(x, y) * 255.0).round() as u8,
                want.at(x as u32, y as u32),
                "pixel {x}, {y}"
            );
        }
    }
    assert!(
        want.data.iter().any(|v| *v > 100) && want.data.iter().any(|v| *v < 60),
        "a textured view"
    );
    let truth = Truth::read(&dir.path().join("truth.toml")).expect("a truth file");
    let s = truth.sensor("gray").expect("the frame camera");
    assert_eq!(s.frame.as_ref().map(|f| f.seed), Some(11));
    assert_eq!(s.camera.as_ref().map(|c| c.resolution), Some([160, 120]));
    let calib = std::fs::read_to_string(dir.path().join("truth.calib.toml")).expect("readable");
    assert!(
        calib.contains("name = \"gray\"\nkind = \"frame\""),
        "{calib}"
    );
}
