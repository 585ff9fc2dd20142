//! A small deterministic mutator for the bounded mutation run in the test suite: bit flips,
//! interesting bytes, chunk insertion, deletion and duplication, splicing with another input,
//! and for text, number tokens replaced by interesting ones and lines duplicated or deleted.
//! The same seed gives the same mutations on every machine.

/// Bytes worth trying in place of any byte.
const INTERESTING_BYTES: [u8; 6] = [0x00, 0xff, 0x7f, 0x80, 0x01, 0xfe];

/// Numbers worth trying in place of any number in a text input.
const INTERESTING_NUMBERS: [&str; 12] = [
    "-1",
    "0",
    "1e38",
    "NaN",
    "2147483647",
    "99",
    "-0",
    "1e-45",
    "4294967295",
    "-2147483648",
    "1e39",
    "0.0001",
];

/// A PCG-XSH-RR 32-bit generator (O'Neill 2014), seeded.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    const MUL: u64 = 6_364_136_223_846_793_005;
    const INC: u64 = 1_442_695_040_888_963_407;

    /// A generator for `seed`.
    pub fn new(seed: u64) -> Rng {
        let mut rng = Rng { state: 0 };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        rng.next_u32();
        rng
    }

    /// The next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MUL).wrapping_add(Self::INC);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }

    /// A number in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        debug_assert!(n > 0);
        let wide = (u64::from(self.next_u32()) << 32) | u64::from(self.next_u32());
        (wide % n as u64) as usize
    }

    /// True with probability `1 / n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }
}

/// Applies one to four random mutations to `input`; `other` is a second input to splice
/// from. The result is at most `max_len` bytes. Valid UTF-8 inputs also get text mutations.
pub fn mutate(rng: &mut Rng, input: &[u8], other: &[u8], max_len: usize) -> Vec<u8> {
    let mut data = input.to_vec();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        let text = std::str::from_utf8(&data).is_ok();
        let choice = rng.below(if text { 11 } else { 8 });
        match choice {
            0 => flip_bit(rng, &mut data),
            1 => interesting_byte(rng, &mut data),
            2 => random_byte(rng, &mut data),
            3 => insert_chunk(rng, &mut data),
            4 => delete_chunk(rng, &mut data),
            5 => duplicate_chunk(rng, &mut data),
            6 => splice(rng, &mut data, other),
            7 => overwrite_int(rng, &mut data),
            8 | 9 => replace_number(rng, &mut data),
            _ => edit_lines(rng, &mut data),
        }
    }
    data.truncate(max_len);
    data
}

fn flip_bit(rng: &mut Rng, data: &mut [u8]) {
    if !data.is_empty() {
        let i = rng.below(data.len());
        data[i] ^= 1 << rng.below(8);
    }
}

fn interesting_byte(rng: &mut Rng, data: &mut [u8]) {
    if !data.is_empty() {
        let i = rng.below(data.len());
        data[i] = INTERESTING_BYTES[rng.below(INTERESTING_BYTES.len())];
    }
}

fn random_byte(rng: &mut Rng, data: &mut [u8]) {
    if !data.is_empty() {
        let i = rng.below(data.len());
        data[i] = rng.next_u32() as u8;
    }
}

/// A chunk of `1..=max` bytes starting at a random offset: `(start, len)`.
fn chunk(rng: &mut Rng, len: usize, max: usize) -> (usize, usize) {
    let start = rng.below(len);
    let n = 1 + rng.below(max.min(len - start));
    (start, n)
}

fn insert_chunk(rng: &mut Rng, data: &mut Vec<u8>) {
    let at = rng.below(data.len() + 1);
    let n = 1 + rng.below(16);
    let fill: Vec<u8> = if rng.one_in(2) {
        let b = INTERESTING_BYTES[rng.below(INTERESTING_BYTES.len())];
        vec![b; n]
    } else {
        (0..n).map(|_| rng.next_u32() as u8).collect()
    };
    data.splice(at..at, fill);
}

fn delete_chunk(rng: &mut Rng, data: &mut Vec<u8>) {
    if !data.is_empty() {
        let (start, n) = chunk(rng, data.len(), 64);
        data.drain(start..start + n);
    }
}

