//! A rig file's event source (`raw`, `dat`, `aedat4`, `text`, or an `mcap` / `rosbag2` topic)
//! opened as one [`EventStream`], so that every consumer reads events the same way whatever
//! the recording format. Simulated sources are produced by `sim` first and then read as the
//! `.raw` files it writes.

use std::path::Path;

use crate::config::SourceKindName;
use crate::sources::bag_event_stream::open_bag_event_stream;
use crate::sources::{EventStream, SourceError, open_event_file};

/// Opens the recording `path` (already resolved against the rig file's folder) of a source of
/// kind `kind` as an event stream. `topic` is required for `mcap` and `rosbag2`. Event files
/// are recognised by their first bytes (see [`open_event_file`]), so a `raw` key naming a
/// `.dat` file still reads. Errors for kinds that hold no events (`images`, `pcd_dir`,
/// `kitti_dir`, `simulate`).
pub fn open_event_source(
    kind: SourceKindName,
    path: &Path,
    topic: Option<&str>,
) -> Result<Box<dyn EventStream>, SourceError> {
    match kind {
        SourceKindName::Raw
        | SourceKindName::Dat
        | SourceKindName::Aedat4
        | SourceKindName::Text => open_event_file(path),
        SourceKindName::Mcap | SourceKindName::Rosbag2 => match topic {
            Some(t) => open_bag_event_stream(path, t),
            None => Err(SourceError::Unsupported {
                path: path.to_path_buf(),
                what: format!("`{}` source without a topic: add `topic = …`", kind.key()),
            }),
        },
        SourceKindName::Images
        | SourceKindName::PcdDir
        | SourceKindName::KittiDir
        | SourceKindName::Simulate => Err(SourceError::Unsupported {
            path: path.to_path_buf(),
            what: format!(
                "`{}` source as events: expected raw, dat, aedat4, text, or an mcap/rosbag2 \
                 event topic",
                kind.key()
            ),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sources::{EventChunk, read_all};

    #[test]
    fn a_text_source_opens_and_non_event_kinds_are_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("ev.txt");
        std::fs::write(&p, "0.001 3 4 1\n0.002 5 6 0\n").expect("write");
        let mut s = open_event_source(SourceKindName::Text, &p, None).expect("opens");
        let all: EventChunk = read_all(s.as_mut()).expect("reads");
        assert_eq!(
            (all.x.clone(), all.t_ns.clone()),
            (vec![3, 5], vec![1_000_000, 2_000_000])
        );
        let e = open_event_source(SourceKindName::PcdDir, &p, None)
            .err()
            .expect("pcd_dir is not an event source")
            .to_string();
        assert!(e.contains("pcd_dir") && e.contains("ev.txt"), "{e}");
        let e = open_event_source(SourceKindName::Mcap, &p, None)
            .err()
            .expect("a bag needs a topic")
            .to_string();
        assert!(e.contains("topic"), "{e}");
    }
}
