//! The landing platform's pattern as the 3D view draws it: the board size and the white
//! rectangles on it. Taken from the vehicle's own pattern (`airside::vision::Pattern`, the one
//! parser of `assets/platform.toml`, compiled in: what the simulated vehicle's camera sees and
//! the recordings draw), not parsed a second time here.
//!
//! Frame: the platform frame (origin at the board centre, x/y on the board, z up), metres.

/// One white rectangle, axis-aligned in the platform frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Rectangle {
    pub center_m: [f64; 2],
    pub size_m: [f64; 2],
}

/// The pattern.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    pub board_size_m: [f64; 2],
    pub rectangles: Vec<Rectangle>,
}

impl Pattern {
    /// The drawing of the vehicle's pattern.
    pub fn from_vehicle(p: &airside::vision::Pattern) -> Self {
        Self {
            board_size_m: p.board_size_m,
            rectangles: p
                .rectangles
                .iter()
                .map(|r| Rectangle { center_m: [r.center_m.x, r.center_m.y], size_m: r.size_m })
                .collect(),
        }
    }

    /// The compiled-in pattern the vehicle flies with, or why it cannot be read.
    pub fn vehicle_default() -> Result<Self, String> {
        airside::vision::Pattern::default_pattern()
            .map(|p| Self::from_vehicle(&p))
            .map_err(|e| e.to_string())
    }

    /// A plain board with four corner rectangles, drawn when no pattern can be read (the view
    /// then says so).
    pub fn fallback() -> Self {
        let r = |x: f64, y: f64| Rectangle { center_m: [x, y], size_m: [0.2, 0.2] };
        Self {
            board_size_m: [1.2, 1.2],
            rectangles: vec![r(-0.4, 0.4), r(0.4, 0.4), r(-0.4, -0.4), r(0.4, -0.4)],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[expect(clippy::float_cmp, reason = "copied values compare exactly")]
    fn the_vehicles_pattern_is_drawn_as_it_is() {
        let vehicle = airside::vision::Pattern::default_pattern().unwrap();
        let drawn = Pattern::vehicle_default().unwrap();
        assert_eq!(drawn.board_size_m, vehicle.board_size_m);
        assert_eq!(drawn.rectangles.len(), vehicle.rectangles.len());
        assert!(!drawn.rectangles.is_empty());
        for (d, v) in drawn.rectangles.iter().zip(&vehicle.rectangles) {
            assert_eq!(d.center_m, [v.center_m.x, v.center_m.y]);
            assert_eq!(d.size_m, v.size_m);
        }
    }
}
