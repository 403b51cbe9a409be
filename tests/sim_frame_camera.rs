//! Simulated frame cameras from a rig file (`tests/fixtures/sim-davis-mono-board.toml`): the
//! PNG folder and the MCAP image topic `rigcal simulate` writes, read back through the
//! `sources` readers with their stamps; the truth equals the rig's parameters; the images are
//! rendered with the rig's intrinsics, distortion and extrinsic (the checkerboard's projected
//! grid lines are where the image gradients are); determinism across thread counts; the cache
//! returns the PNG folder and keys on the frame camera's parameters; `check` and `plan` accept
//! the rig.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Point3, Vector2};
use rigcal::config::{self, LoadedRig, SensorPreset, Spanned};
use rigcal::geometry::SE3;
use rigcal::geometry::camera::CameraModel;
use rigcal::sim::cache::{cache_key, simulated_recording_in};
use rigcal::sim::{
    CameraProjection, FromRigError, Recording, RigCamera, SensorKind, Truth, recording_from_rig,
};
use rigcal::sources::bag::{for_each_image, open_bag};
use rigcal::sources::image_file::{GrayImage, read_gray_image};
use rigcal::sources::image_sequence::ImageSequence;

const FIXTURE: &str = "tests/fixtures/sim-davis-mono-board.toml";

fn loaded() -> LoadedRig {
    config::load(FIXTURE).expect("the fixture is a valid rig file")
}

fn recording() -> Recording {
    recording_from_rig(&loaded().rig).expect("the fixture simulates")
}

