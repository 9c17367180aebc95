//! The speed-vs-error report: equal-error time ratios, the Markdown tables and the plot.

use super::sweep::*;

/// Registers a system sans-serif font as plotters' "sans-serif" (its bitmap backend draws text
/// only with a registered font).
pub fn register_plot_font() -> Result<(), String> {
    let font = FONT_PATHS
        .iter()
        .find_map(|p| std::fs::read(p).ok())
        .ok_or_else(|| format!("no font found for the plot's text (tried {FONT_PATHS:?})"))?;
    // register_font keeps the bytes for the process's lifetime.
    plotters::style::register_font(
        "sans-serif",
        plotters::style::FontStyle::Normal,
        Box::leak(font.into_boxed_slice()),
    )
    .map_err(|_| "the font could not be read".to_string())
}

impl SpeedVsError {
    /// Seconds per shot `method` needs for RMS error `target`, interpolating log-log between the
    /// cheapest setting at or below the target and the cheapest above it; `None` outside the range.
    pub fn seconds_at_error(&self, method: &str, target: f64, workload: usize) -> Option<f64> {
        let mut points: Vec<(f64, f64)> = self
            .measurements
            .iter()
            .filter(|m| m.method == method && m.rms_error > 0.0)
            .map(|m| (m.rms_error.ln(), m.shot_seconds[workload].ln()))
            .collect();
        points.sort_by(|a, b| b.0.total_cmp(&a.0));
        let t = target.ln();
        // The first crossing from above the target to at or below it, in order of falling error.
        for pair in points.windows(2) {
            let ((e0, s0), (e1, s1)) = (pair[0], pair[1]);
            if e0 >= t && e1 <= t {
                let w = if e0 == e1 { 0.0 } else { (e0 - t) / (e0 - e1) };
                return Some((s0 + w * (s1 - s0)).exp());
            }
        }
        None
    }

    /// Hemicube seconds over `dome` ("dome" or "dome-traced") seconds at the same RMS error, on
    /// one workload.
    pub fn hemicube_over_dome(&self, dome: &str, target: f64, workload: usize) -> Option<f64> {
        Some(
            self.seconds_at_error("hemicube", target, workload)?
                / self.seconds_at_error(dome, target, workload)?,
        )
    }

    /// The error targets of the headline table.
    pub const TARGETS: [f64; 5] = [0.005, 0.002, 0.001, 0.0005, 0.0002];

