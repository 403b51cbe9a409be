//! Property tests: arbitrary point clouds survive write → read through PCD binary, PLY,
//! KITTI, PointCloud2 (CDR) and PointCloud2 inside an MCAP bag; arbitrary CDR primitive
//! sequences survive write → read in both byte orders.

use std::ops::ControlFlow;

use proptest::prelude::*;
use rigcal::sources::bag::{for_each_pointcloud, open_bag};
use rigcal::sources::cdr::{CdrReader, CdrWriter, RosHeader};
use rigcal::sources::mcap_writer::McapBagWriter;
use rigcal::sources::pointcloud::PointCloud;
use rigcal::sources::pointcloud2::{decode_pointcloud2, encode_pointcloud2};
use rigcal::sources::{kitti_bin, pcd, pcd_writer, ply};

fn coord(f32_only: bool) -> BoxedStrategy<f64> {
    if f32_only {
        (-1000.0f32..1000.0).prop_map(f64::from).boxed()
    } else {
        prop_oneof![
            (-1000.0f64..1000.0),
            (-1000.0f32..1000.0).prop_map(f64::from)
        ]
        .boxed()
    }
}

prop_compose! {
    fn cloud(max: usize, f32_only: bool)(
        n in 0..max,
        has_i in any::<bool>(),
        has_r in any::<bool>(),
        has_ring in any::<bool>(),
        has_t in any::<bool>(),
    )(
        x in prop::collection::vec(coord(f32_only), n),
        y in prop::collection::vec(coord(f32_only), n),
        z in prop::collection::vec(coord(f32_only), n),
        i in prop::collection::vec(0.0f32..255.0, n),
        r in prop::collection::vec(0.0f32..65535.0, n),
        ring in prop::collection::vec(0u16..128, n),
        t in prop::collection::vec(0i64..=u32::MAX as i64, n),
        flags in Just((has_i, has_r, has_ring, has_t)),
    ) -> PointCloud {
        let (has_i, has_r, has_ring, has_t) = flags;
        let n = x.len() as u32;
        PointCloud {
            x, y, z,
            intensity: has_i.then_some(i),
            reflectivity: has_r.then_some(r),
            ring: has_ring.then_some(ring),
            t_ns: has_t.then_some(t),
            width: n,
            height: 1,
            ..Default::default()
        }
    }
}

fn same_points(a: &PointCloud, b: &PointCloud) {
    assert_eq!(a.x, b.x);
    assert_eq!(a.y, b.y);
    assert_eq!(a.z, b.z);
    assert_eq!(a.intensity, b.intensity);
    assert_eq!(a.reflectivity, b.reflectivity);
    assert_eq!(a.ring, b.ring);
    assert_eq!((a.width, a.height), (b.width, b.height));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn pcd_binary_round_trip(c in cloud(200, false)) {
        let bytes = pcd_writer::encode_pcd(&c).expect("consistent");
        let (_, back) = pcd::parse_pcd(&bytes).expect("own output");
        same_points(&c, &back);
        prop_assert_eq!(&back.t_ns, &c.t_ns);
    }

    #[test]
    fn ply_round_trip(c in cloud(200, false)) {
        let bytes = ply::encode_ply(&c).expect("consistent");
        let back = ply::parse_ply(&bytes).expect("own output");
        same_points(&c, &back);
        // PLY stores time as f64 seconds: exact to well under a nanosecond at these magnitudes.
        if let (Some(a), Some(b)) = (&c.t_ns, &back.t_ns) {
            for (p, q) in a.iter().zip(b) {
                prop_assert!((p - q).abs() <= 1, "{} vs {}", p, q);
            }
        }
    }

    #[test]
    fn kitti_round_trip(mut c in cloud(200, true)) {
        c.reflectivity = None;
        c.ring = None;
        c.t_ns = None;
        let had_i = c.intensity.is_some();
        let back = kitti_bin::parse_kitti_bin(&kitti_bin::encode_kitti_bin(&c).expect("ok")).expect("own");
        prop_assert_eq!(&back.x, &c.x);
        prop_assert_eq!(&back.z, &c.z);
        if had_i { prop_assert_eq!(&back.intensity, &c.intensity); }
    }

    #[test]
    fn pointcloud2_cdr_round_trip(mut c in cloud(200, false), stamp in any::<i32>()) {
        c.stamp_ns = Some(i64::from(stamp) * 1_000_000_000 + 123);
        c.frame_id = "lidar".into();
        let back = decode_pointcloud2(&encode_pointcloud2(&c).expect("ok")).expect("own");
        same_points(&c, &back);
        prop_assert_eq!(&back.t_ns, &c.t_ns);
        prop_assert_eq!(back.stamp_ns, c.stamp_ns);
    }

    #[test]
    fn cdr_primitives_round_trip(
        be in any::<bool>(),
        ops in prop::collection::vec((0u8..6, any::<u64>(), "[a-z/_]{0,12}"), 0..40),
    ) {
        let mut w = CdrWriter::new(be);
        for (k, v, s) in &ops {
            match k {
                0 => w.write_u8(*v as u8),
                1 => w.write_u16(*v as u16),
                2 => w.write_u32(*v as u32),
                3 => w.write_u64(*v),
                4 => w.write_f64(f64::from_bits(*v & 0x7fef_ffff_ffff_ffff)),
                _ => w.write_string(s),
            }
        }
        let b = w.into_bytes();
        let mut r = CdrReader::new(&b).expect("header");
        for (k, v, s) in &ops {
            match k {
                0 => prop_assert_eq!(r.read_u8().expect("u8"), *v as u8),
                1 => prop_assert_eq!(r.read_u16().expect("u16"), *v as u16),
                2 => prop_assert_eq!(r.read_u32().expect("u32"), *v as u32),
                3 => prop_assert_eq!(r.read_u64().expect("u64"), *v),
                4 => prop_assert_eq!(r.read_f64().expect("f64").to_bits(), *v & 0x7fef_ffff_ffff_ffff),
                _ => prop_assert_eq!(r.read_string().expect("string"), s.as_str()),
            }
        }
        prop_assert_eq!(r.remaining(), 0);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// PointCloud2 through a whole MCAP file (writer → summary → streaming reader).
    #[test]
    fn pointcloud2_through_mcap_round_trip(clouds in prop::collection::vec(cloud(100, false), 1..4)) {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("c.mcap");
        let mut w = McapBagWriter::create(&path).expect("create");
        let ch = w.add_pointcloud2_channel("/points").expect("channel");
        for (k, c) in clouds.iter().enumerate() {
            let h = RosHeader { stamp_ns: 1_000 + k as i64, frame_id: "l".into() };
            w.write_pointcloud(ch, &h, c).expect("write");
        }
        w.finish().expect("finish");
        let mut bag = open_bag(&path).expect("open");
        let mut got = Vec::new();
        for_each_pointcloud(bag.as_mut(), "/points", &mut |_, c| {
            got.push(c);
            Ok(ControlFlow::Continue(()))
        })
        .expect("read");
        prop_assert_eq!(got.len(), clouds.len());
        for (a, b) in clouds.iter().zip(&got) {
            same_points(a, b);
            prop_assert_eq!(&a.t_ns, &b.t_ns);
        }
    }
}
