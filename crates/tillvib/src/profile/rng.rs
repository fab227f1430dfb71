//! Reproducible white noise for profile synthesis (docs/model.md §3, reproducibility).
//!
//! The noise of run `run` of campaign `seed` is an infinite sequence of independent
//! standard normals, cut into fixed chunks. Chunk `c` comes from its own xoshiro256++
//! generator whose 256-bit state is built from `(seed, run, c)`: three of its four
//! words are bijective SplitMix64 mixes of seed, run and c, so distinct triples always
//! start from distinct states. No generator is ever shared or cloned, and any chunk of
//! any run can be regenerated alone, by any thread, in any order. A chunk draws ~1.01
//! numbers per normal from a period of 2^256 − 1: even 2^50 chunks with random starts
//! overlap with probability ~2^−136. (xoshiro256++ rather than ChaCha8: on the target
//! machine it halves the cost of the noise, which is a third of the synthesis.)
//! Normals are drawn with the ziggurat method of `rand_distr::StandardNormal` (exact up
//! to floating point).

use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::StandardNormal;

/// The random streams of one run of (seed, run): each names the blocks of
/// [`block_rng`] it draws from, and no two streams share a block, so adding or
/// drawing more from one never changes another's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The surface's noise, chunk c of [`NoiseReader`] (blocks 0, 1, 2, …; a run reads
    /// far fewer than 2^64 − 2 chunks).
    Surface(u64),
    /// The soil variability's normals ([`super::soil`]): one generator for the whole
    /// run, block 2^64 − 2.
    Soil,
    /// The importance-sampling draw of each run's mixture component and shift
    /// ([`crate::engine::importance`]), block 2^64 − 1.
    ImportanceDraw,
    /// The noise of a field's surface across the row ([`super::lateral`]): chunk
    /// `chunk` (< 2^40) of its stream `key` (1 ≤ key < 2^21), block 2^63 + key·2^40 +
    /// chunk, apart from every [`Stream::Surface`] chunk a run reads.
    Track { key: u64, chunk: u64 },
    /// The lateral delays of a run's surface across the row ([`super::lateral`]),
    /// block 2^64 − 3.
    TrackDelays,
    /// The normals of the soil variability's stream `key` across the row (1 ≤ key <
    /// 2^21, [`super::soil`]): block 2^63 + 2^62 + key, apart from every
    /// [`Stream::Track`] block (whose bit 62 is clear).
    SoilTrack { key: u64 },
    /// The lateral wavenumbers of a run's soil across the row ([`super::soil`]),
    /// block 2^64 − 4.
    SoilModes,
}

/// Keys of [`Stream::Track`] are below this.
pub const TRACK_KEYS: u64 = 1 << 21;

impl Stream {
    /// The block of [`block_rng`] this stream starts at.
    pub const fn block(self) -> u64 {
        match self {
            Stream::Surface(chunk) => chunk,
            Stream::Soil => u64::MAX - 1,
            Stream::ImportanceDraw => u64::MAX,
            Stream::Track { key, chunk } => (1 << 63) | (key << 40) | chunk,
            Stream::TrackDelays => u64::MAX - 2,
            Stream::SoilTrack { key } => (1 << 63) | (1 << 62) | key,
            Stream::SoilModes => u64::MAX - 3,
        }
    }

    /// This stream's generator for run `run` of seed `seed`.
    pub fn rng(self, seed: u64, run: u64) -> Xoshiro256PlusPlus {
        block_rng(seed, run, self.block())
    }
}

/// SplitMix64's finaliser: a bijection of u64 with good avalanche.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The generator of noise chunk `block` of run `run` of seed `seed`.
pub fn block_rng(seed: u64, run: u64, block: u64) -> Xoshiro256PlusPlus {
    // The first three words alone determine (seed, run, block) (mix is a bijection), so
    // distinct triples never share a state; the fourth only whitens it.
    let words = [
        mix(seed),
        mix(run ^ 0x9e37_79b9_7f4a_7c15),
        mix(block ^ 0x6a09_e667_f3bc_c909),
        mix(seed ^ run.rotate_left(21) ^ block.rotate_left(42) ^ 0xbb67_ae85_84ca_a73b),
    ];
    let mut state = [0u8; 32];
    for (chunk, w) in state.chunks_exact_mut(8).zip(words) {
        chunk.copy_from_slice(&w.to_le_bytes());
    }
    Xoshiro256PlusPlus::from_seed(state)
}

/// Fills `out` with the standard normals of noise block `block` of (seed, run).
pub fn fill_standard_normal(seed: u64, run: u64, block: u64, out: &mut [f64]) {
    let mut rng = block_rng(seed, run, block);
    for v in out.iter_mut() {
        *v = rng.sample(StandardNormal);
    }
}

/// Reads the noise of one (seed, run) by global index, lazily: the current chunk's
/// generator is kept, so consecutive reads draw each normal once, and a read that ends
/// inside a chunk draws only the prefix it needs (a chunk's first m normals are the
/// same however many are drawn).
#[derive(Debug, Clone)]
pub struct NoiseReader {
    chunk_len: usize,
    seed: u64,
    run: u64,
    /// Which of the run's streams: 0 its surface, else a [`Stream::Track`] key.
    key: u64,
    chunk: Option<u64>,
    rng: Xoshiro256PlusPlus,
    buf: Vec<f64>,
    filled: usize,
}

