//! The platform's pattern: a dark board with white axis-aligned rectangles (`assets/platform.toml`).
//!
//! Frame: the platform frame (origin at the board centre, x/y on the board, z up), metres. A
//! rectangle's corners are numbered counter-clockwise seen from above, starting at (+x, +y):
//! `[(+,+), (-,+), (-,-), (+,-)]` relative to its centre. Seen by a camera above the board, that
//! order has a negative shoelace area in pixel coordinates (u right, v down).

use std::path::{Path, PathBuf};

use nalgebra::{Point2, Point3};
use serde::Deserialize;

use crate::config::place::{self, LineCol};

/// The default pattern, compiled in so the binary runs from anywhere.
pub const DEFAULT_TOML: &str = include_str!("../../../../assets/platform.toml");

/// The largest board the helicopter's platform can carry, per side.
pub const MAX_BOARD_SIDE_M: f64 = 1.5;

/// What can be wrong with a pattern file.
#[derive(Debug, thiserror::Error)]
pub enum PatternError {
    #[error("cannot read platform file {path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("platform file {}: {}{message}", place::describe(.origin, *.at), place::key_prefix(.key.as_deref()))]
    Parse { origin: String, at: Option<LineCol>, key: Option<String>, message: String },
    /// A value the pattern cannot have; `at` is where the offending key or rectangle is.
    #[error("platform file {}: {message}", place::describe(.origin, *.at))]
    Invalid { origin: String, at: Option<LineCol>, message: String },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PatternFile {
    board_size_m: [f64; 2],
    #[serde(default)]
    rectangle: Vec<RectangleFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RectangleFile {
    center_m: [f64; 2],
    size_m: [f64; 2],
}

/// One white rectangle, platform frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rectangle {
    pub center_m: Point2<f64>,
    /// Width along platform x, height along platform y.
    pub size_m: [f64; 2],
}

impl Rectangle {
    /// Corners counter-clockwise seen from above, starting at (+x, +y).
    pub fn corners(&self) -> [Point2<f64>; 4] {
        let (hx, hy) = (0.5 * self.size_m[0], 0.5 * self.size_m[1]);
        let c = self.center_m;
        [
            Point2::new(c.x + hx, c.y + hy),
            Point2::new(c.x - hx, c.y + hy),
            Point2::new(c.x - hx, c.y - hy),
            Point2::new(c.x + hx, c.y - hy),
        ]
    }

    /// Corners as 3-D points on the board (z = 0).
    pub fn corners_3d(&self) -> [Point3<f64>; 4] {
        self.corners().map(|p| Point3::new(p.x, p.y, 0.0))
    }

    fn min_x(&self) -> f64 {
        self.center_m.x - 0.5 * self.size_m[0]
    }
    fn max_x(&self) -> f64 {
        self.center_m.x + 0.5 * self.size_m[0]
    }
    fn min_y(&self) -> f64 {
        self.center_m.y - 0.5 * self.size_m[1]
    }
    fn max_y(&self) -> f64 {
        self.center_m.y + 0.5 * self.size_m[1]
    }

    /// Distance from a board point to this rectangle (0 inside).
    pub fn distance_m(&self, p: &Point2<f64>) -> f64 {
        let dx = (self.min_x() - p.x).max(p.x - self.max_x()).max(0.0);
        let dy = (self.min_y() - p.y).max(p.y - self.max_y()).max(0.0);
        dx.hypot(dy)
    }

    /// Gap between two rectangles (negative or zero when they overlap or touch).
    fn gap_m(&self, o: &Rectangle) -> f64 {
        let gx = (o.min_x() - self.max_x()).max(self.min_x() - o.max_x());
        let gy = (o.min_y() - self.max_y()).max(self.min_y() - o.max_y());
        gx.max(gy)
    }
}

/// The validated pattern.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    /// Board width (platform x) and height (platform y).
    pub board_size_m: [f64; 2],
    pub rectangles: Vec<Rectangle>,
    /// Points on the dark board at least [`DARK_MARGIN_M`] from every rectangle and the edge:
    /// what the vision checks to be dark before it believes a detection.
    pub dark_points_m: Vec<Point2<f64>>,
}

