//! Block-RAM banks (Fast Reactive Grasping section III-C-2, Fig. 4; design.md section 5).
//!
//! Seven banks: five camera banks of 3 planes (R, G, B of one fingertip camera) and two working
//! banks of 12 planes, each plane `H x W` bytes (6,336 B, two RAMB36, at 88x72). A bank has one
//! read bus per convolution lane (12), sharing one address, and one parallel write bus: one
//! byte of one plane per cycle for a convolution, all planes at once for pooling and
//! upsampling. Reads are synchronous: the address presented in a cycle is latched at the clock
//! edge and its data sit on the bank's output register (`dout`) during the next cycle.
//!
//! The simulator stores a bank address-major (the bytes of all planes at one address side by
//! side, [`MAX_PLANES`] apart), so one read of all planes is one 16-byte load; the planes are
//! still separate memories as far as ports and contents go.
//!
//! Requests are plain values with no `Option` around them: a request whose `planes` mask is 0
//! is no request (an idle unit's output).
//!
//! Port limits are checked every cycle. Asking a bank for more read buses than it has, reading
//! one plane twice, a second write in a cycle, an address beyond the plane or a read of the
//! address being written is a simulator bug: [`BramBank::tick`] panics with the cycle, bank
//! and address. What a caller hands the bank outside the timed inference (its size, a frame
//! to load, a read-back) is checked and refused with an error instead.

use crate::config::MAX_PLANES;
use crate::error::{Result, SimError};
use crate::kernel::Kernel;

/// Most bytes of one plane: the largest image the configuration accepts
/// ([`crate::config::limits::MAX_IMAGE_SIDE`] squared).
pub const MAX_PLANE_BYTES: usize =
    crate::config::limits::MAX_IMAGE_SIDE * crate::config::limits::MAX_IMAGE_SIDE;

/// A read on bank `bank`'s read buses: one address, one bus per plane in `planes` (none when
/// `planes` is 0).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadReq {
    pub bank: u8,
    /// Layer the request belongs to (activity statistics are kept per layer).
    pub layer: u8,
    pub planes: u16,
    pub addr: u32,
}

/// A write through bank `bank`'s write bus: byte `p` of `data` (little-endian) into plane `p`
/// for every `p` in `planes` (none when `planes` is 0).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteReq {
    pub bank: u8,
    /// Layer the request belongs to.
    pub layer: u8,
    pub planes: u16,
    pub addr: u32,
    pub data: u128,
}

impl ReadReq {
    /// No read this cycle.
    pub const NONE: Self = Self {
        bank: 0,
        layer: 0,
        planes: 0,
        addr: 0,
    };

    #[inline(always)]
    pub fn is_some(&self) -> bool {
        self.planes != 0
    }
}

impl WriteReq {
    /// No write this cycle.
    pub const NONE: Self = Self {
        bank: 0,
        layer: 0,
        planes: 0,
        addr: 0,
        data: 0,
    };

    #[inline(always)]
    pub fn is_some(&self) -> bool {
        self.planes != 0
    }
}

/// `BYTES[m]`: a mask with byte `p` set for every bit `p` of the 8-bit plane mask `m`.
static BYTES: [u64; 256] = {
    let mut t = [0u64; 256];
    let mut m = 0;
    while m < 256 {
        let mut p = 0;
        while p < 8 {
            if m & (1 << p) != 0 {
                t[m] |= 0xff << (8 * p);
            }
            p += 1;
        }
        m += 1;
    }
    t
};

/// A mask with byte `p` set for every plane `p` in `planes` (two table look-ups).
#[inline(always)]
fn byte_mask(planes: u16) -> u128 {
    BYTES[(planes & 0xff) as usize] as u128 | (BYTES[(planes >> 8) as usize] as u128) << 64
}

