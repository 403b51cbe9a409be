//! rosbag2 sqlite3 storage (`.db3`) reader, through rusqlite with its bundled SQLite.
//!
//! The schema rosbag2 writes: `topics(id, name, type, serialization_format, …)` and
//! `messages(id, topic_id, timestamp, data)`. Topics and per-topic counts and time spans come
//! from SQL at open; messages of one topic are streamed ordered by `(timestamp, id)`, each blob
//! borrowed from SQLite's row buffer (no copy, nothing held beyond the current row). The file is
//! opened read-only. `metadata.yaml` is optional: [`super::bag::open_bag`] uses it only to find
//! the storage file.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use rusqlite::{Connection, OpenFlags};

use super::bag::{Bag, BagMessage, MessageVisitor, TopicInfo};
use super::error::SourceError;

/// An open rosbag2 sqlite3 bag.
#[derive(Debug)]
pub struct Db3Bag {
    path: PathBuf,
    conn: Connection,
    topics: Vec<TopicInfo>,
    ids: Vec<i64>,
    span: Option<(i64, i64)>,
}

fn sql_err(path: &Path, e: rusqlite::Error) -> SourceError {
    SourceError::Corrupt {
        path: path.to_path_buf(),
        offset: 0,
        what: format!(
            "not a readable rosbag2 sqlite3 file (expected tables topics and messages): {e}"
        ),
    }
}

impl Db3Bag {
    /// Opens the file read-only and reads the topic table.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, SourceError> {
        let path = path.as_ref().to_path_buf();
        if !path.is_file() {
            return Err(SourceError::io(
                &path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            ));
        }
        let conn = Connection::open_with_flags(
            &path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| sql_err(&path, e))?;
        let mut topics = Vec::new();
        let mut ids = Vec::new();
        {
            let mut st = conn
                .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
                .map_err(|e| sql_err(&path, e))?;
            let rows = st
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, String>(3)?,
                    ))
                })
                .map_err(|e| sql_err(&path, e))?;
            for row in rows {
                let (id, name, ty, ser) = row.map_err(|e| sql_err(&path, e))?;
                ids.push(id);
                topics.push(TopicInfo {
                    name,
                    message_type: ty,
                    serialization: ser,
                    message_count: Some(0),
                });
            }
        }
        let mut span: Option<(i64, i64)> = None;
        {
            let mut st = conn
                .prepare(
                    "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id",
                )
                .map_err(|e| sql_err(&path, e))?;
            let rows = st
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, i64>(1)?,
                        r.get::<_, i64>(2)?,
                        r.get::<_, i64>(3)?,
                    ))
                })
                .map_err(|e| sql_err(&path, e))?;
            for row in rows {
                let (id, n, lo, hi) = row.map_err(|e| sql_err(&path, e))?;
                if let Some(k) = ids.iter().position(|&i| i == id) {
                    topics[k].message_count = Some(n.max(0) as u64);
                }
                span = Some(span.map_or((lo, hi), |(a, b)| (a.min(lo), b.max(hi))));
            }
        }
        Ok(Db3Bag {
            path,
            conn,
            topics,
            ids,
            span,
        })
    }
}

impl Bag for Db3Bag {
    fn path(&self) -> &Path {
        &self.path
    }

    fn format(&self) -> &'static str {
        "rosbag2 sqlite3"
    }

    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    fn time_span_ns(&self) -> Option<(i64, i64)> {
        self.span
    }

    fn for_each_message(
        &mut self,
        topic: &str,
        f: &mut MessageVisitor<'_>,
    ) -> Result<(), SourceError> {
        self.topic(topic)?;
        let k = self
            .topics
            .iter()
            .position(|t| t.name == topic)
            .expect("topic() checked that the topic exists");
        let id = self.ids[k];
        let path = self.path.clone();
        let mut st = self
            .conn
            .prepare(
                "SELECT timestamp, data FROM messages WHERE topic_id = ?1 ORDER BY timestamp, id",
            )
            .map_err(|e| sql_err(&path, e))?;
        let mut rows = st.query([id]).map_err(|e| sql_err(&path, e))?;
        let mut index = 0u64;
        loop {
            let row = rows.next().map_err(|e| SourceError::Message {
                path: path.clone(),
                topic: topic.to_string(),
                index,
                what: format!("sqlite: {e}"),
            })?;
            let Some(row) = row else { break };
            let bad = |what: String| SourceError::Message {
                path: path.clone(),
                topic: topic.to_string(),
                index,
                what,
            };
            let t: i64 = row
                .get(0)
                .map_err(|e| bad(format!("timestamp is not an integer: {e}")))?;
            let data = row
                .get_ref(1)
                .map_err(|e| bad(format!("sqlite: {e}")))?
                .as_blob()
                .map_err(|_| bad("data is not a blob".into()))?;
            let flow = f(BagMessage {
                index,
                log_time_ns: t,
                data,
            })?;
            index += 1;
            if let ControlFlow::Break(()) = flow {
                break;
            }
        }
        Ok(())
    }
}