/// Clearance of the dark check points from rectangles and the board's edge.
pub const DARK_MARGIN_M: f64 = 0.02;

impl Pattern {
    /// The compiled-in default (`assets/platform.toml`).
    pub fn default_pattern() -> Result<Self, PatternError> {
        Self::from_toml_str("defaults (assets/platform.toml)", DEFAULT_TOML)
    }

    /// The pattern in the file at `path`, or the default when `None`.
    pub fn load(path: Option<&Path>) -> Result<Self, PatternError> {
        match path {
            None => Self::default_pattern(),
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|error| PatternError::Io { path: p.to_path_buf(), error })?;
                Self::from_toml_str(&p.display().to_string(), &text)
            }
        }
    }

    /// Parses and validates a pattern; `origin` names it in messages.
    pub fn from_toml_str(origin: &str, text: &str) -> Result<Self, PatternError> {
        let file: PatternFile = toml::from_str(text).map_err(|e| {
            let (at, key) = place::locate(text, &e);
            PatternError::Parse {
                origin: origin.to_string(),
                at,
                key,
                message: e.message().to_string(),
            }
        })?;
        let rectangles: Vec<Rectangle> = file
            .rectangle
            .iter()
            .map(|r| Rectangle { center_m: Point2::from(r.center_m), size_m: r.size_m })
            .collect();
        Self::checked(file.board_size_m, rectangles).map_err(|p| PatternError::Invalid {
            origin: origin.to_string(),
            at: p.key.as_deref().and_then(|k| place::line_of(text, k)),
            message: p.message,
        })
    }

    /// A validated pattern built in code; the error names the bad rectangle (numbered from 1, in
    /// the order given) or key.
    pub fn new(board_size_m: [f64; 2], rectangles: Vec<Rectangle>) -> Result<Self, PatternError> {
        Self::checked(board_size_m, rectangles).map_err(|p| PatternError::Invalid {
            origin: "(built in code)".into(),
            at: None,
            message: p.message,
        })
    }

    fn checked(board_size_m: [f64; 2], rectangles: Vec<Rectangle>) -> Result<Self, Problem> {
        let board = |message: String| Problem { message, key: Some("board_size_m".into()) };
        // Rectangles are numbered from 1 for people, from 0 in the key.
        let rect = |n: usize, message: String| Problem {
            message,
            key: Some(format!("rectangle[{}]", n.saturating_sub(1))),
        };
        let [bw, bh] = board_size_m;
        if !(bw.is_finite() && bh.is_finite() && bw > 0.0 && bh > 0.0) {
            return Err(board(format!(
                "board_size_m = {board_size_m:?}: must be two positive numbers"
            )));
        }
        if bw > MAX_BOARD_SIDE_M || bh > MAX_BOARD_SIDE_M {
            return Err(board(format!(
                "board_size_m = {board_size_m:?}: the board must fit in {MAX_BOARD_SIDE_M} m x \
                 {MAX_BOARD_SIDE_M} m"
            )));
        }
        if rectangles.is_empty() {
            return Err(Problem {
                message: "no [[rectangle]]: the pattern needs white rectangles to be seen".into(),
                key: None,
            });
        }
        for (i, r) in rectangles.iter().enumerate() {
            let n = i + 1;
            if !(r.center_m.x.is_finite() && r.center_m.y.is_finite()) {
                return Err(rect(n, format!("rectangle {n}: center_m must be finite")));
            }
            if !(r.size_m.iter().all(|s| s.is_finite() && *s > 0.0)) {
                return Err(rect(
                    n,
                    format!("rectangle {n}: size_m = {:?} must be positive", r.size_m),
                ));
            }
            if r.min_x() < -0.5 * bw
                || r.max_x() > 0.5 * bw
                || r.min_y() < -0.5 * bh
                || r.max_y() > 0.5 * bh
            {
                return Err(rect(
                    n,
                    format!(
                        "rectangle {n} (center_m = [{}, {}], size_m = {:?}) reaches outside the \
                         {bw} m x {bh} m board",
                        r.center_m.x, r.center_m.y, r.size_m
                    ),
                ));
            }
        }
        for i in 0..rectangles.len() {
            for j in i + 1..rectangles.len() {
                if rectangles[i].gap_m(&rectangles[j]) <= 0.0 {
                    return Err(rect(
                        j + 1,
                        format!(
                            "rectangles {} and {} overlap or touch: each must be surrounded by \
                             dark board",
                            i + 1,
                            j + 1
                        ),
                    ));
                }
            }
        }
        if let Some(deg) = rotational_symmetry_deg(board_size_m, &rectangles) {
            return Err(Problem {
                message: format!(
                    "the pattern maps onto itself when rotated by {deg} degrees: the heading \
                     would be ambiguous"
                ),
                key: None,
            });
        }
        let dark_points_m = dark_points(board_size_m, &rectangles);
        Ok(Self { board_size_m, rectangles, dark_points_m })
    }
}

