//! A number as `results.csv` writes it: the shortest text that reads back to
//! the same f64, in positional (`0.25`, `120`) or exponent (`1.5e-7`)
//! notation, whichever is shorter. The text is the one Rust's `{}` (or,
//! when shorter, `{:e}`) gives; the shortest digits come from `ryu`, which
//! finds the same digits as std's formatter at a fraction of its cost, but
//! for one case: a double exactly halfway between the two nearest shortest
//! decimals (1059037869298898.25, ulp 0.125: "…898.2" or "…898.3"), where
//! ryu takes the even digit and std the upper; here std's
//! (`same_text_as_std_on_random_doubles`, `same_text_as_std_on_ties`).

/// The longest text: the positional form of the smallest subnormal, "0." and
/// 323 zeros before its digit, with a sign. Exponent forms are at most 24.
pub const MAX_LEN: usize = 330;

/// Writes `v` into `out` and returns its length.
pub fn format(v: f64, out: &mut [u8; MAX_LEN]) -> usize {
    if !v.is_finite() {
        let s: &[u8] = if v.is_nan() {
            b"NaN"
        } else if v > 0.0 {
            b"inf"
        } else {
            b"-inf"
        };
        out[..s.len()].copy_from_slice(s);
        return s.len();
    }
    let mut n = 0;
    if v.is_sign_negative() {
        out[0] = b'-';
        n = 1;
    }
    if v == 0.0 {
        out[n] = b'0';
        return n + 1;
    }
    let mut ryu_buf = ryu::Buffer::new();
    let (mut digits, point) = shortest_digits(ryu_buf.format_finite(v.abs()).as_bytes());
    if halfway_below(v, &digits, point) {
        // Ends in an even digit: adding one carries nowhere.
        digits.d[digits.n - 1] += 1;
    }
    let d = &digits.d[..digits.n];
    // The exponent form where it is shorter and the positional one has a
    // run of zeros ("0.00012", "1200000"), as the text was chosen before.
    if exponent_len(d, point) < positional_len(d, point) && positional_has_00(d, point) {
        n + exponent(d, point, &mut out[n..])
    } else {
        n + positional(d, point, &mut out[n..])
    }
}

/// The length of [`positional`]'s text.
fn positional_len(digits: &[u8], point: i32) -> usize {
    let n = digits.len();
    if point <= 0 {
        2 + (-point) as usize + n
    } else if (point as usize) < n {
        n + 1
    } else {
        point as usize
    }
}

/// The length of [`exponent`]'s text.
fn exponent_len(digits: &[u8], point: i32) -> usize {
    let e = point - 1;
    let e_digits = match e.abs() {
        0..=9 => 1,
        10..=99 => 2,
        _ => 3,
    };
    let e_len = usize::from(e < 0) + e_digits;
    digits.len() + usize::from(digits.len() > 1) + 1 + e_len
}

/// Whether [`positional`]'s text has "00": among the zeros before the digits
/// ("0.00…"), among those after them ("…00"; the last digit is not 0), or
/// two zero digits not parted by the point.
fn positional_has_00(digits: &[u8], point: i32) -> bool {
    point <= -2
        || point - digits.len() as i32 >= 2
        || digits.windows(2).enumerate().any(|(i, w)| w == b"00" && i as i32 + 1 != point)
}

/// Significant decimal digits, without leading or trailing zeros (at most 17).
struct Digits {
    d: [u8; 24],
    n: usize,
}

