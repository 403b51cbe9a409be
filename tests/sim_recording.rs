//! A simulated recording written through the `sources` writers reads back through the
//! `sources` readers as exactly what was simulated, with a truth file equal to the parameters.

use rigcal::sim::{LidarPreset, Recording, RigCamera, Truth};
use rigcal::sources::EventChunk;
use rigcal::sources::events::EventStream;
use rigcal::sources::pcd::read_pcd;
use rigcal::sources::raw_file::RawFileReader;

fn small_demo() -> Recording {
    let mut r = Recording::demo(0.2, 9);
    for (i, c) in r.event_cameras.iter_mut().enumerate() {
        let params = [
            250.0,
            250.5,
            172.0 + i as f64,
            130.0,
            -0.1,
            0.01,
            0.0,
            0.0,
            0.0,
        ];
        c.camera = RigCamera::from_kalibr("pinhole-radtan", &params, [240, 180]).expect("valid");
        c.config.background_rate_hz = 1.0;
    }
    r.lidars[0].config.preset = LidarPreset::ouster_os1(32, 512);
    r
}

#[test]
fn written_recording_reads_back_and_truth_matches() {
    let rec = small_demo();
    let dir = tempfile::tempdir().expect("a temporary directory");
    let summary = rec.write(dir.path()).expect("the recording is written");
    // Reference: the same simulation into memory.
    let mut direct: Vec<EventChunk> = vec![EventChunk::default(); 2];
    {
        let (a, b) = direct.split_at_mut(1);
        let sinks = std::sync::Mutex::new(vec![Some(&mut a[0]), Some(&mut b[0])]);
        rec.simulate(
            |_, _| Ok::<(), ()>(()),
            |i| {
                let out = sinks.lock().expect("not poisoned")[i]
                    .take()
                    .expect("one sink per camera");
                Box::new(move |c: &EventChunk| {
                    for k in 0..c.len() {
                        out.push(c.x[k], c.y[k], c.t_ns[k], c.polarity[k]);
                    }
                    Ok(())
                })
            },
        )
        .expect("infallible sinks");
    }
    for (ci, cam) in rec.event_cameras.iter().enumerate() {
        let path = dir.path().join(format!("{}.raw", cam.name));
        let mut r = RawFileReader::open(&path).expect("readable raw file");
        let mut got = EventChunk::default();
        let mut chunk = EventChunk::default();
        while r.read_chunk(&mut chunk).expect("valid EVT3") {
            for k in 0..chunk.len() {
                got.push(chunk.x[k], chunk.y[k], chunk.t_ns[k], chunk.polarity[k]);
            }
        }
        let want = &direct[ci];
        assert!(want.len() > 500, "{}: only {} events", cam.name, want.len());
        assert_eq!(got.len(), want.len(), "{}", cam.name);
        assert_eq!(got.x, want.x);
        assert_eq!(got.y, want.y);
        assert_eq!(got.polarity, want.polarity);
        for k in 0..got.len() {
            // EVT3 stores microseconds.
            assert_eq!(got.t_ns[k] / 1000, want.t_ns[k] / 1000, "event {k}");
        }
        assert_eq!(summary.event_cameras[ci].1.emitted, want.len() as u64);
    }
    // Lidar: 0.2 s at 10 Hz = 2 revolutions.
    assert_eq!(
        summary.lidars,
        vec![("os1".to_string(), 2, summary.lidars[0].2)]
    );
    let mut points = 0;
    for s in 0..2 {
        let cloud =
            read_pcd(dir.path().join(format!("os1/sweep_{s:06}.pcd"))).expect("readable PCD");
        let t = cloud.t_ns.as_ref().expect("per-point time");
        assert!(
            t.iter()
                .all(|t| (s * 100_000_000..(s + 1) * 100_000_000).contains(t))
        );
        let ring = cloud.ring.as_ref().expect("rings");
        assert!(ring.iter().all(|r| *r < 32));
        assert!(cloud.intensity.is_some() && cloud.reflectivity.is_some());
        points += cloud.len() as u64;
    }
    assert_eq!(points, summary.lidars[0].2);
    assert!(points > 2 * 512 * 32 * 9 / 10);
    // Truth.
    let truth = Truth::read(&dir.path().join("truth.toml")).expect("readable truth");
    assert_eq!(truth, rec.truth());
    assert_eq!(
        truth.sensor("evk4_right").expect("present").t_ref_sensor,
        rec.event_cameras[1].t_ref_cam
    );
    let cam = truth
        .sensor("evk4_left")
        .and_then(|s| s.camera.clone())
        .expect("camera truth");
    assert_eq!(cam.model, "pinhole-radtan");
    assert_eq!(
        cam.intrinsics,
        vec![250.0, 250.5, 172.0, 130.0, -0.1, 0.01, 0.0, 0.0, 0.0]
    );
}