/// Why a pattern is refused, and the key (`board_size_m`, `rectangle[i]`) it is about.
struct Problem {
    message: String,
    key: Option<String>,
}

/// The rotation (90, 180 or 270 degrees about the board centre) that maps the pattern onto itself,
/// if any.
fn rotational_symmetry_deg(board: [f64; 2], rects: &[Rectangle]) -> Option<u32> {
    let square = (board[0] - board[1]).abs() < 1e-9;
    let tol = 1e-6;
    for k in 1..4u32 {
        if k % 2 == 1 && !square {
            continue;
        }
        let maps = rects.iter().all(|r| {
            let (c, s) = match k {
                1 => ((-r.center_m.y, r.center_m.x), [r.size_m[1], r.size_m[0]]),
                2 => ((-r.center_m.x, -r.center_m.y), r.size_m),
                _ => ((r.center_m.y, -r.center_m.x), [r.size_m[1], r.size_m[0]]),
            };
            rects.iter().any(|o| {
                (o.center_m.x - c.0).abs() < tol
                    && (o.center_m.y - c.1).abs() < tol
                    && (o.size_m[0] - s[0]).abs() < tol
                    && (o.size_m[1] - s[1]).abs() < tol
            })
        });
        if maps {
            return Some(90 * k);
        }
    }
    None
}

