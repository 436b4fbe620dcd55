//! Time plots of x and y for GPS, vision (in the ground frame) and the reference, as the paper's
//! Fig. 5 (a) and (b), plus the estimate and, in simulation, the truth; and the touchdown scatter
//! of Fig. 8 (offsets from the platform centre in the platform frame, with the 0.5 m and 1.0 m
//! circles).
//!
//! Each plot is fed a decimated copy of the window it shows (a few points per pixel column), so
//! its cost does not grow with the 30 minutes the tracks hold.

use eframe::egui;
use egui_plot::{Legend, Line, Plot, PlotPoints, Points};

use super::color_of;
use crate::station::Station;
use crate::tracks::{TrackKind, Tracks};

/// The time windows the operator can pick, seconds (`None`: everything held).
pub const WINDOWS: [(Option<f64>, &str); 4] =
    [(Some(60.0), "1 min"), (Some(300.0), "5 min"), (Some(900.0), "15 min"), (None, "all")];

/// The decimated series of one plot.
#[derive(Debug, Default, Clone)]
pub struct Series {
    pub lines: Vec<(TrackKind, Vec<[f64; 2]>)>,
}

/// Decimates x and y of every plotted track over `[t0, t1]` for plots `columns` pixels wide,
/// in one pass per track.
pub fn series_xy(
    tracks: &Tracks,
    t0: f64,
    t1: f64,
    columns: usize,
    with_truth: bool,
) -> [Series; 2] {
    let (mut sx, mut sy) = (Series::default(), Series::default());
    for kind in TrackKind::ALL {
        if kind == TrackKind::Truth && !with_truth {
            continue;
        }
        let (mut x, mut y) = (Vec::new(), Vec::new());
        tracks.get(kind).decimate_axes([0, 1], t0, t1, columns, [&mut x, &mut y]);
        sx.lines.push((kind, x));
        sy.lines.push((kind, y));
    }
    [sx, sy]
}

#[derive(Debug)]
pub struct PlotsPanel {
    window: usize,
    pub show_truth: bool,
}

impl Default for PlotsPanel {
    fn default() -> Self {
        Self { window: 1, show_truth: false }
    }
}

impl PlotsPanel {
    /// The time range the plots show, given the newest sample time.
    pub fn range(&self, latest_s: f64) -> (f64, f64) {
        match WINDOWS.get(self.window).and_then(|w| w.0) {
            Some(w) => (latest_s - w, latest_s),
            None => (f64::NEG_INFINITY, latest_s),
        }
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, station: &Station) {
        ui.horizontal(|ui| {
            ui.strong("Fig. 5: x, y of GPS, vision (ground frame), reference");
            for (i, (_, name)) in WINDOWS.iter().enumerate() {
                ui.selectable_value(&mut self.window, i, *name);
            }
            ui.checkbox(&mut self.show_truth, "truth");
        });
        let Some(latest) = station.tracks.latest_time_s() else {
            ui.label("no tracks yet");
            return;
        };
        let (t0, t1) = self.range(latest);
        let columns = ui.available_width().max(50.0) as usize;
        let h = ((ui.available_height() - 8.0) / 2.0).max(60.0);
        let link = egui::Id::unique("fig5-x-link");
        let both = series_xy(&station.tracks, t0, t1, columns, self.show_truth);
        for (axis, (s, name)) in both.into_iter().zip(["x (east) m", "y (north) m"]).enumerate() {
            Plot::new(("fig5", axis))
                .height(h)
                .legend(Legend::default())
                .link_axis(link, [true, false])
                .x_axis_label("vehicle time s")
                .y_axis_label(name)
                .show(ui, |plot_ui| {
                    for (kind, pts) in s.lines {
                        plot_ui.line(
                            Line::new(kind.label(), PlotPoints::from(pts))
                                .color(color_of(kind.rgba()))
                                .width(1.5),
                        );
                    }
                });
        }
    }
}

/// The touchdown scatter of the paper's Fig. 8.
#[derive(Debug, Default)]
pub struct TouchdownPlot;

impl TouchdownPlot {
    pub fn ui(&mut self, ui: &mut egui::Ui, station: &Station) {
        ui.strong(format!("Fig. 8: {} touchdowns (platform frame)", station.touchdowns.len()));
        let circle = |r: f64| -> Vec<[f64; 2]> {
            (0..=64)
                .map(|i| {
                    let a = f64::from(i) / 64.0 * std::f64::consts::TAU;
                    [r * a.cos(), r * a.sin()]
                })
                .collect()
        };
        let pts: Vec<[f64; 2]> =
            station.touchdowns.iter().map(|t| t.offset_in_platform_m).collect();
        Plot::new("fig8").data_aspect(1.0).view_aspect(1.0).include_y(1.1).include_y(-1.1).show(
            ui,
            |p| {
                p.line(
                    Line::new("1.0 m", PlotPoints::from(circle(1.0))).color(egui::Color32::GRAY),
                );
                p.line(
                    Line::new("0.5 m", PlotPoints::from(circle(0.5))).color(egui::Color32::GRAY),
                );
                p.points(
                    Points::new("centre", PlotPoints::from(vec![[0.0, 0.0]]))
                        .shape(egui_plot::MarkerShape::Cross)
                        .radius(6.0),
                );
                p.points(
                    Points::new("touchdowns", PlotPoints::from(pts))
                        .radius(3.0)
                        .color(egui::Color32::LIGHT_BLUE),
                );
            },
        );
    }
}
