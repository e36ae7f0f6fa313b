use super::*;

use std::net::Ipv4Addr;

fn addr(ip: [u8; 4], port: u16) -> SocketAddrV4 {
    SocketAddrV4::new(Ipv4Addr::from(ip), port)
}

/// The Internet checksum (RFC 1071) of `words`, written out independently of etherparse.
fn ones_complement(bytes: &[u8]) -> u16 {
    let mut sum: u32 = 0;
    for pair in bytes.chunks(2) {
        let hi = u32::from(pair[0]) << 8;
        let lo = pair.get(1).copied().map_or(0, u32::from);
        sum += hi | lo;
    }
    while sum > 0xffff {
        sum = (sum & 0xffff) + (sum >> 16);
    }
    !(sum as u16)
}

#[test]
fn a_udp_packet_carries_the_addresses_ports_payload_and_valid_checksums() {
    let from = addr([127, 0, 0, 1], 40_001);
    let to = addr([127, 0, 0, 1], 8082);
    let payload: Vec<u8> = (0..129u8).collect();
    let p = udp_packet(from, to, &payload).unwrap();
    assert_eq!(p.len(), UDP_OVERHEAD + payload.len());
    // Ethernet II: zero MACs, EtherType IPv4.
    assert_eq!(&p[..12], &[0; 12]);
    assert_eq!(&p[12..14], &[0x08, 0x00]);
    let ip = &p[14..34];
    assert_eq!(ip[0], 0x45, "IPv4, 20-byte header");
    assert_eq!(
        u16::from_be_bytes([ip[2], ip[3]]) as usize,
        20 + 8 + payload.len()
    );
    assert_eq!(ip[8], TTL);
    assert_eq!(ip[9], 17, "protocol UDP");
    assert_eq!(&ip[12..16], &[127, 0, 0, 1]);
    assert_eq!(&ip[16..20], &[127, 0, 0, 1]);
    assert_eq!(ones_complement(ip), 0, "the IPv4 header checksum verifies");
    let udp = &p[34..];
    assert_eq!(u16::from_be_bytes([udp[0], udp[1]]), 40_001);
    assert_eq!(u16::from_be_bytes([udp[2], udp[3]]), 8082);
    assert_eq!(
        u16::from_be_bytes([udp[4], udp[5]]) as usize,
        8 + payload.len()
    );
    assert_eq!(&udp[8..], &payload[..]);
    // The UDP checksum over the pseudo-header, the header and the data.
    let mut pseudo = Vec::new();
    pseudo.extend_from_slice(&ip[12..20]);
    pseudo.extend_from_slice(&[0, 17]);
    pseudo.extend_from_slice(&((8 + payload.len()) as u16).to_be_bytes());
    pseudo.extend_from_slice(udp);
    assert_ne!(
        u16::from_be_bytes([udp[6], udp[7]]),
        0,
        "the checksum is set"
    );
    assert_eq!(ones_complement(&pseudo), 0, "the UDP checksum verifies");
}

#[test]
fn an_oversized_datagram_is_refused_naming_the_file_and_packet() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.pcap");
    let mut c = Capture::create(&path).unwrap();
    let a = addr([127, 0, 0, 1], 1);
    c.udp(Duration::ZERO, a, a, b"ok").unwrap();
    let e = c
        .udp(Duration::ZERO, a, a, &vec![0; MAX_UDP_PAYLOAD + 1])
        .unwrap_err()
        .to_string();
    assert!(e.contains("run.pcap") && e.contains("packet 1"), "{e}");
    let e = c
        .ethernet(Duration::ZERO, &[0; 13])
        .unwrap_err()
        .to_string();
    assert!(e.contains("Ethernet II header"), "{e}");
    assert_eq!(c.finish().unwrap().udp_datagrams, 1);
}

#[test]
fn an_unwritable_path_fails_at_create() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no/such/folder/run.pcap");
    let e = Capture::create(&path).err().unwrap().to_string();
    assert!(e.contains("no/such/folder/run.pcap"), "{e}");
}

#[test]
fn the_file_is_the_libpcap_format_with_nanosecond_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.pcap");
    let mut c = Capture::create(&path).unwrap();
    let frame: Vec<u8> = (0..60u8).collect();
    c.ethernet(Duration::new(3, 123_456_789), &frame).unwrap();
    let stats = c.finish().unwrap();
    assert_eq!(stats.ethernet_frames, 1);
    let b = std::fs::read(&path).unwrap();
    assert_eq!(b.len(), 24 + 16 + 60);
    // Little-endian nanosecond magic, version 2.4, snaplen, link type Ethernet.
    assert_eq!(&b[0..4], &0xa1b2_3c4du32.to_le_bytes());
    assert_eq!(&b[4..8], &[2, 0, 4, 0]);
    assert_eq!(&b[16..20], &SNAPLEN.to_le_bytes());
    assert_eq!(&b[20..24], &1u32.to_le_bytes());
    // The record: seconds, nanoseconds, captured and original length, then the bytes.
    assert_eq!(&b[24..28], &3u32.to_le_bytes());
    assert_eq!(&b[28..32], &123_456_789u32.to_le_bytes());
    assert_eq!(&b[32..36], &60u32.to_le_bytes());
    assert_eq!(&b[36..40], &60u32.to_le_bytes());
    assert_eq!(&b[40..], &frame[..]);
}