fn duplicate_chunk(rng: &mut Rng, data: &mut Vec<u8>) {
    if !data.is_empty() {
        let (start, n) = chunk(rng, data.len(), 256);
        let copy = data[start..start + n].to_vec();
        let at = rng.below(data.len() + 1);
        data.splice(at..at, copy);
    }
}

/// Replaces the tail of `data` from a random offset with the tail of `other` from another.
fn splice(rng: &mut Rng, data: &mut Vec<u8>, other: &[u8]) {
    if data.is_empty() || other.is_empty() {
        return;
    }
    let at = rng.below(data.len());
    let from = rng.below(other.len());
    data.truncate(at);
    data.extend_from_slice(&other[from..]);
}

/// Overwrites 4 bytes with a boundary integer, little-endian (lengths and counts in binary
/// formats).
fn overwrite_int(rng: &mut Rng, data: &mut [u8]) {
    if data.len() < 4 {
        return;
    }
    let values = [
        0u32,
        1,
        0x7f,
        0x80,
        0xff,
        0xffff,
        0x7fff_ffff,
        0x8000_0000,
        u32::MAX,
    ];
    let v = values[rng.below(values.len())];
    let at = rng.below(data.len() - 3);
    data[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

/// The byte ranges of the number tokens in `text`: runs of digits, with a sign, a point and
/// an exponent around them.
fn number_tokens(text: &[u8]) -> Vec<(usize, usize)> {
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if text[i].is_ascii_digit() {
            let mut start = i;
            if start > 0 && matches!(text[start - 1], b'-' | b'+') {
                start -= 1;
            }
            while i < text.len()
                && (text[i].is_ascii_digit()
                    || text[i] == b'.'
                    || ((text[i] == b'e' || text[i] == b'E')
                        && i + 1 < text.len()
                        && (text[i + 1].is_ascii_digit() || text[i + 1] == b'-')))
            {
                if text[i] == b'e' || text[i] == b'E' {
                    i += 1;
                }
                i += 1;
            }
            tokens.push((start, i));
        } else {
            i += 1;
        }
    }
    tokens
}

fn replace_number(rng: &mut Rng, data: &mut Vec<u8>) {
    let tokens = number_tokens(data);
    if tokens.is_empty() {
        return insert_chunk(rng, data);
    }
    let (start, end) = tokens[rng.below(tokens.len())];
    let with = INTERESTING_NUMBERS[rng.below(INTERESTING_NUMBERS.len())];
    data.splice(start..end, with.bytes());
}

/// Duplicates, deletes or swaps whole lines.
fn edit_lines(rng: &mut Rng, data: &mut Vec<u8>) {
    let mut lines: Vec<Vec<u8>> = data.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
    let n = lines.len();
    match rng.below(3) {
        0 => {
            let line = lines[rng.below(n)].clone();
            let copies = if rng.one_in(4) { 1 + rng.below(8) } else { 1 };
            let at = rng.below(n + 1);
            for _ in 0..copies {
                lines.insert(at, line.clone());
            }
        }
        1 if n > 1 => {
            lines.remove(rng.below(n));
        }
        _ => {
            let (a, b) = (rng.below(n), rng.below(n));
            lines.swap(a, b);
        }
    }
    *data = lines.join(&b'\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_bounded() {
        let input = b"[points]\nspacing = 0.025\n[labels]\nsize = 35\n";
        let run = |seed| {
            let mut rng = Rng::new(seed);
            (0..200)
                .map(|_| mutate(&mut rng, input, b"other bytes", 64))
                .collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        assert!(a.iter().all(|m| m.len() <= 64));
        assert!(a.iter().any(|m| m.as_slice() != input));
    }

    #[test]
    fn finds_numbers() {
        let t = b"a = -1.5e-3, b = 42\nv 1 2.0";
        let toks: Vec<&[u8]> = number_tokens(t).iter().map(|&(s, e)| &t[s..e]).collect();
        assert_eq!(toks, [&b"-1.5e-3"[..], b"42", b"1", b"2.0"]);
    }

    #[test]
    fn empty_input() {
        let mut rng = Rng::new(1);
        for _ in 0..100 {
            let _ = mutate(&mut rng, b"", b"", 16);
        }
    }
}
