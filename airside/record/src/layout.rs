//! The layout a recording opens with (a Rerun blueprint): which views, where.

use re_sdk::blueprint::{
    Blueprint, Horizontal, Spatial2DView, Spatial3DView, Tabs, TextLogView, TimeSeriesView,
    Vertical,
};

use super::paths;

/// The layout a recording opens with: the 3D scene with the camera image and the event log
/// beside it, the landing step, innovations and gating below.
pub fn blueprint() -> Blueprint {
    let scene = Spatial3DView::new("scene").with_origin(paths::WORLD);
    let camera = Spatial2DView::new("camera").with_origin(paths::CAMERA_IMAGE);
    let events = TextLogView::new("events").with_origin(paths::EVENTS);
    let landing = TimeSeriesView::new("landing step (rh, d, s, a)").with_origin("landing");
    let innovation =
        TimeSeriesView::new("innovations (E, N, U)").with_origin("estimator/innovation");
    let gating =
        TimeSeriesView::new("rejections (gate, invalid, stale)").with_origin("estimator/gating");
    Blueprint::new(
        Vertical::new([
            Horizontal::new([
                scene.into(),
                Vertical::new([camera.into(), events.into()]).with_row_shares([0.6, 0.4]).into(),
            ])
            .with_column_shares([0.62, 0.38])
            .into(),
            Tabs::new([landing.into(), innovation.into(), gating.into()]).into(),
        ])
        .with_row_shares([0.65, 0.35]),
    )
}
