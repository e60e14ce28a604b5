//! Measurements behind `gpucur bench` and `benches/`: each row is one configuration timed in
//! this process, so ratios between rows of one run are meaningful; nothing here is a test.

pub mod env;
pub mod learn;
pub mod train;

/// Seconds of CPU time this process has used (all threads: lavapipe's and burn's workers too).
pub fn process_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we pass and reads nothing else.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Parse a comma-separated list of counts such as `1,64,1024` or `4k,256k`.
pub fn parse_list(s: &str) -> crate::Result<Vec<usize>> {
    s.split(',')
        .map(|p| parse_count(p.trim()).map(|v| v as usize))
        .collect()
}

/// Parse a count with an optional `k` / `M` / `G` suffix: `20M`, `1.5M`, `500k`, `4096`.
pub fn parse_count(s: &str) -> crate::Result<u64> {
    let bad = || {
        crate::Error::config(format!(
            "{s:?} is not a count (examples: 4096, 500k, 1.5M, 20M)"
        ))
    };
    let t = s.trim();
    if t.is_empty() {
        return Err(bad());
    }
    let (num, mul) = match t.chars().last().unwrap() {
        'k' | 'K' => (&t[..t.len() - 1], 1e3),
        'm' | 'M' => (&t[..t.len() - 1], 1e6),
        'g' | 'G' | 'b' | 'B' => (&t[..t.len() - 1], 1e9),
        _ => (t, 1.0),
    };
    let v: f64 = num.parse().map_err(|_| bad())?;
    if !v.is_finite() || v < 0.0 {
        return Err(bad());
    }
    let out = v * mul;
    if out.fract() != 0.0 || out > u64::MAX as f64 {
        return Err(bad());
    }
    Ok(out as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_parse_with_suffixes() {
        assert_eq!(parse_count("20M").unwrap(), 20_000_000);
        assert_eq!(parse_count("1.5M").unwrap(), 1_500_000);
        assert_eq!(parse_count("500k").unwrap(), 500_000);
        assert_eq!(parse_count("4096").unwrap(), 4096);
        assert!(parse_count("1.5").is_err());
        assert!(parse_count("-3").is_err());
        assert!(parse_count("abc").is_err());
        assert!(parse_count("").is_err());
        assert_eq!(parse_list("1,64, 4k").unwrap(), vec![1, 64, 4000]);
    }
}