/// The digits of ryu's text of a positive finite nonzero number ("123.45",
/// "0.001", "1.0", "1e-7", "1.5e16") and the position of the decimal point:
/// the value is 0.DIGITS times ten to the power returned.
fn shortest_digits(text: &[u8]) -> (Digits, i32) {
    // ryu writes "I.F" (I without leading zeros, "0" below 1; F "0" for an
    // integer) or "M[.F]eX": split at the marks instead of reading every
    // character (the writer thread runs this for each value of each row).
    let (mantissa, exp) = match text.iter().position(|&c| c == b'e') {
        Some(k) => (&text[..k], parse_exponent(&text[k + 1..])),
        None => (text, 0),
    };
    let (int, frac) = match mantissa.iter().position(|&c| c == b'.') {
        Some(p) => (&mantissa[..p], &mantissa[p + 1..]),
        None => (mantissa, &[][..]),
    };
    let frac = if frac == b"0" { &[][..] } else { frac };
    let mut d = [0u8; 24];
    let (mut n, point) = if int == b"0" {
        let zeros = frac.iter().take_while(|&&c| c == b'0').count();
        let digits = &frac[zeros..];
        d[..digits.len()].copy_from_slice(digits);
        (digits.len(), exp - zeros as i32)
    } else {
        d[..int.len()].copy_from_slice(int);
        d[int.len()..int.len() + frac.len()].copy_from_slice(frac);
        (int.len() + frac.len(), exp + int.len() as i32)
    };
    while n > 1 && d[n - 1] == b'0' {
        n -= 1;
    }
    (Digits { d, n }, point)
}

/// Whether |v| is exactly 0.DIGITS5 x 10^point, halfway between the digits
/// and the digits plus one in the last place (ryu's choice if that digit is
/// even; std rounds up). v = m 2^e with m odd is then (10 DIGITS + 5)
/// 10^q, q = point - n - 1 < 0: as 10 DIGITS + 5 is odd, e = q and
/// m 5^-q = 10 DIGITS + 5. Such ties need 16 or 17 digits and few
/// fraction bits (|v| above 1e11 or so); the test on e settles nearly every
/// number at once.
fn halfway_below(v: f64, digits: &Digits, point: i32) -> bool {
    let n = digits.n;
    if (digits.d[n - 1] - b'0') & 1 == 1 {
        return false;
    }
    let bits = v.to_bits();
    let (mantissa, exp) = match ((bits >> 52) & 0x7ff) as i32 {
        0 => (bits & ((1 << 52) - 1), -1074),
        b => ((bits & ((1 << 52) - 1)) | (1 << 52), b - 1075),
    };
    let zeros = mantissa.trailing_zeros();
    let (m, e) = (mantissa >> zeros, exp + zeros as i32);
    let q = point - n as i32 - 1;
    // 5^27 > 10^18 > 10 DIGITS + 5.
    if e != q || !(-27..0).contains(&q) {
        return false;
    }
    let tie = digits.d[..n].iter().fold(0u128, |a, &c| 10 * a + u128::from(c - b'0')) * 10 + 5;
    u128::from(m) * 5u128.pow((-q) as u32) == tie
}

fn parse_exponent(text: &[u8]) -> i32 {
    let (negative, digits) = match text.first() {
        Some(b'-') => (true, &text[1..]),
        _ => (false, text),
    };
    let e = digits.iter().fold(0i32, |e, &c| 10 * e + i32::from(c - b'0'));
    if negative {
        -e
    } else {
        e
    }
}

/// 0.DIGITS x 10^point in positional notation without a needless point or
/// zeros (Rust's `{}`): "1200", "12.5", "0.0125".
fn positional(digits: &[u8], point: i32, out: &mut [u8]) -> usize {
    let n = digits.len();
    if point <= 0 {
        let zeros = (-point) as usize;
        out[..2].copy_from_slice(b"0.");
        out[2..2 + zeros].fill(b'0');
        out[2 + zeros..2 + zeros + n].copy_from_slice(digits);
        2 + zeros + n
    } else if (point as usize) < n {
        let p = point as usize;
        out[..p].copy_from_slice(&digits[..p]);
        out[p] = b'.';
        out[p + 1..n + 1].copy_from_slice(&digits[p..]);
        n + 1
    } else {
        let p = point as usize;
        out[..n].copy_from_slice(digits);
        out[n..p].fill(b'0');
        p
    }
}

