//! Checks of single configuration values, shared by every configuration's `validate()`, so that
//! a rejected value is reported the same way everywhere: its key, its value and what is allowed.

/// A configuration value that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} = {value}: {allowed}")]
pub struct ConfigError {
    /// The key as it is written in the configuration, with its table (`lrf.n_beams`,
    /// `robot.camera.range_max_m`).
    pub key: String,
    /// The rejected value as text.
    pub value: String,
    /// What the key allows.
    pub allowed: String,
}

impl ConfigError {
    pub fn new(key: impl Into<String>, value: impl ToString, allowed: impl Into<String>) -> ConfigError {
        ConfigError { key: key.into(), value: value.to_string(), allowed: allowed.into() }
    }

    /// The same error with `prefix.` in front of its key (the process or table it belongs to).
    pub fn within(mut self, prefix: &str) -> ConfigError {
        self.key = format!("{prefix}.{}", self.key);
        self
    }
}

/// A finite number greater than zero.
pub fn positive(key: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(key, value, "must be a finite number > 0"))
    }
}

/// A finite number at least zero.
pub fn non_negative(key: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(key, value, "must be a finite number >= 0"))
    }
}

/// A finite number.
pub fn finite(key: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() { Ok(()) } else { Err(ConfigError::new(key, value, "must be a finite number")) }
}

/// A finite number in `[min, max]`.
pub fn within(key: &str, value: f64, min: f64, max: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= min && value <= max {
        Ok(())
    } else {
        Err(ConfigError::new(key, value, format!("must lie in [{min}, {max}]")))
    }
}

/// A count of at least `min`.
pub fn at_least(key: &str, value: u64, min: u64) -> Result<(), ConfigError> {
    if value >= min { Ok(()) } else { Err(ConfigError::new(key, value, format!("must be at least {min}"))) }
}

/// `low` strictly below `high`, reported on `high_key`.
pub fn below(low_key: &str, low: f64, high_key: &str, high: f64) -> Result<(), ConfigError> {
    if low < high {
        Ok(())
    } else {
        Err(ConfigError::new(high_key, high, format!("must be greater than {low_key} ({low})")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_key_value_and_what_is_allowed() {
        let e = positive("n_beams", 0.0).expect_err("zero").within("lrf");
        assert_eq!(e.to_string(), "lrf.n_beams = 0: must be a finite number > 0");
        assert!(non_negative("x", f64::NAN).is_err());
        assert!(within("x", 2.0, 0.0, 1.0).expect_err("out").to_string().contains("[0, 1]"));
        assert!(below("range_min_m", 5.0, "range_max_m", 4.5).expect_err("order").to_string().contains("range_min_m"));
        assert!(at_least("k", 0, 1).is_err() && at_least("k", 1, 1).is_ok());
    }
}