fn rigcal(args: &[&str], out: Option<&Path>) -> String {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rigcal"));
    cmd.args(args);
    if let Some(o) = out {
        cmd.arg("--out").arg(o);
    }
    let run = cmd.output().expect("rigcal runs");
    let stdout = String::from_utf8_lossy(&run.stdout).to_string();
    assert!(
        run.status.success(),
        "rigcal {args:?} failed:\n{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    stdout
}

/// Every frame the simulator renders: `(stamp ns, 8-bit pixels)`.
fn rendered(rec: &Recording) -> Vec<(i64, Vec<u8>)> {
    let mut out = Vec::new();
    rec.for_each_frame(|_, _, t, img| -> Result<(), ()> {
        out.push((t, img.data.clone()));
        Ok(())
    })
    .expect("rendering cannot fail");
    out
}

/// Central-difference gradient magnitude (grey levels per pixel); 0 on the border.
fn gradient(img: &GrayImage) -> GrayImage {
    let mut g = GrayImage::new(img.width, img.height);
    for y in 1..img.height - 1 {
        for x in 1..img.width - 1 {
            let gx = 0.5 * (img.at(x + 1, y) - img.at(x - 1, y));
            let gy = 0.5 * (img.at(x, y + 1) - img.at(x, y - 1));
            g.data[y * img.width + x] = (gx * gx + gy * gy).sqrt();
        }
    }
    g
}

/// Points on the checkerboard's inner grid lines (target frame), away from the corners: the
/// model edges with dark on one side and light on the other everywhere.
fn board_edge_points(inner: [u32; 2], square_m: f64) -> Vec<Point3<f64>> {
    let (cols, rows) = (inner[0] as usize + 1, inner[1] as usize + 1);
    let (w, h) = (cols as f64 * square_m, rows as f64 * square_m);
    let mut pts = Vec::new();
    for f in [0.3, 0.5, 0.7] {
        for i in 1..cols {
            for j in 0..rows {
                let x = -w / 2.0 + i as f64 * square_m;
                pts.push(Point3::new(x, -h / 2.0 + (j as f64 + f) * square_m, 0.0));
            }
        }
        for j in 1..rows {
            for i in 0..cols {
                let y = -h / 2.0 + j as f64 * square_m;
                pts.push(Point3::new(-w / 2.0 + (i as f64 + f) * square_m, y, 0.0));
            }
        }
    }
    pts
}

/// Mean gradient at the board's grid lines projected with `cam` and `T_ref_cam` at `t_s`,
/// divided by the image's median gradient.
fn edge_contrast(
    img: &GrayImage,
    truth: &Truth,
    cam: &RigCamera,
    t_ref_cam: &nalgebra::Isometry3<f64>,
    t_s: f64,
) -> f64 {
    let g = gradient(img);
    let mut sorted = g.data.clone();
    sorted.sort_by(f32::total_cmp);
    let median = sorted[sorted.len() / 2] as f64;
    let t_cam_target = t_ref_cam.inverse() * truth.t_ref_target(t_s);
    let mut sum = 0.0;
    let mut n = 0;
    for p in board_edge_points([7, 5], 0.06) {
        let px: Vector2<f64> = cam
            .project(&(t_cam_target * p).coords)
            .expect("the board is in front of the camera");
        if let Some((v, _, _)) = g.bilinear(px.x, px.y) {
            sum += v;
            n += 1;
        }
    }
    assert!(n > 150, "only {n} board edge points in the image");
    sum / n as f64 / median.max(1e-3)
}

#[test]
fn simulate_writes_stamped_pngs_and_the_truth_of_the_rig() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let stdout = rigcal(&["simulate", FIXTURE], Some(&out));
    assert!(stdout.contains("mono: 3 images"), "{stdout}");
    assert!(stdout.contains("wrote 3 PNG files"), "{stdout}");

    // The truth is exactly the rig file's numbers (k3 absent = 0).
    let truth = Truth::read(&out.join("truth.toml")).expect("a truth file");
    let mono = truth
        .sensor("mono")
        .expect("the frame camera is in the truth");
    assert_eq!(mono.kind, SensorKind::FrameCamera);
    let cam = mono.camera.as_ref().expect("a camera model");
    assert_eq!(cam.model, "pinhole-radtan");
    assert_eq!(cam.resolution, [180, 135]);
    assert_eq!(
        cam.intrinsics,
        [162.5, 161.8, 91.2, 66.1, -0.18, 0.04, 0.002, -0.001, 0.0]
    );
    let want = SE3::from_xyz_rpy_deg([0.08, 0.005, -0.01], [1.5, -4.0, 2.0]).to_isometry();
    assert_eq!(mono.t_ref_sensor, want);
    assert_eq!(mono.frame_rate_hz, Some(10.0));
    assert_eq!(mono.frame.as_ref().map(|f| f.seed), Some(11 + 200));
    let calib = std::fs::read_to_string(out.join("truth.calib.toml")).expect("calib file");
    assert!(calib.contains("name = \"mono\""), "{calib}");

    // The PNG folder reads back through the `images` reader, stamped from the names.
    let seq = ImageSequence::open(out.join("mono")).expect("the PNG folder");
    let stamps = seq.stamps_ns().expect("stamped names");
    assert_eq!(stamps, [0, 100_000_000, 200_000_000]);

    // The images were rendered with the truth's intrinsics, distortion and extrinsic: the
    // projected grid lines sit on the image's edges, and a 2 px error in the principal point
    // or a 1° error in the extrinsic's rotation (≈ 2.8 px) moves them off.
    let model = RigCamera::from_kalibr(&cam.model, &cam.intrinsics, cam.resolution)
        .expect("valid intrinsics");
    let mut shifted = cam.intrinsics.clone();
    shifted[2] += 2.0;
    shifted[3] -= 2.0;
    let shifted = RigCamera::from_kalibr(&cam.model, &shifted, cam.resolution).expect("valid");
    let mut turned = mono.t_ref_sensor;
    turned.rotation *= nalgebra::UnitQuaternion::from_euler_angles(0.0, 1f64.to_radians(), 0.0);
    for (k, t_ns) in stamps.iter().enumerate() {
        let img = seq.read(k).expect("a PNG");
        assert_eq!((img.width, img.height), (180, 135));
        let t = *t_ns as f64 * 1e-9;
        let right = edge_contrast(&img, &truth, &model, &mono.t_ref_sensor, t);
        let off_pp = edge_contrast(&img, &truth, &shifted, &mono.t_ref_sensor, t);
        let off_rot = edge_contrast(&img, &truth, &model, &turned, t);
        eprintln!("frame {k}: contrast {right:.1}, cx/cy ±2 px {off_pp:.1}, R · 1° {off_rot:.1}");
        assert!(right > 8.0, "frame {k}: edge/median gradient {right}");
        assert!(off_pp < 0.6 * right, "frame {k}: {off_pp} vs {right}");
        assert!(off_rot < 0.6 * right, "frame {k}: {off_rot} vs {right}");
    }
}

