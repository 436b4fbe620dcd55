//! `airside pattern`: a printable drawing of the platform's pattern (SVG, true size in
//! millimetres), from the pattern file. Platform frame: x to the right, y up on the drawing.

use std::fmt::Write as _;
use std::path::PathBuf;

use airside::vision::Pattern;
use anyhow::Context;
use clap::Args;

#[derive(Debug, Args)]
pub struct PatternArgs {
    /// Pattern file (default: the compiled-in assets/platform.toml).
    #[arg(long)]
    platform: Option<PathBuf>,
    /// Where to write the SVG.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: &PatternArgs) -> anyhow::Result<()> {
    let pattern = Pattern::load(a.platform.as_deref()).context("loading the platform pattern")?;
    let svg = svg(&pattern);
    std::fs::write(&a.out, svg).with_context(|| format!("writing {}", a.out.display()))?;
    println!("wrote {} ({} rectangles)", a.out.display(), pattern.rectangles.len());
    Ok(())
}

/// The drawing: the board in black, the rectangles in white, a margin with the platform axes.
pub fn svg(p: &Pattern) -> String {
    let mm = |m: f64| m * 1000.0;
    let [bw, bh] = p.board_size_m;
    let margin = 30.0;
    let (w, h) = (mm(bw) + 2.0 * margin, mm(bh) + 2.0 * margin + 20.0);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}mm" height="{h}mm" viewBox="0 0 {w} {h}">"#
    );
    let _ = writeln!(s, r#"<rect x="0" y="0" width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<rect x="{margin}" y="{margin}" width="{}" height="{}" fill="black"/>"#,
        mm(bw),
        mm(bh)
    );
    // Platform (x, y) metres -> drawing millimetres, y up.
    let to_x = |x: f64| margin + mm(x + 0.5 * bw);
    let to_y = |y: f64| margin + mm(0.5 * bh - y);
    for r in &p.rectangles {
        let x0 = to_x(r.center_m.x - 0.5 * r.size_m[0]);
        let y0 = to_y(r.center_m.y + 0.5 * r.size_m[1]);
        let _ = writeln!(
            s,
            r#"<rect x="{x0:.2}" y="{y0:.2}" width="{:.2}" height="{:.2}" fill="white"/>"#,
            mm(r.size_m[0]),
            mm(r.size_m[1])
        );
    }
    // Axes of the platform frame in the margin: x along the bottom edge, y along the left one.
    let (ox, oy) = (margin - 12.0, margin + mm(bh) + 12.0);
    let _ = writeln!(
        s,
        r#"<path d="M{ox} {oy} h60 m-6 -4 l6 4 l-6 4 M{ox} {oy} v-60 m-4 6 l4 -6 l4 6" stroke="black" fill="none" stroke-width="1"/>"#
    );
    let _ = writeln!(s, r#"<text x="{}" y="{}" font-size="8">x</text>"#, ox + 64.0, oy + 3.0);
    let _ = writeln!(s, r#"<text x="{}" y="{}" font-size="8">y</text>"#, ox - 3.0, oy - 64.0);
    let _ = writeln!(
        s,
        r#"<text x="{margin}" y="{}" font-size="7">heliland platform pattern: board {} x {} m, {} rectangles, print at 100 % (1 unit = 1 mm); origin at the board centre</text>"#,
        h - 8.0,
        bw,
        bh,
        p.rectangles.len()
    );
    s.push_str("</svg>\n");
    s
}