/// Bytes of `planes` from `new` into `cell`, the others kept. With a vector kernel on x86-64
/// this is one 16-byte SSE2 operation, so the unit reading `cell` next (a bank's `dout`) loads
/// what one 16-byte store wrote; [`merge_plain`] is the reference.
#[inline(always)]
pub fn merge(kernel: Kernel, cell: &mut [u8; MAX_PLANES], new: &[u8; MAX_PLANES], planes: u16) {
    match kernel {
        #[cfg(target_arch = "x86_64")]
        Kernel::Sse2 | Kernel::Avx2 => merge_sse2(cell, new, planes),
        _ => merge_plain(cell, new, planes),
    }
}

/// [`merge`] in plain Rust.
#[inline(always)]
pub fn merge_plain(cell: &mut [u8; MAX_PLANES], new: &[u8; MAX_PLANES], planes: u16) {
    let m = byte_mask(planes);
    let merged = (u128::from_le_bytes(*new) & m) | (u128::from_le_bytes(*cell) & !m);
    *cell = merged.to_le_bytes();
}

/// [`merge`] with SSE2 (in the x86-64 baseline, so always available there).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn merge_sse2(cell: &mut [u8; MAX_PLANES], new: &[u8; MAX_PLANES], planes: u16) {
    use std::arch::x86_64::{
        __m128i, _mm_and_si128, _mm_andnot_si128, _mm_loadu_si128, _mm_or_si128, _mm_storeu_si128,
    };
    let m = byte_mask(planes);
    // SAFETY: SSE2 is part of the x86-64 baseline; every load and store moves exactly the
    // sixteen bytes of one array (unaligned), and the mask is a value bit-cast of a u128.
    unsafe {
        let m = std::mem::transmute::<u128, __m128i>(m);
        let c = _mm_loadu_si128(cell.as_ptr().cast::<__m128i>());
        let n = _mm_loadu_si128(new.as_ptr().cast::<__m128i>());
        let v = _mm_or_si128(_mm_and_si128(m, n), _mm_andnot_si128(m, c));
        _mm_storeu_si128(cell.as_mut_ptr().cast::<__m128i>(), v);
    }
}

/// One bank of block RAM.
#[derive(Clone, Debug)]
pub struct BramBank {
    id: usize,
    planes: usize,
    /// Mask of the planes the bank has.
    all_planes: u16,
    read_buses: u32,
    /// `mem[addr][plane]`: all planes of one address side by side.
    mem: Vec<[u8; MAX_PLANES]>,
    dout: [u8; MAX_PLANES],
    kernel: Kernel,
}

impl BramBank {
    /// A bank of `planes` planes (at most [`MAX_PLANES`]) of `plane_len` bytes (at most
    /// [`MAX_PLANE_BYTES`]) with `read_buses` read buses, merging with `kernel`.
    pub fn new(
        id: usize,
        planes: usize,
        plane_len: usize,
        read_buses: usize,
        kernel: Kernel,
    ) -> Result<Self> {
        let refuse = |detail: String| SimError::Unit {
            unit: "block-RAM bank",
            detail: format!("bank {id}: {detail}"),
        };
        if planes > MAX_PLANES {
            return Err(refuse(format!("{planes} planes, at most {MAX_PLANES}")));
        }
        if plane_len > MAX_PLANE_BYTES {
            return Err(refuse(format!(
                "planes of {plane_len} B, at most {MAX_PLANE_BYTES}"
            )));
        }
        Ok(Self {
            id,
            planes,
            all_planes: ((1u32 << planes) - 1) as u16,
            read_buses: read_buses.min(MAX_PLANES) as u32,
            mem: vec![[0; MAX_PLANES]; plane_len],
            dout: [0; MAX_PLANES],
            kernel: kernel.check()?,
        })
    }

    /// The read data latched at the last clock edge, one byte per plane.
    #[inline]
    pub fn dout(&self) -> &[u8; MAX_PLANES] {
        &self.dout
    }

    pub fn planes(&self) -> usize {
        self.planes
    }

    fn refuse(&self, detail: String) -> SimError {
        SimError::Unit {
            unit: "block-RAM bank",
            detail: format!(
                "bank {} ({} planes of {} B): {detail}",
                self.id,
                self.planes,
                self.mem.len()
            ),
        }
    }