/// Mean gradient at the room's edges (walls, floor, ceiling, textures) projected with and
/// without the camera's distortion, over the points where the two differ by more than
/// `min_shift_px`: `(with, without, points)`.
fn room_edge_gradients(
    rec: &Recording,
    img: &GrayImage,
    t_s: f64,
    min_shift_px: f64,
) -> (f64, f64, usize) {
    let c = &rec.frame_cameras[0];
    let p = c.camera.model.params();
    let ideal = RigCamera::from_kalibr("pinhole-none", &p.as_slice()[..4], c.camera.resolution)
        .expect("a pinhole camera");
    let t_cam_world = (rec.rig.pose(t_s) * c.t_ref_cam).inverse();
    let g = gradient(img);
    let [w, h] = c.camera.resolution;
    let inside =
        |q: &Vector2<f64>| q.x > 2.0 && q.y > 2.0 && q.x < w as f64 - 3.0 && q.y < h as f64 - 3.0;
    let (mut with, mut without, mut n) = (0.0, 0.0, 0);
    for e in rec.scene.edges() {
        if e.body != rigcal::sim::Body::World {
            continue;
        }
        for k in 0..400 {
            let s = (k as f64 + 0.5) / 400.0;
            let p_cam = t_cam_world * (e.a + (e.b - e.a) * s);
            let (Some(d), Some(u)) = (
                c.camera.project(&p_cam.coords),
                ideal.project(&p_cam.coords),
            ) else {
                continue;
            };
            if !(inside(&d) && inside(&u)) || (d - u).norm() < min_shift_px {
                continue;
            }
            let (Some((gd, _, _)), Some((gu, _, _))) = (g.bilinear(d.x, d.y), g.bilinear(u.x, u.y))
            else {
                continue;
            };
            with += gd;
            without += gu;
            n += 1;
        }
    }
    (with / n.max(1) as f64, without / n.max(1) as f64, n)
}

#[test]
fn images_carry_the_rigs_lens_distortion() {
    let rec = recording();
    let frames = rendered(&rec);
    let [w, h] = rec.frame_cameras[0].camera.resolution;
    for (t_ns, px) in &frames {
        let img = GrayImage {
            width: w as usize,
            height: h as usize,
            data: px.iter().map(|v| *v as f32 / 255.0).collect(),
        };
        let (with, without, n) = room_edge_gradients(&rec, &img, *t_ns as f64 * 1e-9, 2.0);
        eprintln!(
            "t {t_ns}: room edges {with:.4} with distortion, {without:.4} without ({n} points)"
        );
        assert!(
            n > 50,
            "only {n} room-edge points move by 2 px under the distortion"
        );
        assert!(with > 1.8 * without, "{with} vs {without}");
    }
}

