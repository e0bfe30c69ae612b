//! RFC 3339 stamps (UTC, whole seconds) of the kind reports and policy files carry.
//!
//! ```
//! use floe_runtime::{now_utc_rfc3339, utc_rfc3339};
//! assert_eq!(utc_rfc3339(std::time::UNIX_EPOCH), "1970-01-01T00:00:00Z");
//! assert_eq!(now_utc_rfc3339().len(), "2026-01-01T00:00:00Z".len());
//! ```

use std::time::SystemTime;

/// `YYYY-MM-DDTHH:MM:SSZ` (RFC 3339, UTC) of `at` (the epoch if `at` is before it).
pub fn utc_rfc3339(at: SystemTime) -> String {
    let at = at.max(SystemTime::UNIX_EPOCH);
    humantime::format_rfc3339_seconds(at).to_string()
}

/// The current wall-clock time as [`utc_rfc3339`].
pub fn now_utc_rfc3339() -> String {
    utc_rfc3339(SystemTime::now())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, UNIX_EPOCH};

    fn at(secs: u64) -> String {
        utc_rfc3339(UNIX_EPOCH + Duration::from_secs(secs))
    }

    #[test]
    fn dates_are_civil() {
        assert_eq!(at(0), "1970-01-01T00:00:00Z");
        assert_eq!(at(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(at(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(at(4_107_542_399), "2100-02-28T23:59:59Z");
        assert_eq!(
            utc_rfc3339(UNIX_EPOCH - Duration::from_secs(5)),
            "1970-01-01T00:00:00Z"
        );
        let now = now_utc_rfc3339();
        assert!(
            now.ends_with('Z') && now.len() == 20 && now.as_str() > "2024",
            "{now}"
        );
    }
}