    /// One plane's contents.
    pub fn plane(&self, p: usize) -> Result<Vec<u8>> {
        if p >= self.planes {
            return Err(self.refuse(format!("no plane {p}")));
        }
        Ok(self.mem.iter().map(|cell| cell[p]).collect())
    }

    /// The first `n` bytes of planes `0..planes`, plane after plane, outside the timed
    /// inference.
    pub fn read_planes(&self, planes: usize, n: usize) -> Result<Vec<u8>> {
        if planes > self.planes || n > self.mem.len() {
            return Err(self.refuse(format!("cannot read {n} B of {planes} planes")));
        }
        let mut out = vec![0; planes * n];
        for (p, plane) in out.chunks_exact_mut(n.max(1)).take(planes).enumerate() {
            for (o, cell) in plane.iter_mut().zip(&self.mem[..n]) {
                *o = cell[p];
            }
        }
        Ok(out)
    }

    /// Fill plane `p` outside the timed inference (the camera interface writes a frame before
    /// the program control starts).
    pub fn load_plane(&mut self, p: usize, data: &[u8]) -> Result<()> {
        if p >= self.planes || data.len() != self.mem.len() {
            return Err(self.refuse(format!("cannot load {} B into plane {p}", data.len())));
        }
        for (cell, &v) in self.mem.iter_mut().zip(data) {
            cell[p] = v;
        }
        Ok(())
    }

    /// Mask of the planes the bank has.
    #[inline]
    pub fn plane_mask(&self) -> u16 {
        self.all_planes
    }

    /// Read buses (planes one cycle may read).
    #[inline]
    pub fn read_buses(&self) -> u32 {
        self.read_buses
    }

    /// Addresses of a plane.
    #[inline]
    pub fn len(&self) -> usize {
        self.mem.len()
    }

    /// Whether the planes have no address (never, for a bank of an accelerator).
    pub fn is_empty(&self) -> bool {
        self.mem.is_empty()
    }

    /// Every address's cells, for a unit's span of cycles ([`crate::conv::ConvUnit::span`])
    /// that reads them directly; the span checks its addresses against [`Self::len`] first.
    #[inline]
    pub(crate) fn cells(&self) -> &[[u8; MAX_PLANES]] {
        &self.mem
    }

    /// The cells to write directly in a span of cycles (see [`Self::cells`]).
    #[inline]
    pub(crate) fn cells_mut(&mut self) -> &mut [[u8; MAX_PLANES]] {
        &mut self.mem
    }

    /// What a read of `planes` at `addr` latches into `dout` (a span's last read).
    #[inline]
    pub(crate) fn latch(&mut self, addr: u32, planes: u16) {
        merge(
            self.kernel,
            &mut self.dout,
            &self.mem[addr as usize],
            planes,
        );
    }

    /// One clock edge: latch the reads into `dout`, perform the write. `reads` and `writes`
    /// are the requests addressed to this bank (none of them empty).
    #[inline(always)]
    pub fn tick(&mut self, cycle: u64, reads: &[ReadReq], writes: &[WriteReq]) {
        let mut used = 0u16;
        for r in reads {
            if r.planes & !self.all_planes != 0 || r.addr as usize >= self.mem.len() {
                self.outside(cycle, "read", r.planes, r.addr);
            }
            if used & r.planes != 0 {
                self.read_twice(cycle, used & r.planes, r.addr);
            }
            used |= r.planes;
        }
        if plane_count(used) > self.read_buses {
            self.too_many_buses(cycle, used, reads);
        }
        if writes.len() > 1 {
            self.two_writes(cycle, writes);
        }
        if let Some(w) = writes.first() {
            if w.planes & !self.all_planes != 0 || w.addr as usize >= self.mem.len() {
                self.outside(cycle, "write", w.planes, w.addr);
            }
            if let Some(r) = reads
                .iter()
                .find(|r| r.addr == w.addr && r.planes & w.planes != 0)
            {
                self.read_during_write(cycle, w.addr, r.planes & w.planes);
            }
        }
        for r in reads {
            merge(
                self.kernel,
                &mut self.dout,
                &self.mem[r.addr as usize],
                r.planes,
            );
        }
        if let Some(w) = writes.first() {
            merge(
                self.kernel,
                &mut self.mem[w.addr as usize],
                &w.data.to_le_bytes(),
                w.planes,
            );
        }
    }