/// 0.DIGITS x 10^point in exponent notation (Rust's `{:e}`): "1.25e-7", "1e16".
fn exponent(digits: &[u8], point: i32, out: &mut [u8]) -> usize {
    out[0] = digits[0];
    let mut n = 1;
    if digits.len() > 1 {
        out[1] = b'.';
        out[2..digits.len() + 1].copy_from_slice(&digits[1..]);
        n = digits.len() + 1;
    }
    out[n] = b'e';
    n += 1;
    let e = point - 1;
    if e < 0 {
        out[n] = b'-';
        n += 1;
    }
    let mut text = [0u8; 4];
    let mut m = e.unsigned_abs();
    let mut k = text.len();
    loop {
        k -= 1;
        text[k] = b'0' + (m % 10) as u8;
        m /= 10;
        if m == 0 {
            break;
        }
    }
    let l = text.len() - k;
    out[n..n + l].copy_from_slice(&text[k..]);
    n + l
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The text by std's formatter: `{}`, or `{:e}` where shorter and the
    /// positional text has a run of zeros (what results.csv wrote before).
    fn std_text(v: f64) -> String {
        let a = format!("{v}");
        let b = format!("{v:e}");
        if a.contains("00") && b.len() < a.len() {
            b
        } else {
            a
        }
    }

    fn text(v: f64) -> String {
        let mut out = [0u8; MAX_LEN];
        let n = format(v, &mut out);
        String::from_utf8(out[..n].to_vec()).unwrap()
    }

    #[test]
    fn same_text_as_std_on_chosen_values() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.25,
            120.0,
            1200000.0,
            1e-7,
            1.5e-7,
            -2.1922e-13,
            0.00012,
            0.0012,
            0.012,
            100.0,
            1000.0,
            1e15,
            1e16,
            1e17,
            1.2345e20,
            123456789012345680.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            5e-324,
            -5e-324,
            f64::from_bits(0x000f_ffff_ffff_ffff),
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1.0 / 3.0,
            2.0 / 3.0,
            9007199254740993.0,
            0.30000000000000004,
        ];
        for v in values {
            assert_eq!(text(v), std_text(v), "{v:?}");
        }
        for k in -330..310 {
            for m in [1.0, 1.5, 9.999999999999999, 2.5] {
                let v = m * 10f64.powi(k);
                assert_eq!(text(v), std_text(v), "{v:?}");
            }
        }
    }

    /// Random bit patterns (every exponent, every sign) and random values of
    /// the sizes results.csv holds: the text is std's, byte for byte.
    #[test]
    fn same_text_as_std_on_random_doubles() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for _ in 0..2_000_000 {
            let v = f64::from_bits(rng.next_u64());
            assert_eq!(text(v), std_text(v), "{v:?} ({:#x})", v.to_bits());
            let unit = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            let w = (2.0 * unit - 1.0) * 10f64.powi((rng.next_u64() % 21) as i32 - 15);
            assert_eq!(text(w), std_text(w), "{w:?}");
        }
    }

    /// Doubles with few fraction bits (2^36..2^53, ulp 2^-16..1), where
    /// ties between two shortest decimals occur.
    #[test]
    fn same_text_as_std_on_ties() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        let mut ties = 0;
        for _ in 0..1_000_000 {
            let m = (rng.next_u64() >> 11) | (1 << 52);
            let e = -((rng.next_u64() % 17) as i32);
            let v = m as f64 * 2f64.powi(e);
            let mut ryu_buf = ryu::Buffer::new();
            if ryu_buf.format_finite(v) != format!("{v:?}") {
                ties += 1;
            }
            assert_eq!(text(v), std_text(v), "{v:?}");
            assert_eq!(text(-v), std_text(-v), "{v:?}");
        }
        assert!(ties > 1000, "{ties} ties in the sample: it tests nothing");
    }

    #[test]
    fn the_text_reads_back_to_the_same_double() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
        for _ in 0..200_000 {
            let v = f64::from_bits(rng.next_u64());
            let back: f64 = text(v).parse().unwrap();
            assert!(back.to_bits() == v.to_bits() || (v.is_nan() && back.is_nan()), "{v:?}");
        }
    }
}
