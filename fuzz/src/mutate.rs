//! Mutations of an input: byte-level ones (bit flips, interesting integers,
//! inserted, deleted, repeated and spliced ranges) and text-aware ones
//! (numbers replaced by boundary values, lines repeated, dropped or swapped,
//! a target's dictionary words inserted). Several are stacked per input, as
//! AFL's havoc stage does.

use omnislam_core::math::SplitMix64;

/// A small deterministic generator (the core's [`SplitMix64`]); the driver
/// seeds it.
pub struct Rng(SplitMix64);

impl Rng {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// A value in `0..n` (`0` when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }

    /// True with probability `1/n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }
}

/// Numbers as text at the edges of what readers handle.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "3",
    "4",
    "5",
    "7",
    "8",
    "13",
    "255",
    "256",
    "65535",
    "65536",
    "2147483647",
    "2147483648",
    "-2147483649",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999",
    "1e308",
    "1e309",
    "-1e308",
    "1e-320",
    "5e-324",
    "0.5",
    "-0.5",
    "nan",
    "NaN",
    "inf",
    "-inf",
    ".inf",
    ".nan",
    "1e6",
    "1000001",
    "0x10",
    "1.0e3",
    "3.14159",
];

/// Integers at the edges, as little-endian bytes.
const INTEGERS: &[u64] = &[
    0,
    1,
    0x7f,
    0x80,
    0xff,
    0x100,
    0x7fff,
    0x8000,
    0xffff,
    0x1_0000,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x1_0000_0000,
    u64::MAX,
    u64::MAX / 2,
];

/// Mutates `data` in place with 1 to 16 stacked mutations, keeping it at
/// most `max_len` bytes. `dict` holds the target's words; `other` is
/// another corpus entry to splice from.
pub fn mutate(rng: &mut Rng, data: &mut Vec<u8>, max_len: usize, dict: &[&[u8]], other: &[u8]) {
    let rounds = 1 << rng.below(5);
    for _ in 0..rounds {
        mutate_once(rng, data, dict, other);
    }
    data.truncate(max_len);
}

fn mutate_once(rng: &mut Rng, data: &mut Vec<u8>, dict: &[&[u8]], other: &[u8]) {
    let len = data.len();
    match rng.below(16) {
        0 if len > 0 => {
            let i = rng.below(len);
            data[i] ^= 1 << rng.below(8);
        }
        1 if len > 0 => {
            let i = rng.below(len);
            data[i] = rng.next_u64() as u8;
        }
        2 if len > 0 => {
            // An interesting integer of 1, 2, 4 or 8 bytes, either endian.
            let width = 1 << rng.below(4);
            let v = INTEGERS[rng.below(INTEGERS.len())];
            let mut bytes = v.to_le_bytes();
            if rng.one_in(2) {
                bytes[..width].reverse();
            }
            let i = rng.below(len);
            let n = width.min(len - i);
            data[i..i + n].copy_from_slice(&bytes[..n]);
        }
        3 if len > 0 => {
            // Add or subtract a little from a byte.
            let i = rng.below(len);
            let d = rng.below(35) as u8 + 1;
            data[i] = if rng.one_in(2) {
                data[i].wrapping_add(d)
            } else {
                data[i].wrapping_sub(d)
            };
        }
        4 if len > 1 => {
            let a = rng.below(len);
            let n = 1 + rng.below((len - a).min(64));
            data.drain(a..a + n);
        }
        5 => {
            let at = rng.below(len + 1);
            let n = 1 + rng.below(16);
            let fill: Vec<u8> = if rng.one_in(2) {
                (0..n).map(|_| rng.next_u64() as u8).collect()
            } else {
                vec![data.get(at).copied().unwrap_or(0); n]
            };
            data.splice(at..at, fill);
        }
        6 if len > 0 => {
            // Repeat a range (grows lists, counts and lines).
            let a = rng.below(len);
            let n = 1 + rng.below((len - a).min(256));
            let piece = data[a..a + n].to_vec();
            let times = 1 + rng.below(4);
            for _ in 0..times {
                data.splice(a..a, piece.iter().copied());
            }
        }
        7 if len > 1 => {
            // Copy a range over another.
            let a = rng.below(len);
            let b = rng.below(len);
            let n = 1 + rng.below((len - a.max(b)).min(64));
            let piece = data[a..a + n].to_vec();
            data[b..b + n].copy_from_slice(&piece);
        }
        8 if !other.is_empty() => {
            // Splice: our head, the other's tail.
            let cut = rng.below(len + 1);
            let from = rng.below(other.len());
            data.truncate(cut);
            data.extend_from_slice(&other[from..]);
        }
        9 | 10 if !dict.is_empty() => {
            let word = dict[rng.below(dict.len())];
            let at = rng.below(len + 1);
            if rng.one_in(2) || at == len {
                data.splice(at..at, word.iter().copied());
            } else {
                let n = word.len().min(len - at);
                data[at..at + n].copy_from_slice(&word[..n]);
            }
        }
        11 | 12 => replace_number(rng, data),
        13 => {
            // Repeat, drop or swap lines.
            let lines: Vec<(usize, usize)> = line_spans(data);
            if lines.is_empty() {
                return;
            }
            let (a0, a1) = lines[rng.below(lines.len())];
            match rng.below(3) {
                0 => {
                    let piece = data[a0..a1].to_vec();
                    data.splice(a0..a0, piece);
                }
                1 => {
                    data.drain(a0..a1);
                }
                _ => {
                    let (b0, b1) = lines[rng.below(lines.len())];
                    if a1 <= b0 {
                        let (la, lb) = (data[a0..a1].to_vec(), data[b0..b1].to_vec());
                        data.splice(b0..b1, la);
                        data.splice(a0..a1, lb);
                    }
                }
            }
        }
        14 if len > 0 => {
            // Truncate.
            data.truncate(rng.below(len));
        }
        _ => {
            if len > 0 {
                let i = rng.below(len);
                const PUNCTUATION: &[u8] = b" \n\t:-[]{},#.0123456789eE+\"'&*!|>";
                data[i] = PUNCTUATION[rng.below(PUNCTUATION.len())];
            }
        }
    }
}