    #[cold]
    #[inline(never)]
    fn outside(&self, cycle: u64, what: &str, planes: u16, addr: u32) -> ! {
        panic!(
            "cycle {cycle}: bank {} {what} of planes {planes:#x} at address {addr} is outside the bank ({} planes of {} B)",
            self.id,
            self.planes,
            self.mem.len()
        )
    }

    #[cold]
    #[inline(never)]
    fn read_twice(&self, cycle: u64, planes: u16, addr: u32) -> ! {
        panic!(
            "cycle {cycle}: bank {} plane read twice in one cycle (planes {planes:#x}, address {addr})",
            self.id
        )
    }

    #[cold]
    #[inline(never)]
    fn too_many_buses(&self, cycle: u64, used: u16, reads: &[ReadReq]) -> ! {
        panic!(
            "cycle {cycle}: bank {} asked for {} read buses at address {}, it has {}",
            self.id,
            used.count_ones(),
            reads.last().map_or(0, |r| r.addr),
            self.read_buses
        )
    }

    #[cold]
    #[inline(never)]
    fn two_writes(&self, cycle: u64, writes: &[WriteReq]) -> ! {
        panic!(
            "cycle {cycle}: bank {} got {} writes (addresses {:?}), it has one write bus",
            self.id,
            writes.len(),
            writes.iter().map(|w| w.addr).collect::<Vec<_>>()
        )
    }

    #[cold]
    #[inline(never)]
    fn read_during_write(&self, cycle: u64, addr: u32, planes: u16) -> ! {
        panic!(
            "cycle {cycle}: bank {} reads and writes address {addr} of planes {planes:#x} in one cycle",
            self.id
        )
    }
}

/// Planes in a mask (a popcount in the AVX2 build of the cycle loop).
#[inline(always)]
pub fn plane_count(planes: u16) -> u32 {
    planes.count_ones()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bank() -> BramBank {
        BramBank::new(5, 12, 16, 12, Kernel::Plain).unwrap()
    }

    #[test]
    fn read_is_synchronous() {
        let mut b = bank();
        b.tick(
            0,
            &[],
            &[WriteReq {
                planes: 1 << 3,
                addr: 7,
                data: 42 << 24,
                ..Default::default()
            }],
        );
        assert_eq!(b.dout()[3], 0);
        b.tick(
            1,
            &[ReadReq {
                planes: 1 << 3,
                addr: 7,
                ..Default::default()
            }],
            &[],
        );
        assert_eq!(b.dout()[3], 42);
    }

    #[test]
    #[should_panic(expected = "cycle 9: bank 5 got 2 writes")]
    fn two_writes_panic() {
        let w = WriteReq {
            planes: 1,
            addr: 0,
            data: 0,
            ..Default::default()
        };
        bank().tick(9, &[], &[w, WriteReq { addr: 1, ..w }]);
    }

    #[test]
    #[should_panic(expected = "cycle 4: bank 5 plane read twice")]
    fn plane_read_twice_panics() {
        let r = ReadReq {
            planes: 0b11,
            addr: 2,
            ..Default::default()
        };
        bank().tick(
            4,
            &[
                r,
                ReadReq {
                    planes: 0b10,
                    addr: 3,
                    ..Default::default()
                },
            ],
            &[],
        );
    }

    #[test]
    #[should_panic(expected = "asked for 7 read buses at address 1, it has 6")]
    fn too_many_buses_panic() {
        let mut b = BramBank::new(0, 12, 16, 6, Kernel::Plain).unwrap();
        b.tick(
            3,
            &[ReadReq {
                planes: 0x7f,
                addr: 1,
                ..Default::default()
            }],
            &[],
        );
    }

    #[test]
    #[should_panic(expected = "address 16 is outside the bank")]
    fn out_of_range_panics() {
        bank().tick(
            0,
            &[ReadReq {
                planes: 1,
                addr: 16,
                ..Default::default()
            }],
            &[],
        );
    }
}
