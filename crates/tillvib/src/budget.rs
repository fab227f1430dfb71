//! The memory budget: every allocation that grows with user input (profile samples,
//! steps, recorded traces, spectra, per-run tables, shard lists, sweep grids) is
//! estimated before it is made and refused with [`Error::TooLarge`], which names the
//! input, the bytes and the budget, instead of letting an allocation fail (which aborts
//! the process) or the machine swap.
//!
//! The budget is `TILLVIB_MEMORY_BUDGET` (bytes, or with a suffix `K`, `M`, `G`, `T`,
//! powers of 1024) if set; otherwise half of the smaller of the machine's physical
//! memory and the process's address-space limit (`ulimit -v`), read from Linux's
//! `/proc`; 8 GiB where neither can be read. It is read once per process.

use std::sync::OnceLock;

use crate::error::{Error, Result};

/// The budget used where the machine's memory cannot be read, bytes.
pub const FALLBACK_BUDGET: u64 = 8 << 30;
/// The environment variable that sets the budget.
pub const BUDGET_ENV: &str = "TILLVIB_MEMORY_BUDGET";

/// The memory budget in bytes (see the module documentation).
pub fn memory_budget() -> u64 {
    static BUDGET: OnceLock<u64> = OnceLock::new();
    *BUDGET.get_or_init(|| {
        if let Some(bytes) = std::env::var(BUDGET_ENV).ok().as_deref().and_then(parse_bytes) {
            return bytes;
        }
        let limits = [physical_memory(), address_space_limit()];
        limits.into_iter().flatten().min().map_or(FALLBACK_BUDGET, |m| m / 2)
    })
}

/// Refuses `bytes` (an estimate) if it exceeds the budget: the error names `parameter`
/// with its `value`, says what the memory is for and what to change.
pub fn check(parameter: &str, value: impl std::fmt::Display, bytes: f64, what: &str) -> Result<()> {
    let budget = memory_budget();
    if bytes.is_finite() && bytes <= budget as f64 {
        return Ok(());
    }
    Err(Error::TooLarge {
        name: parameter.into(),
        value: value.to_string(),
        bytes,
        budget,
        what: what.into(),
    })
}

/// `"12.5 GB"`-style text of a byte count (decimal units).
pub fn human(bytes: f64) -> String {
    if !bytes.is_finite() {
        return "an unbounded amount".into();
    }
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut x = bytes;
    let mut i = 0;
    while x >= 1000.0 && i + 1 < units.len() {
        x /= 1000.0;
        i += 1;
    }
    if i == 0 { format!("{x:.0} {}", units[i]) } else { format!("{x:.1} {}", units[i]) }
}

fn parse_bytes(text: &str) -> Option<u64> {
    let t = text.trim();
    let (number, shift) = match t.chars().last()?.to_ascii_uppercase() {
        'K' => (&t[..t.len() - 1], 10),
        'M' => (&t[..t.len() - 1], 20),
        'G' => (&t[..t.len() - 1], 30),
        'T' => (&t[..t.len() - 1], 40),
        _ => (t, 0),
    };
    let value: f64 = number.trim().parse().ok()?;
    (value.is_finite() && value > 0.0).then(|| (value * (1u64 << shift) as f64) as u64)
}

/// MemTotal of `/proc/meminfo`, bytes.
fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The soft "Max address space" of `/proc/self/limits`, bytes (`None` if unlimited).
fn address_space_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_suffixes() {
        assert_eq!(parse_bytes("1024"), Some(1024));
        assert_eq!(parse_bytes("3G"), Some(3 << 30));
        assert_eq!(parse_bytes(" 1.5 m"), Some(3 << 19));
        assert_eq!(parse_bytes("0"), None);
        assert_eq!(parse_bytes("lots"), None);
        assert_eq!(human(7.7e9), "7.7 GB");
    }

    #[test]
    fn the_budget_is_positive_and_refusals_name_the_input() {
        assert!(memory_budget() > 0);
        assert!(check("runs", 10, 1e3, "the table").is_ok());
        let e = check("record", "[0, 1]", 1e30, "recorded traces").unwrap_err();
        let text = e.to_string();
        assert!(text.contains("`record`") && text.contains("recorded traces"), "{text}");
        assert!(check("x", 1, f64::INFINITY, "y").is_err());
    }
}
