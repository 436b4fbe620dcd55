//! The landing platform's pattern, read from `assets/platform.toml`: the board size and the
//! white rectangles on it.
//!
//! Frame: the platform frame (origin at the board centre, x/y on the board, z up), metres.

use std::path::Path;

use serde::Deserialize;

/// One white rectangle, axis-aligned in the platform frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rectangle {
    pub center_m: [f64; 2],
    pub size_m: [f64; 2],
}

/// The pattern.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pattern {
    pub board_size_m: [f64; 2],
    #[serde(default, rename = "rectangle")]
    pub rectangles: Vec<Rectangle>,
}

/// Why a pattern could not be read.
#[derive(Debug, thiserror::Error)]
pub enum PatternError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: {source}")]
    Parse { path: String, source: toml::de::Error },
    #[error("{path}: {key} = {value}: {why}")]
    Invalid { path: String, key: String, value: String, why: &'static str },
}

impl Pattern {
    pub fn parse(text: &str, path: &str) -> Result<Self, PatternError> {
        let p: Pattern = toml::from_str(text)
            .map_err(|source| PatternError::Parse { path: path.into(), source })?;
        p.validate(path)?;
        Ok(p)
    }

    pub fn load(path: &Path) -> Result<Self, PatternError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| PatternError::Io { path: name.clone(), source })?;
        Self::parse(&text, &name)
    }

    fn validate(&self, path: &str) -> Result<(), PatternError> {
        let bad = |key: String, v: [f64; 2], why| PatternError::Invalid {
            path: path.into(),
            key,
            value: format!("[{}, {}]", v[0], v[1]),
            why,
        };
        let [bw, bh] = self.board_size_m;
        if !(bw.is_finite() && bh.is_finite() && bw > 0.0 && bh > 0.0) {
            return Err(bad(
                "board_size_m".into(),
                self.board_size_m,
                "must be positive and finite",
            ));
        }
        for (i, r) in self.rectangles.iter().enumerate() {
            if !(r.size_m.iter().all(|v| v.is_finite() && *v > 0.0)) {
                return Err(bad(
                    format!("rectangle[{i}].size_m"),
                    r.size_m,
                    "must be positive and finite",
                ));
            }
            let inside = (0..2).all(|k| {
                r.center_m[k].is_finite()
                    && r.center_m[k].abs() + r.size_m[k] / 2.0 <= self.board_size_m[k] / 2.0 + 1e-9
            });
            if !inside {
                return Err(bad(
                    format!("rectangle[{i}].center_m"),
                    r.center_m,
                    "rectangle leaves the board",
                ));
            }
        }
        Ok(())
    }

    /// A plain board with four corner rectangles, drawn when no pattern file can be read (the
    /// view then says so).
    pub fn fallback() -> Self {
        let r = |x: f64, y: f64| Rectangle { center_m: [x, y], size_m: [0.2, 0.2] };
        Self {
            board_size_m: [1.2, 1.2],
            rectangles: vec![r(-0.4, 0.4), r(0.4, 0.4), r(-0.4, -0.4), r(0.4, -0.4)],
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "parsed literals compare exactly")]
mod tests {
    use super::*;

    const FIXTURE: &str = r#"
board_size_m = [1.2, 1.0]

[[rectangle]]
center_m = [0.1, -0.2]
size_m = [0.2, 0.1]

[[rectangle]]
center_m = [-0.4, 0.3]
size_m = [0.3, 0.3]
"#;

    #[test]
    fn parses_fixture() {
        let p = Pattern::parse(FIXTURE, "fixture").unwrap();
        assert_eq!(p.board_size_m, [1.2, 1.0]);
        assert_eq!(p.rectangles.len(), 2);
        assert_eq!(p.rectangles[1].center_m, [-0.4, 0.3]);
    }

    #[test]
    fn refuses_rectangle_off_board_and_unknown_keys() {
        let off = "board_size_m = [1.0, 1.0]\n[[rectangle]]\ncenter_m = [0.45, 0.0]\nsize_m = [0.2, 0.2]\n";
        let e = Pattern::parse(off, "f").unwrap_err().to_string();
        assert!(e.contains("rectangle[0].center_m"), "{e}");
        assert!(Pattern::parse("board_size_m = [1.0, 1.0]\ncolour = 1\n", "f").is_err());
    }

    #[test]
    fn reads_the_asset_when_present() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/platform.toml");
        if path.exists() {
            let p = Pattern::load(&path).unwrap();
            assert!(!p.rectangles.is_empty());
        }
    }
}