#[test]
fn mcap_images_and_pngs_hold_the_rendered_pixels_and_stamps() {
    let rec = recording();
    let frames = rendered(&rec);
    assert_eq!(frames.len(), 3);
    let dir = tempfile::tempdir().expect("temp dir");
    let (png_dir, mcap_dir) = (dir.path().join("png"), dir.path().join("mcap"));
    rigcal(&["simulate", FIXTURE], Some(&png_dir));
    rigcal(&["simulate", FIXTURE, "--mcap"], Some(&mcap_dir));
    assert!(
        !mcap_dir.join("mono").exists(),
        "with --mcap the images go into the bag only"
    );

    let seq = ImageSequence::open(png_dir.join("mono")).expect("the PNG folder");
    let stamps = seq.stamps_ns().expect("stamped");
    for (k, (t, px)) in frames.iter().enumerate() {
        assert_eq!(stamps[k], *t);
        let png = read_gray_image(&seq.frames[k].path).expect("a PNG");
        let want: Vec<f32> = px.iter().map(|v| *v as f32 / 255.0).collect();
        assert_eq!(png.data, want, "PNG {k}");
    }

    let mut bag = open_bag(mcap_dir.join("recording.mcap")).expect("the bag");
    let topic = bag.topic("/mono/image_raw").expect("the image topic");
    assert_eq!(topic.message_type, "sensor_msgs/msg/Image");
    assert_eq!(topic.message_count, Some(3));
    let mut got = Vec::new();
    for_each_image(bag.as_mut(), "/mono/image_raw", &mut |_, m| {
        assert_eq!(
            (m.width, m.height, m.step, m.encoding),
            (180, 135, 180, "mono8")
        );
        assert_eq!(m.header.frame_id, "mono");
        got.push((m.header.stamp_ns, m.data.to_vec()));
        Ok(ControlFlow::Continue(()))
    })
    .expect("the image topic decodes");
    assert_eq!(got, frames);
    // The event camera is still in the same bag.
    assert!(bag.topic("/davis/events").is_ok());
}

#[test]
fn frames_are_identical_across_thread_counts_and_noise_scale_scales_read_noise() {
    let mut rec = recording();
    rec.event_cameras.clear();
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("a thread pool")
    };
    let one = pool(1).install(|| rendered(&rec));
    let two = pool(2).install(|| rendered(&rec));
    assert_eq!(one, two);

    let mut rig = loaded().rig;
    if let Some(s) = rig.simulation.as_mut() {
        s.noise_scale = Some(Spanned::new(0..0, 0.0));
    }
    let quiet = recording_from_rig(&rig).expect("simulates");
    let (c, q) = (&rec.frame_cameras[0].config, &quiet.frame_cameras[0].config);
    assert!(c.noise_sigma > 0.0);
    assert_eq!(q.noise_sigma, 0.0);
    assert_eq!(q.blur_sigma_px, c.blur_sigma_px, "optics are not noise");
    let mut quiet = quiet;
    quiet.event_cameras.clear();
    assert_ne!(rendered(&quiet), one, "read noise changes the pixels");
}

