//! Large-bag check for the MCAP reader: writes a multi-GB ROS 2 MCAP of libcaer EventPackets
//! with rigcal's writer, then (in a separate run, so the peak resident memory is the reader's)
//! opens it from its summary and streams every event.
//!
//! ```text
//! cargo run --release --example bag_large_mcap -- write /tmp/large.mcap 2048
//! cargo run --release --example bag_large_mcap -- read /tmp/large.mcap
//! ```
//!
//! `read` prints the time to open the bag and list topics and counts (summary only), the time
//! to stream and decode every event, the event count, and the peak resident set size
//! (`VmHWM` from /proc/self/status).

use std::ops::ControlFlow;
use std::time::Instant;

use rigcal::sources::bag::{for_each_event_chunk, open_bag};
use rigcal::sources::cdr::RosHeader;
use rigcal::sources::event_packet::EventPacket;
use rigcal::sources::mcap_writer::McapBagWriter;

const EVENTS_PER_PACKET: usize = 125_000; // 1 MB libcaer payload

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("write") => {
            let path = args.get(2).ok_or("write PATH MB")?;
            let mb: usize = args.get(3).map_or(Ok(2048), |s| s.parse())?;
            let t = Instant::now();
            let mut w = McapBagWriter::create(path)?;
            let ch = w.add_event_packet_channel("/davis/events")?;
            let mut payload = vec![0u8; EVENTS_PER_PACKET * 8];
            let mut state = 0x2545_F491_4F6C_DD1Du64;
            let mut ts = 0u32;
            for k in 0..mb {
                for e in payload.chunks_exact_mut(8) {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    let x = (state % 346) as u32;
                    let y = ((state >> 20) % 260) as u32;
                    let p = ((state >> 40) & 1) as u32;
                    ts = ts.wrapping_add((state >> 60) as u32 & 3) & 0x7fff_ffff;
                    e[..4].copy_from_slice(&((x << 17) | (y << 2) | (p << 1) | 1).to_le_bytes());
                    e[4..].copy_from_slice(&ts.to_le_bytes());
                }
                let pkt = EventPacket {
                    header: RosHeader {
                        stamp_ns: 1_000_000_000 + k as i64 * 10_000_000,
                        frame_id: "davis".into(),
                    },
                    height: 260,
                    width: 346,
                    seq: k as u64,
                    time_base: 1_000_000_000,
                    encoding: "libcaer",
                    is_bigendian: false,
                    events: &payload,
                };
                w.write_event_packet(ch, &pkt)?;
            }
            w.finish()?;
            let len = std::fs::metadata(path)?.len();
            println!(
                "wrote {path}: {mb} packets, {:.2} GB in {:.1} s",
                len as f64 / 1e9,
                t.elapsed().as_secs_f64()
            );
        }
        Some("read") => {
            let path = args.get(2).ok_or("read PATH")?;
            let t = Instant::now();
            let mut bag = open_bag(path)?;
            let topics = bag.topics().to_vec();
            let open_s = t.elapsed().as_secs_f64();
            for tp in &topics {
                println!(
                    "{} {} {:?} msgs",
                    tp.name, tp.message_type, tp.message_count
                );
            }
            println!(
                "open + topics + counts from the summary: {:.2} ms",
                open_s * 1e3
            );
            let t = Instant::now();
            let mut bytes = 0u64;
            bag.for_each_message(&topics[0].name, &mut |m| {
                bytes += m.data.len() as u64;
                Ok(ControlFlow::Continue(()))
            })?;
            let s = t.elapsed().as_secs_f64();
            println!(
                "streamed {bytes} message bytes in {s:.2} s ({:.2} GB/s)",
                bytes as f64 / s * 1e-9
            );
            let t = Instant::now();
            let mut n = 0u64;
            for_each_event_chunk(bag.as_mut(), &topics[0].name, None, &mut |_, c| {
                n += c.len() as u64;
                Ok(ControlFlow::Continue(()))
            })?;
            let s = t.elapsed().as_secs_f64();
            println!(
                "streamed {n} events in {s:.2} s ({:.1} Mev/s)",
                n as f64 / s * 1e-6
            );
            let status = std::fs::read_to_string("/proc/self/status")?;
            for l in status
                .lines()
                .filter(|l| l.starts_with("VmHWM") || l.starts_with("VmRSS"))
            {
                println!("{l}");
            }
        }
        _ => return Err("usage: bag_large_mcap write PATH [MB] | read PATH".into()),
    }
    Ok(())
}