fn dark_points(board: [f64; 2], rects: &[Rectangle]) -> Vec<Point2<f64>> {
    let n = 16;
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let x = (-0.5 + (f64::from(i) + 0.5) / f64::from(n)) * board[0];
            let y = (-0.5 + (f64::from(j) + 0.5) / f64::from(n)) * board[1];
            let p = Point2::new(x, y);
            let edge = (0.5 * board[0] - x.abs()).min(0.5 * board[1] - y.abs());
            if edge >= DARK_MARGIN_M && rects.iter().all(|r| r.distance_m(&p) >= DARK_MARGIN_M) {
                out.push(p);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_pattern_is_valid_and_asymmetric() {
        let p = Pattern::default_pattern().unwrap();
        assert!(p.board_size_m.iter().all(|s| (s - 1.2).abs() < 1e-12));
        assert!(p.rectangles.len() >= 8);
        assert!(p.dark_points_m.len() > 50);
    }

    #[test]
    fn a_pattern_built_in_code_is_checked_as_a_file_is() {
        let ok = Pattern::default_pattern().unwrap();
        let again = Pattern::new(ok.board_size_m, ok.rectangles.clone()).unwrap();
        assert_eq!(again.rectangles.len(), ok.rectangles.len());
        let e = Pattern::new([1.2, 1.2], Vec::new()).unwrap_err();
        assert!(matches!(e, PatternError::Invalid { .. }));
        assert!(e.to_string().contains("no [[rectangle]]"), "{e}");
        let big = Pattern::new([2.0, 1.0], ok.rectangles).unwrap_err();
        assert!(big.to_string().contains("board_size_m"), "{big}");
    }

    #[test]
    fn overlap_is_named() {
        let text = "board_size_m = [1.0, 1.0]\n[[rectangle]]\ncenter_m = [0.0, 0.0]\nsize_m = [0.2, 0.2]\n\
                    [[rectangle]]\ncenter_m = [0.3, 0.0]\nsize_m = [0.1, 0.1]\n\
                    [[rectangle]]\ncenter_m = [0.05, 0.05]\nsize_m = [0.2, 0.2]\n";
        let e = Pattern::from_toml_str("t.toml", text).unwrap_err().to_string();
        assert!(e.contains("rectangles 1 and 3 overlap"), "{e}");
        // Where the second of the two is.
        assert!(e.starts_with("platform file t.toml, line 8, "), "{e}");
    }

    #[test]
    fn none_outside_and_unknown_keys_are_refused() {
        let e = Pattern::from_toml_str("t", "board_size_m = [1.0, 1.0]\n").unwrap_err();
        assert!(e.to_string().contains("no [[rectangle]]"), "{e}");
        let e = Pattern::from_toml_str(
            "t",
            "board_size_m = [1.0, 1.0]\n[[rectangle]]\ncenter_m = [0.45, 0.0]\nsize_m = [0.2, 0.2]\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("rectangle 1"), "{e}");
        let e = Pattern::from_toml_str(
            "t",
            "board_size_m = [1.0, 1.0]\n[[rectangle]]\ncentre_m = [0.0, 0.0]\nsize_m = [0.2, 0.2]\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("centre_m"), "{e}");
        let e = Pattern::from_toml_str(
            "t",
            "board_size_m = [2.0, 1.0]\n[[rectangle]]\ncenter_m = [0.3, 0.0]\nsize_m = [0.2, 0.2]\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("board_size_m"), "{e}");
    }

    /// A bad pattern file: a wrong type, a typo'd key, the place of a refused value.
    #[test]
    fn a_bad_pattern_file_names_file_line_and_key() {
        let text = "board_size_m = [1.0, 1.0]\n[[rectangle]]\ncenter_m = [0.0, 0.0]\nsize_m = [0.2, 0.2]\n\
                    [[rectangle]]\ncenter_m = [0.3, \"x\"]\nsize_m = [0.1, 0.1]\n";
        let e = Pattern::from_toml_str("p.toml", text).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "platform file p.toml, line 6, column 18: key `rectangle[1].center_m[1]`: "
            ),
            "{e}"
        );
        let text = "board_size_m = [1.0, 1.0]\n[[rectangle]]\ncentre_m = [0.0, 0.0]\nsize_m = [0.2, 0.2]\n";
        let e = Pattern::from_toml_str("p.toml", text).unwrap_err().to_string();
        assert!(
            e.starts_with("platform file p.toml, line 3, column 1: key `rectangle[0].centre_m`: "),
            "{e}"
        );
        let e = Pattern::from_toml_str("p.toml", "\nboard_size_m = [9.0, 1.0]\n[[rectangle]]\ncenter_m = [0.0, 0.0]\nsize_m = [0.2, 0.2]\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("platform file p.toml, line 2, column 16: board_size_m"), "{e}");
    }

    #[test]
    fn symmetric_pattern_is_refused() {
        let text = "board_size_m = [1.0, 1.0]\n\
                    [[rectangle]]\ncenter_m = [0.3, 0.0]\nsize_m = [0.1, 0.2]\n\
                    [[rectangle]]\ncenter_m = [-0.3, 0.0]\nsize_m = [0.1, 0.2]\n";
        let e = Pattern::from_toml_str("t", text).unwrap_err();
        assert!(e.to_string().contains("180 degrees"), "{e}");
    }
}
