//! The landing platform's pattern as the 3D view draws it: the board size and the white
//! rectangles on it. Taken from the connected vehicle's `welcome` (`platform`: the pattern it
//! looks for, read by the vehicle's one parser of its platform description), not parsed here;
//! a vehicle that does not describe it gets a stand-in board, and the view says so.
//!
//! Frame: the platform frame (origin at the board centre, x/y on the board, z up), metres.

use protocol::msg::PlatformInfo;

/// Why the stand-in board is drawn while no vehicle has described its pattern.
pub const NOT_DESCRIBED: &str = "not described by the vehicle";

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
    /// The drawing of the pattern a vehicle describes.
    pub fn from_platform(p: &PlatformInfo) -> Self {
        Self {
            board_size_m: p.board_size_m,
            rectangles: p
                .rectangles
                .iter()
                .map(|r| Rectangle { center_m: r.center_m, size_m: r.size_m })
                .collect(),
        }
    }

    /// A plain board with four corner rectangles, drawn when no pattern is known (the view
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
        let vehicle = protocol::fixtures::platform();
        let drawn = Pattern::from_platform(&vehicle);
        assert_eq!(drawn.board_size_m, vehicle.board_size_m);
        assert_eq!(drawn.rectangles.len(), vehicle.rectangles.len());
        assert!(!drawn.rectangles.is_empty());
        for (d, v) in drawn.rectangles.iter().zip(&vehicle.rectangles) {
            assert_eq!(d.center_m, v.center_m);
            assert_eq!(d.size_m, v.size_m);
        }
    }
}