    /// The report as Markdown; `command` is the line that reproduces it.
    pub fn markdown(&self, command: &str, machine: &str) -> String {
        let mut out = String::new();
        out.push_str("# Speed against error\n\n");
        out.push_str(&format!("Reproduce: `{command}` (writes this file and its JSON). Measured on {machine}, all numbers from one run.\n\n"));
        out.push_str(&format!(
            "Error: RMS and largest relative error of the area-to-area form factor over the {} configurations \
             below (less the one smaller than a cell, reported in its own column), each shot from the same {} \
             stratified points of its `from` polygon, against Lambert's exact formula at those points (Monte Carlo \
             with 2^18 rays per point where an occluder is present); each configuration's error is the RMS over {} \
             seeds (different dome rotations and ray directions).\n\n\
             Speed: seconds of one shot (one shooting point) against all elements of the bundled Cornell box, \
             alternating a shot from the light and one from the floor, for {} workloads: {}.\n\n",
            self.configurations.len(),
            self.shooting_points,
            self.repetitions,
            self.workloads.len(),
            self.workloads
                .iter()
                .map(|(size, elements)| format!("{elements} elements (patch size {size} m)"))
                .collect::<Vec<_>>()
                .join(" and ")
        ));
        out.push_str("## Headline: hemicube time over dome time at equal error\n\n");
        out.push_str("A ratio above 1 means the dome is faster. Interpolated log-log between measured settings. \
            `dome` fills its item buffer as the paper does (every element projected, the 2D tree finds its cells); \
            `traced` fills the same buffer with one ray per cell through a BVH; the hemicube z-buffers every element.\n\n| RMS error |");
        for (_, elements) in &self.workloads {
            out.push_str(&format!(
                " dome s/shot ({elements} el.) | traced s/shot | hemicube s/shot | hemicube / dome | hemicube / traced |"
            ));
        }
        out.push_str("\n|---|");
        out.push_str(&"---|---|---|---|---|".repeat(self.workloads.len()));
        out.push('\n');
        let cell = |v: Option<f64>| v.map_or("out of range".to_string(), |s| format!("{s:.3e}"));
        for target in Self::TARGETS {
            out.push_str(&format!("| {:.2}% |", target * 100.0));
            for w in 0..self.workloads.len() {
                let ratio = |dome: &str| {
                    self.hemicube_over_dome(dome, target, w)
                        .map_or("—".to_string(), |r| format!("**{r:.2}×**"))
                };
                out.push_str(&format!(
                    " {} | {} | {} | {} | {} |",
                    cell(self.seconds_at_error("dome", target, w)),
                    cell(self.seconds_at_error("dome-traced", target, w)),
                    cell(self.seconds_at_error("hemicube", target, w)),
                    ratio("dome"),
                    ratio("dome-traced"),
                ));
            }
            out.push('\n');
        }
        out.push_str("\n## Every setting\n\n| method | setting | cells/pixels/rays per shot | RMS error | max error | sub-cell receiver error |");
        for (_, elements) in &self.workloads {
            out.push_str(&format!(" s/shot ({elements} el.) |"));
        }
        out.push_str("\n|---|---|---|---|---|---|");
        out.push_str(&"---|".repeat(self.workloads.len()));
        out.push('\n');
        for m in &self.measurements {
            out.push_str(&format!(
                "| {} | {} | {} | {:.3}% | {:.3}% | {:.1}% |",
                m.method,
                m.setting,
                m.resolution,
                m.rms_error * 100.0,
                m.max_error * 100.0,
                m.sub_resolution_error * 100.0
            ));
            for seconds in &m.shot_seconds {
                out.push_str(&format!(" {seconds:.3e} |"));
            }
            out.push('\n');
        }
        out.push_str("\n## Configurations\n\n| configuration | reference (same points) | Howell closed form (whole area) |\n|---|---|---|\n");
        for ((name, r), c) in self
            .configurations
            .iter()
            .zip(&self.references)
            .zip(&self.closed_forms)
        {
            out.push_str(&format!(
                "| {name} | {r:.6} | {} |\n",
                c.map_or("—".to_string(), |c| format!("{c:.6}"))
            ));
        }
        out
    }
}

/// Fonts tried for the plot's text, in order (plotters' `ab_glyph` backend needs one registered;
/// its `ttf` backend would need system fontconfig instead).
const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

impl SpeedVsError {
    /// Error against time, log-log, one curve per method, one panel per workload, as a PNG.
    pub fn plot(&self, path: &std::path::Path) -> Result<(), String> {
        use plotters::prelude::*;
        register_plot_font()?;
        let width = 640 * self.workloads.len() as u32;
        let root = BitMapBackend::new(path, (width, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((1, self.workloads.len()));
        let colours = [
            ("dome", RGBColor(200, 40, 40)),
            ("dome-traced", RGBColor(230, 150, 20)),
            ("hemicube", RGBColor(40, 80, 200)),
            ("raycast", RGBColor(60, 150, 60)),
        ];
        for (w, panel) in panels.iter().enumerate() {
            let (x_min, x_max, y_min, y_max) = self.measurements.iter().fold(
                (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64),
                |(a, b, c, d), m| {
                    (
                        a.min(m.shot_seconds[w]),
                        b.max(m.shot_seconds[w]),
                        c.min(m.rms_error),
                        d.max(m.rms_error),
                    )
                },
            );
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{} elements", self.workloads[w].1),
                    ("sans-serif", 22),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(
                    (x_min * 0.8..x_max * 1.25).log_scale(),
                    (y_min * 0.8..y_max * 1.25).log_scale(),
                )
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("seconds per shot")
                .y_desc("RMS relative error")
                .x_label_formatter(&|x| format!("{x:.0e}"))
                .y_label_formatter(&|y| format!("{:.2}%", y * 100.0))
                .draw()
                .map_err(|e| e.to_string())?;
            for (method, colour) in colours {
                let points: Vec<(f64, f64)> = self
                    .measurements
                    .iter()
                    .filter(|m| m.method == method)
                    .map(|m| (m.shot_seconds[w], m.rms_error))
                    .collect();
                chart
                    .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
                    .map_err(|e| e.to_string())?
                    .label(method)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(points.iter().map(|p| Circle::new(*p, 4, colour.filled())))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 16))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())
    }
}