#[test]
fn from_rig_refuses_frame_cameras_it_cannot_simulate() {
    let rig = loaded().rig;
    let with = |edit: &dyn Fn(&mut rigcal::config::SimulatedSensor)| {
        let mut r = rig.clone();
        let mut src = r.frame_camera[0].source.clone().into_inner();
        let mut sim = src.simulate.take().expect("simulated").into_inner();
        edit(&mut sim);
        src.simulate = Some(Spanned::new(0..0, sim));
        r.frame_camera[0].source = Spanned::new(0..0, src);
        recording_from_rig(&r)
    };
    let e = with(&|s| s.preset = Spanned::new(0..0, SensorPreset::Evk4)).unwrap_err();
    assert!(
        matches!(&e, FromRigError::WrongPreset { sensor, kind: "frame camera", .. } if sensor == "mono"),
        "{e}"
    );
    assert!(
        e.to_string().contains("`bfs-u3-16s2m`, `bfs-u3-04s2m`"),
        "{e}"
    );
    let e = with(&|s| s.rate_hz = Some(Spanned::new(0..0, 600.0))).unwrap_err();
    assert!(
        matches!(e, FromRigError::FrameRate { max_hz: 522.0, .. }),
        "{e}"
    );
    let e = with(&|s| s.preset = Spanned::new(0..0, SensorPreset::BlackflyS16S2M)).unwrap_err();
    assert!(
        matches!(
            &e,
            FromRigError::ResolutionMismatch {
                expected: [1440, 1080],
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("frame camera `mono`: resolution 180x135"),
        "{e}"
    );
    // A frame-camera preset on the event camera.
    let mut r = rig.clone();
    let mut src = r.event_camera[0].source.clone().into_inner();
    let mut sim = src.simulate.take().expect("simulated").into_inner();
    sim.preset = Spanned::new(0..0, SensorPreset::BlackflyS04S2M);
    src.simulate = Some(Spanned::new(0..0, sim));
    r.event_camera[0].source = Spanned::new(0..0, src);
    let e = recording_from_rig(&r).unwrap_err();
    assert!(
        matches!(
            &e,
            FromRigError::WrongPreset {
                kind: "event camera",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn cache_returns_the_png_folder_and_keys_on_the_frame_camera() {
    let root = tempfile::tempdir().expect("temp dir");
    let l = loaded();
    let mut rig = l.rig.clone();
    // The event camera's simulation is not what this test is about: keep it short.
    if let Some(s) = rig.simulation.as_mut() {
        s.duration_s = Spanned::new(0..0, 0.15);
    }
    let files = simulated_recording_in(root.path(), &rig, Path::new(FIXTURE), &|_| {})
        .expect("simulates into the cache");
    let mono: &PathBuf = files.sensors.get("mono").expect("the frame camera's data");
    assert_eq!(*mono, files.dir.join("mono"));
    let seq = ImageSequence::open(mono).expect("the PNG folder");
    assert_eq!(seq.stamps_ns().expect("stamped"), [0, 100_000_000]);
    let key = cache_key(&rig).expect("a key");
    assert_eq!(key, files.key);
    let changed = |edit: &dyn Fn(&mut rigcal::config::SimulatedSensor)| {
        let mut r = rig.clone();
        let mut src = r.frame_camera[0].source.clone().into_inner();
        let mut sim = src.simulate.take().expect("simulated").into_inner();
        edit(&mut sim);
        src.simulate = Some(Spanned::new(0..0, sim));
        r.frame_camera[0].source = Spanned::new(0..0, src);
        cache_key(&r).expect("a key")
    };
    // Writing the default rate out gives the same key; any real change gives another.
    assert_eq!(
        changed(&|s| s.rate_hz = Some(Spanned::new(0..0, 10.0))),
        key
    );
    assert_ne!(
        changed(&|s| s.rate_hz = Some(Spanned::new(0..0, 20.0))),
        key
    );
    assert_ne!(
        changed(&|s| s.xyz_m = Some(Spanned::new(0..0, [0.09, 0.0, 0.0]))),
        key
    );
    assert_ne!(
        changed(&|s| {
            if let Some(i) = s.intrinsics.as_mut() {
                let mut v = i.clone().into_inner();
                v.fx = Spanned::new(0..0, 163.0);
                *i = Spanned::new(0..0, v);
            }
        }),
        key
    );
}

#[test]
fn check_and_plan_accept_a_simulated_frame_camera() {
    let out = rigcal(&["check", FIXTURE], None);
    assert!(out.contains("mono (frame_camera"), "{out}");
    let dir = tempfile::tempdir().expect("temp dir");
    let plan = Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .args(["plan", FIXTURE])
        .env("RIGCAL_CACHE", dir.path())
        .output()
        .expect("rigcal runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&plan.stdout),
        String::from_utf8_lossy(&plan.stderr)
    );
    assert!(plan.status.success(), "{text}");
    assert!(!text.contains("panicked"), "{text}");
    assert!(
        text.contains("mono"),
        "the plan names the frame camera:\n{text}"
    );
}