/// The byte ranges of the lines of `data`, each with its line end.
fn line_spans(data: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &b) in data.iter().enumerate() {
        if b == b'\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < data.len() {
        out.push((start, data.len()));
    }
    out
}

/// Replaces one number written in the text (a run of digits with its sign,
/// point and exponent) by a boundary value.
fn replace_number(rng: &mut Rng, data: &mut Vec<u8>) {
    let is_num = |b: u8| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'e' || b == b'E';
    let starts: Vec<usize> = (0..data.len())
        .filter(|&i| {
            data[i].is_ascii_digit()
                && (i == 0 || !(data[i - 1].is_ascii_digit() || data[i - 1] == b'.'))
                && !(i >= 2
                    && matches!(data[i - 1], b'e' | b'E' | b'+' | b'-')
                    && (data[i - 2].is_ascii_digit() || matches!(data[i - 2], b'e' | b'E')))
        })
        .collect();
    if starts.is_empty() {
        return;
    }
    let mut a = starts[rng.below(starts.len())];
    if a > 0 && data[a - 1] == b'-' {
        a -= 1;
    }
    let mut b = a;
    while b < data.len() && is_num(data[b]) {
        b += 1;
    }
    let new = NUMBERS[rng.below(NUMBERS.len())].as_bytes();
    data.splice(a..b, new.iter().copied());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stream_is_the_one_the_regression_seeds_were_found_with() {
        // The first words for seed 0x5eed of the hand-rolled generator this
        // module had before it used the core's SplitMix64.
        let mut rng = Rng::new(0x5eed);
        let words = [rng.next_u64(), rng.next_u64(), rng.next_u64()];
        assert_eq!(
            words,
            [
                0x09f1_fd9d_03f0_a9b4,
                0x5532_7416_1bbf_8475,
                0x5d5b_ca46_96b3_43b3
            ]
        );
    }

    #[test]
    fn mutations_respect_the_length_cap_and_change_the_input() {
        let mut rng = Rng::new(7);
        let seed = b"poly: [5, -392.2, 0.0]\nimage_size: [1532, 1600]\n".to_vec();
        let mut changed = 0;
        for _ in 0..2000 {
            let mut d = seed.clone();
            mutate(&mut rng, &mut d, 64, &[b"cameras:"], b"other: 1\n");
            assert!(d.len() <= 64);
            changed += usize::from(d != seed);
        }
        assert!(changed > 1900, "only {changed} of 2000 inputs changed");
    }

    #[test]
    fn a_number_is_replaced_whole() {
        let mut rng = Rng::new(1);
        let mut d = b"a: -12.5e3\n".to_vec();
        replace_number(&mut rng, &mut d);
        let s = String::from_utf8(d).unwrap();
        assert!(s.starts_with("a: ") && s.ends_with('\n'), "{s}");
        assert!(!s.contains("12.5"), "{s}");
    }
}
