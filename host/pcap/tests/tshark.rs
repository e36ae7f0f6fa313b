//! Wireshark's own dissectors read a capture of EtherCAT cycles and UDP datagrams: `tshark`
//! (Debian's package, installed when missing) finds no malformed packet and no bad checksum,
//! and every EtherCAT datagram's command, length and working counter, and every datagram's
//! ports and length, are what the code sent.

use std::net::{Ipv4Addr, SocketAddrV4};
use std::path::Path;
use std::time::Duration;

use inhand_pcap::Capture;
use inhand_system::ethercat::frame::{self, FCS_BYTES};
use inhand_system::ethercat::pdo::{Inputs, Outputs};
use inhand_system::ethercat::{Master, Slave};
use inhand_tests::tshark::{self, FLAGGED, number};

/// What one packet should decode to.
#[derive(Debug, PartialEq)]
enum Expected {
    /// (command code, data length, working counter) per datagram.
    Ethercat(Vec<(u64, u64, u64)>),
    /// Source port, destination port, payload length.
    Udp(u64, u64, u64),
}

#[test]
fn tshark_decodes_every_frame_and_datagram_as_sent() {
    tshark::ensure(Path::new(env!("CARGO_TARGET_TMPDIR")))
        .unwrap_or_else(|e| panic!("installing tshark: {e}"));
    assert!(
        tshark::installed(),
        "tshark still missing after the install"
    );

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.pcap");
    let mut cap = Capture::create(&path).unwrap();
    let mut expected = Vec::new();
    let record = |expected: &mut Vec<Expected>, cap: &mut Capture, t: Duration, f: &[u8]| {
        let datagrams = frame::decode(f).unwrap();
        expected.push(Expected::Ethercat(
            datagrams
                .iter()
                .map(|d| {
                    (
                        u64::from(d.command.code()),
                        d.data.len() as u64,
                        u64::from(d.wkc),
                    )
                })
                .collect(),
        ));
        cap.ethernet(t, &f[..f.len() - FCS_BYTES]).unwrap();
    };
    let mut master = Master::new();
    let mut slave = Slave::default();
    let pc = SocketAddrV4::new(Ipv4Addr::LOCALHOST, 40_123);
    let robot = SocketAddrV4::new(Ipv4Addr::LOCALHOST, 8082);
    for cycle in 0..25u64 {
        let t = Duration::from_millis(cycle);
        let mut f = master.send(Outputs::default());
        record(&mut expected, &mut cap, t, &f);
        let inputs = Inputs {
            time_us: cycle as u32 * 1000,
            ..Inputs::default()
        };
        slave.process(&mut f, inputs);
        record(&mut expected, &mut cap, t + Duration::from_micros(40), &f);
        // Every third cycle a datagram of a teleoperation link, of varying length.
        if cycle % 3 == 0 {
            let payload: Vec<u8> = (0..(cycle as u8 * 7 + 1)).collect();
            cap.udp(t + Duration::from_micros(500), pc, robot, &payload)
                .unwrap();
            expected.push(Expected::Udp(40_123, 8082, payload.len() as u64));
        }
    }
    let stats = cap.finish().unwrap();
    assert_eq!(stats.ethernet_frames, 50);
    assert_eq!(stats.udp_datagrams, 9);

    // No malformed packet, no expert error (bad checksums included).
    let bad = tshark::run(&path, &["-Y", FLAGGED]);
    assert!(bad.trim().is_empty(), "tshark flags packets:\n{bad}");

    let fields = tshark::run(
        &path,
        &[
            "-T",
            "fields",
            "-E",
            "separator=;",
            "-E",
            "occurrence=a",
            "-E",
            "aggregator=,",
            "-e",
            "ecat.cmd",
            "-e",
            "ecat.subframe.length",
            "-e",
            "ecat.cnt",
            "-e",
            "udp.srcport",
            "-e",
            "udp.dstport",
            "-e",
            "data.len",
        ],
    );
    let decoded: Vec<Expected> = fields
        .lines()
        .map(|line| {
            let col: Vec<&str> = line.split(';').collect();
            let list = |s: &str| -> Vec<u64> {
                s.split(',').filter(|v| !v.is_empty()).map(number).collect()
            };
            if col[0].is_empty() {
                Expected::Udp(number(col[3]), number(col[4]), number(col[5]))
            } else {
                let (cmd, len, cnt) = (list(col[0]), list(col[1]), list(col[2]));
                assert_eq!(cmd.len(), len.len(), "{line}");
                assert_eq!(cmd.len(), cnt.len(), "{line}");
                Expected::Ethercat((0..cmd.len()).map(|i| (cmd[i], len[i], cnt[i])).collect())
            }
        })
        .collect();
    assert_eq!(decoded, expected);
}

/// The check above can fail: the same filter flags a datagram whose UDP checksum was
/// corrupted and an EtherCAT frame whose datagram runs past the frame's end.
#[test]
fn tshark_flags_a_bad_checksum_and_a_truncated_ethercat_datagram() {
    tshark::ensure(Path::new(env!("CARGO_TARGET_TMPDIR")))
        .unwrap_or_else(|e| panic!("installing tshark: {e}"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.pcap");
    let mut cap = Capture::create(&path).unwrap();
    let a = SocketAddrV4::new(Ipv4Addr::LOCALHOST, 5005);
    let mut udp = inhand_pcap::udp_packet(a, a, b"landmarks").unwrap();
    udp[40] ^= 0x5a;
    cap.ethernet(Duration::ZERO, &udp).unwrap();
    let mut f = Master::new().send(Outputs::default());
    // The first datagram claims 2000 bytes of data.
    let len_at = frame::ETH_HEADER + frame::ECAT_HEADER + 6;
    f[len_at..len_at + 2].copy_from_slice(&(2000u16 | 1 << 15).to_le_bytes());
    cap.ethernet(Duration::from_millis(1), &f[..f.len() - FCS_BYTES])
        .unwrap();
    cap.finish().unwrap();
    let bad = tshark::run(
        &path,
        &["-T", "fields", "-e", "frame.number", "-Y", FLAGGED],
    );
    let flagged: Vec<&str> = bad.lines().collect();
    assert_eq!(flagged, ["1", "2"], "{bad}");
}