impl NoiseReader {
    /// A reader of chunks of `chunk_len` normals; chunk c holds the noise indices
    /// [(c−1)·chunk_len, c·chunk_len), so chunk 0 is the stretch just before index 0.
    pub fn new(chunk_len: usize) -> NoiseReader {
        NoiseReader {
            chunk_len,
            seed: 0,
            run: 0,
            key: 0,
            chunk: None,
            rng: block_rng(0, 0, 0),
            buf: vec![0.0; chunk_len],
            filled: 0,
        }
    }

    /// Values its chunk buffer holds (the chunk length).
    pub fn buffer_len(&self) -> usize {
        self.buf.len()
    }

    /// Starts reading run `run` of `seed`.
    pub fn start(&mut self, seed: u64, run: u64) {
        self.start_keyed(seed, run, 0);
    }

    /// Starts reading stream `key` of run `run` of `seed`: 0 the run's surface
    /// ([`Stream::Surface`]), else a stream of its surface across the row
    /// ([`Stream::Track`]).
    pub fn start_keyed(&mut self, seed: u64, run: u64, key: u64) {
        debug_assert!(key < TRACK_KEYS);
        self.seed = seed;
        self.run = run;
        self.key = key;
        self.chunk = None;
    }

    /// Fills `out` with the noise at global indices start.., start ≥ −chunk_len.
    pub fn read(&mut self, start: i64, out: &mut [f64]) {
        let k = self.chunk_len;
        let mut pos = (start + k as i64) as usize; // index counted from chunk 0's start
        let mut done = 0;
        while done < out.len() {
            let chunk = (pos / k) as u64;
            let offset = pos % k;
            let take = (k - offset).min(out.len() - done);
            if self.chunk != Some(chunk) {
                self.chunk = Some(chunk);
                let stream = if self.key == 0 {
                    Stream::Surface(chunk)
                } else {
                    Stream::Track { key: self.key, chunk }
                };
                self.rng = stream.rng(self.seed, self.run);
                self.filled = 0;
            }
            let need = offset + take;
            for v in &mut self.buf[self.filled..need.max(self.filled)] {
                *v = self.rng.sample(StandardNormal);
            }
            self.filled = self.filled.max(need);
            out[done..done + take].copy_from_slice(&self.buf[offset..need]);
            done += take;
            pos += take;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_reproducible_and_distinct() {
        let mut a = vec![0.0; 64];
        let mut b = vec![0.0; 64];
        fill_standard_normal(7, 3, 11, &mut a);
        fill_standard_normal(7, 3, 11, &mut b);
        assert_eq!(a, b);
        for (s, r, k) in [(8, 3, 11), (7, 4, 11), (7, 3, 12), (11, 3, 7)] {
            fill_standard_normal(s, r, k, &mut b);
            assert_ne!(a, b, "({s}, {r}, {k})");
        }
        // a shorter request is a prefix of a longer one
        let mut c = vec![0.0; 10];
        fill_standard_normal(7, 3, 11, &mut c);
        assert_eq!(c[..], a[..10]);
    }

    #[test]
    fn no_two_streams_share_a_block() {
        // each kind at its extremes: the surface's chunks far beyond any run's, the
        // track keys and chunks at both ends, the soil's keys at both ends
        let top = TRACK_KEYS - 1;
        let chunk = (1 << 40) - 1;
        let streams = [
            Stream::Surface(0),
            Stream::Surface(1 << 62),
            Stream::Soil,
            Stream::ImportanceDraw,
            Stream::Track { key: 1, chunk: 0 },
            Stream::Track { key: top, chunk },
            Stream::TrackDelays,
            Stream::SoilTrack { key: 1 },
            Stream::SoilTrack { key: top },
            Stream::SoilModes,
        ];
        let blocks: std::collections::BTreeSet<u64> = streams.iter().map(|s| s.block()).collect();
        assert_eq!(blocks.len(), streams.len());
        // the track blocks lie between 2^63 and 2^63 + 2^61, the soil's above 2^63 + 2^62
        let track = |s: Stream| (1 << 63..(1 << 63) + (1 << 61)).contains(&s.block());
        assert!(track(streams[4]) && track(streams[5]));
        assert!(streams[7].block() > streams[5].block() && streams[8].block() < Stream::SoilModes.block());
    }

    #[test]
    fn reader_matches_whole_chunks() {
        let k = 64;
        let mut whole = vec![0.0; 4 * k];
        for c in 0..4 {
            fill_standard_normal(3, 9, c as u64, &mut whole[c * k..(c + 1) * k]);
        }
        let mut r = NoiseReader::new(k);
        r.start(3, 9);
        // uneven, consecutive reads from index -k on, crossing chunk boundaries
        let mut got = vec![0.0; 4 * k];
        let mut at = 0;
        for len in [10, 54, 1, 100, 0, 91] {
            r.read(at as i64 - k as i64, &mut got[at..at + len]);
            at += len;
        }
        assert_eq!(got[..at], whole[..at]);
        // restarting gives the same again; a read starting mid-chunk too
        r.start(3, 9);
        let mut part = vec![0.0; 30];
        r.read(5, &mut part);
        assert_eq!(part[..], whole[k + 5..k + 35]);
    }

    #[test]
    fn normals_have_unit_moments() {
        // 2^16 draws: the standard error of the mean is 1/256 and of the variance
        // sqrt(2)/256; 4 standard errors leave a false-failure chance of ~1e-4.
        let n = 1 << 16;
        let mut v = vec![0.0; n];
        fill_standard_normal(1, 0, 0, &mut v);
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 4.0 / 256.0, "{mean}");
        assert!((var - 1.0).abs() < 4.0 * 2f64.sqrt() / 256.0, "{var}");
    }
}
