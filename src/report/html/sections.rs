//! The report's sections, each rendered from [`ReportData`] into an HTML fragment: the header
//! (provenance, warnings, solver), one section per camera and lidar, and the extrinsics table.

use std::collections::HashSet;

use super::bar_chart_svg::bar_chart_svg;
use super::coverage_svg::{coverage, coverage_svg};
use super::histogram_svg::{histogram_svg, summarize};
use super::markup::{escape, full, significant, slug, trimmed, value_and_sigma};
use super::overlay_svg::overlay_svg;
use super::report_data::{CameraReportData, ReportData};
use crate::report::calib_file::{
    CameraCalib, CameraKind, Extrinsic, LidarCalib, ResidualStats, distortion_names,
};
use crate::report::named_values::NamedValues;

/// What a section says when its data is not in the calib file (HTML).
pub const NEEDS_SOLVE_REPORT: &str = "not stored in the calib file: render the report with <code>rigcal solve --report</code> to include it";

/// The header: title, contents, provenance, warnings and the solver's summary.
pub fn header(data: &ReportData) -> String {
    let c = &data.calib;
    let p = &c.provenance;
    let mut h = format!(
        "<header id=\"header\">\n<h1>rigcal report — {}</h1>\n",
        escape(&c.rig)
    );
    h.push_str("<nav id=\"contents\">");
    let links = c
        .cameras
        .iter()
        .map(|cam| (format!("camera-{}", slug(&cam.name)), cam.name.clone()))
        .chain(
            c.lidars
                .iter()
                .map(|l| (format!("lidar-{}", slug(&l.name)), l.name.clone())),
        )
        .chain([
            ("extrinsics".to_string(), "extrinsics".to_string()),
            ("residual-statistics".to_string(), "residuals".to_string()),
        ]);
    for (id, text) in links {
        h.push_str(&format!("<a href=\"#{id}\">{}</a>", escape(&text)));
    }
    h.push_str("</nav>\n<table id=\"provenance\">\n");
    let mut row = |k: &str, v: String| {
        h.push_str(&format!("<tr><th>{k}</th><td>{v}</td></tr>\n"));
    };
    row("rig", escape(&c.rig));
    row(
        "reference sensor",
        format!("<code>{}</code>", escape(&c.reference)),
    );
    row(
        "calibrated by",
        format!("rigcal {}", escape(&p.rigcal_version)),
    );
    row(
        "report rendered by",
        format!("rigcal {}", env!("CARGO_PKG_VERSION")),
    );
    row(
        "rig file",
        format!(
            "<code>{}</code><br/>SHA-256 <code>{}</code>",
            escape(&p.rig_file),
            escape(&p.rig_sha256)
        ),
    );
    if p.truth {
        row(
            "kind",
            "<strong>simulator ground truth</strong> (not an estimate)".to_string(),
        );
    }
    h.push_str("</table>\n");
    if !p.inputs.is_empty() {
        h.push_str("<h3>Inputs</h3>\n<table id=\"inputs\">\n<tr><th>file</th><th>size</th><th>SHA-256</th></tr>\n");
        for f in &p.inputs {
            h.push_str(&format!(
                "<tr><td><code>{}</code></td><td class=\"num\">{} bytes</td><td><code>{}</code></td></tr>\n",
                escape(&f.path),
                f.bytes,
                escape(&f.sha256)
            ));
        }
        h.push_str("</table>\n");
    }
    if !p.captures.is_empty() {
        h.push_str("<h3>Captures</h3>\n<table id=\"captures\">\n<tr><th>capture</th><th>span used</th></tr>\n");
        for s in &p.captures {
            h.push_str(&format!(
                "<tr><td>{}</td><td class=\"num\">{} s – {} s</td></tr>\n",
                escape(&s.name),
                full(s.span_s[0]),
                full(s.span_s[1])
            ));
        }
        h.push_str("</table>\n");
    }
    if c.warnings.is_empty() {
        h.push_str("<div id=\"warnings\" class=\"ok\">No warnings.</div>\n");
    } else {
        h.push_str(&format!(
            "<div id=\"warnings\" class=\"warnings\">\n<h2>{} warning{}</h2>\n<ul>\n",
            c.warnings.len(),
            if c.warnings.len() == 1 { "" } else { "s" }
        ));
        for w in &c.warnings {
            h.push_str(&format!("<li>{}</li>\n", escape(w)));
        }
        h.push_str("</ul>\n</div>\n");
    }
    h.push_str("<h3>Solver</h3>\n");
    match &c.solver {
        Some(s) => h.push_str(&format!(
            "<table id=\"solver\">\n<tr><th>termination</th><td>{}</td></tr>\n<tr><th>iterations</th><td class=\"num\">{}</td></tr>\n<tr><th>initial cost</th><td class=\"num\">{}</td></tr>\n<tr><th>final cost</th><td class=\"num\">{}</td></tr>\n</table>\n",
            escape(&s.termination),
            s.iterations,
            significant(s.initial_cost, 6),
            significant(s.final_cost, 6)
        )),
        None => h.push_str("<p id=\"solver\" class=\"missing\">No solver summary in the calib file.</p>\n"),
    }
    // Residual data for sensors the calibration does not have is a pipeline bug worth showing.
    let known: HashSet<&str> = c
        .cameras
        .iter()
        .map(|x| x.name.as_str())
        .chain(c.lidars.iter().map(|x| x.name.as_str()))
        .collect();
    let unknown: Vec<&str> = data
        .cameras
        .iter()
        .map(|x| x.name.as_str())
        .chain(data.lidar_residuals_m.iter().map(|x| x.0.as_str()))
        .filter(|n| !known.contains(n))
        .collect();
    if !unknown.is_empty() {
        h.push_str(&format!(
            "<p class=\"warnings\">Residual data for sensors not in the calibration, not shown: {}</p>\n",
            escape(&unknown.join(", "))
        ));
    }
    h.push_str("</header>\n");
    h
}

/// The section of one camera: parameters ± σ, uncertainty bars, residual statistics and
/// histogram, image coverage, and the reprojection overlay.
pub fn camera_section(cam: &CameraCalib, data: &ReportData) -> String {
    let id = format!("camera-{}", slug(&cam.name));
    let kind = match cam.kind {
        CameraKind::Event => "event camera",
        CameraKind::Frame => "frame camera",
    };
    let mut s = format!(
        "<section id=\"{id}\" class=\"camera\">\n<h2>Camera <code>{}</code></h2>\n<p>{kind}, model <code>{}</code>, {} × {} px{}</p>\n",
        escape(&cam.name),
        escape(&cam.model),
        cam.resolution[0],
        cam.resolution[1],
        cam.topic
            .as_ref()
            .map(|t| format!(", topic <code>{}</code>", escape(t)))
            .unwrap_or_default()
    );
    s.push_str(&format!(
        "<h3>Parameters</h3>\n<table id=\"{id}-parameters\">\n<tr><th>parameter</th><th>value</th><th>σ</th><th>unit</th><th>σ / |value|</th></tr>\n"
    ));
    parameter_rows(&mut s, &cam.intrinsics, cam.intrinsics_sigma.as_ref(), "px");
    parameter_rows(&mut s, &cam.distortion, cam.distortion_sigma.as_ref(), "—");
    if cam.distortion.is_empty() && distortion_names(&cam.model) == Some(&[]) {
        s.push_str("<tr><td colspan=\"5\">no distortion (pinhole-none)</td></tr>\n");
    }
    s.push_str("</table>\n");

    s.push_str(&format!(
        "<h3>Uncertainty</h3>\n<div class=\"figures\" id=\"{id}-uncertainty\">\n"
    ));
    let bars = |values: &NamedValues, sigma: Option<&NamedValues>| -> Vec<(String, f64)> {
        sigma
            .map(|sg| {
                values
                    .names()
                    .map(|n| (n.to_string(), sg.get(n).unwrap_or(f64::NAN)))
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut any = false;
    for (title, unit, b) in [
        (
            "σ of the intrinsics",
            "px",
            bars(&cam.intrinsics, cam.intrinsics_sigma.as_ref()),
        ),
        (
            "σ of the distortion coefficients",
            "unitless",
            bars(&cam.distortion, cam.distortion_sigma.as_ref()),
        ),
    ] {
        if let Some(svg) = bar_chart_svg(title, unit, &b) {
            s.push_str(&format!("<figure>{svg}</figure>\n"));
            any = true;
        }
    }
    any |= extrinsic_bars(&mut s, &cam.extrinsic, &data.calib.reference, &cam.name);
    if !any {
        s.push_str("<p class=\"missing\">No σ in the calib file (fixed or true values).</p>\n");
    }
    s.push_str("</div>\n");

    let rd: Option<&CameraReportData> = data.cameras.iter().find(|c| c.name == cam.name);
    s.push_str(&format!(
        "<h3>Residuals</h3>\n<div id=\"{id}-residuals\">\n"
    ));
    residual_stats_table(&mut s, &data.calib.residuals, &cam.name);
    match rd.map(|r| r.line_residuals_px.as_slice()) {
        Some(v) if !v.is_empty() => histogram_figure(
            &mut s,
            v,
            "px",
            "RMS reprojection residual per line",
            "lines",
        ),
        _ => s.push_str(&format!(
            "<p class=\"missing\">Residual histogram: {NEEDS_SOLVE_REPORT}.</p>\n"
        )),
    }
    s.push_str("</div>\n");

    s.push_str(&format!(
        "<h3>Image coverage</h3>\n<div id=\"{id}-coverage\">\n"
    ));
    match rd {
        Some(r) if !r.observed_segments.is_empty() => {
            let [w, h] = r.resolution;
            let cov = coverage(w, h, &r.observed_segments);
            s.push_str(&format!(
                "<figure>{}<figcaption>{} observed line segments{}; they cross {} % of the {} × {} grid cells (shaded).{}</figcaption></figure>\n",
                coverage_svg(w, h, &r.observed_segments, &format!("image coverage of {}", cam.name)),
                cov.segments,
                if cov.non_finite > 0 { format!(" ({} with non-finite end points left out)", cov.non_finite) } else { String::new() },
                significant(100.0 * cov.fraction(), 3),
                cov.grid[0],
                cov.grid[1],
                if r.resolution != cam.resolution {
                    format!(" Note: the residual data is for {w} × {h} px, the calibration for {} × {} px.", cam.resolution[0], cam.resolution[1])
                } else {
                    String::new()
                }
            ));
        }
        _ => s.push_str(&format!(
            "<p class=\"missing\">Coverage of the observed lines: {NEEDS_SOLVE_REPORT}.</p>\n"
        )),
    }
    s.push_str("</div>\n");

    s.push_str(&format!(
        "<h3>Reprojection overlay</h3>\n<div id=\"{id}-overlay\">\n"
    ));
    match rd.and_then(|r| r.overlay.as_ref()) {
        Some(o) => match overlay_svg(o, &format!("reprojection overlay of {}", cam.name)) {
            Ok(svg) => s.push_str(&format!(
                "<figure>{svg}<figcaption>Accumulated events (log scale, white = most), <span class=\"legend-lines\">target lines</span> projected with the calibration ({} segments), <span class=\"legend-lidar\">lidar points</span> projected into the image ({} points).</figcaption></figure>\n",
                o.projected_lines.len(),
                o.lidar_points_px.len()
            )),
            Err(e) => s.push_str(&format!(
                "<p class=\"warnings\">Overlay not drawn: {}</p>\n",
                escape(&e.to_string())
            )),
        },
        None => s.push_str(&format!(
            "<p class=\"missing\">Event map with projected target lines and lidar points: {NEEDS_SOLVE_REPORT}.</p>\n"
        )),
    }
    s.push_str("</div>\n</section>\n");
    s
}

/// The section of one lidar: extrinsic ± σ, uncertainty bars, residual statistics and
/// histogram.
pub fn lidar_section(lidar: &LidarCalib, data: &ReportData) -> String {
    let id = format!("lidar-{}", slug(&lidar.name));
    let mut s = format!(
        "<section id=\"{id}\" class=\"lidar\">\n<h2>Lidar <code>{}</code></h2>\n",
        escape(&lidar.name)
    );
    if let Some(t) = &lidar.topic {
        s.push_str(&format!("<p>topic <code>{}</code></p>\n", escape(t)));
    }
    s.push_str(&format!(
        "<h3>Extrinsic <code>T_{}_{}</code></h3>\n",
        escape(&data.calib.reference),
        escape(&lidar.name)
    ));
    extrinsics_table(
        &mut s,
        &format!("{id}-extrinsic"),
        [(lidar.name.as_str(), "lidar", &lidar.extrinsic)].into_iter(),
    );
    s.push_str(&format!(
        "<div class=\"figures\" id=\"{id}-uncertainty\">\n"
    ));
    if !extrinsic_bars(&mut s, &lidar.extrinsic, &data.calib.reference, &lidar.name) {
        s.push_str("<p class=\"missing\">No σ in the calib file (a fixed or true value).</p>\n");
    }
    s.push_str("</div>\n");
    s.push_str(&format!(
        "<h3>Residuals</h3>\n<div id=\"{id}-residuals\">\n"
    ));
    residual_stats_table(&mut s, &data.calib.residuals, &lidar.name);
    match data
        .lidar_residuals_m
        .iter()
        .find(|(n, _)| *n == lidar.name)
        .map(|(_, v)| v.as_slice())
    {
        Some(v) if !v.is_empty() => histogram_figure(&mut s, v, "m", "lidar residual", "residuals"),
        _ => s.push_str(&format!(
            "<p class=\"missing\">Residual histogram: {NEEDS_SOLVE_REPORT}.</p>\n"
        )),
    }
    s.push_str("</div>\n</section>\n");
    s
}

/// Every extrinsic `T_reference_sensor` in one table, and each stereo pair's relative pose.
pub fn extrinsics_section(data: &ReportData) -> String {
    let c = &data.calib;
    let mut s = format!(
        "<section id=\"extrinsics\">\n<h2>Extrinsics <code>T_{}_sensor</code></h2>\n<p><code>p_{} = T_{}_sensor · p_sensor</code>; roll, pitch, yaw are ROS fixed axes (<code>R = Rz(yaw)·Ry(pitch)·Rx(roll)</code>); rotation σ are about the sensor's own axes.</p>\n",
        escape(&c.reference),
        escape(&c.reference),
        escape(&c.reference)
    );
    extrinsics_table(
        &mut s,
        "extrinsics-table",
        c.cameras
            .iter()
            .map(|x| (x.name.as_str(), "camera", &x.extrinsic))
            .chain(
                c.lidars
                    .iter()
                    .map(|x| (x.name.as_str(), "lidar", &x.extrinsic)),
            ),
    );
    if !c.stereo.is_empty() {
        s.push_str("<h3>Stereo pairs</h3>\n<table id=\"stereo\">\n<tr><th>left</th><th>right</th><th>baseline</th><th>relative rotation</th></tr>\n");
        for pair in &c.stereo {
            let rel = c
                .extrinsic(&pair.left)
                .and_then(|l| l.pose())
                .zip(c.extrinsic(&pair.right).and_then(|r| r.pose()))
                .map(|(l, r)| l.inverse().compose(&r));
            let (baseline, angle) = match rel {
                Some(t) => (
                    format!("{} mm", significant(1e3 * t.translation().norm(), 6)),
                    format!(
                        "{}°",
                        significant(t.rotation().log().norm().to_degrees(), 4)
                    ),
                ),
                None => ("n/a".to_string(), "n/a".to_string()),
            };
            s.push_str(&format!(
                "<tr><td><code>{}</code></td><td><code>{}</code></td><td class=\"num\">{baseline}</td><td class=\"num\">{angle}</td></tr>\n",
                escape(&pair.left),
                escape(&pair.right)
            ));
        }
        s.push_str("</table>\n");
    }
    s.push_str("</section>\n");
    s
}

/// Every residual statistic of the calib file, per sensor and factor.
pub fn residual_statistics_section(data: &ReportData) -> String {
    let mut s =
        String::from("<section id=\"residual-statistics\">\n<h2>Residual statistics</h2>\n");
    if data.calib.residuals.is_empty() {
        s.push_str("<p class=\"missing\">No residual statistics in the calib file.</p>\n");
    } else {
        stats_table(&mut s, data.calib.residuals.iter(), true);
    }
    s.push_str("</section>\n");
    s
}

fn parameter_rows(s: &mut String, values: &NamedValues, sigma: Option<&NamedValues>, unit: &str) {
    for (name, v) in &values.0 {
        let sg = sigma.and_then(|x| x.get(name));
        let (value, sigma_text, relative) = match sg {
            Some(sg) => {
                let (a, b) = value_and_sigma(*v, sg);
                let rel = if *v != 0.0 && sg.is_finite() {
                    format!("{} %", significant(100.0 * sg / v.abs(), 2))
                } else {
                    "—".to_string()
                };
                (a, b, rel)
            }
            None => (full(*v), "—".to_string(), "—".to_string()),
        };
        s.push_str(&format!(
            "<tr><td><code>{}</code></td><td class=\"num\">{value}</td><td class=\"num\">{sigma_text}</td><td>{unit}</td><td class=\"num\">{relative}</td></tr>\n",
            escape(name)
        ));
    }
}

fn extrinsic_bars(s: &mut String, e: &Extrinsic, reference: &str, sensor: &str) -> bool {
    let mut any = false;
    let t = format!("T_{reference}_{sensor}");
    if let Some(sx) = e.sigma_xyz_m {
        let b: Vec<(String, f64)> = ["x", "y", "z"]
            .iter()
            .zip(sx)
            .map(|(n, v)| (n.to_string(), 1e3 * v))
            .collect();
        if let Some(svg) = bar_chart_svg(&format!("σ of the translation of {t}"), "mm", &b) {
            s.push_str(&format!("<figure>{svg}</figure>\n"));
            any = true;
        }
    }
    if let Some(sr) = e.sigma_rot_deg {
        let b: Vec<(String, f64)> = ["about x", "about y", "about z"]
            .iter()
            .zip(sr)
            .map(|(n, v)| (n.to_string(), v))
            .collect();
        if let Some(svg) = bar_chart_svg(&format!("σ of the rotation of {t}"), "deg", &b) {
            s.push_str(&format!("<figure>{svg}</figure>\n"));
            any = true;
        }
    }
    any
}

fn extrinsics_table<'a>(
    s: &mut String,
    id: &str,
    rows: impl Iterator<Item = (&'a str, &'a str, &'a Extrinsic)>,
) {
    s.push_str(&format!(
        "<div class=\"scroll\"><table id=\"{id}\">\n<tr><th>sensor</th><th>kind</th><th>x (m)</th><th>y (m)</th><th>z (m)</th><th>roll (deg)</th><th>pitch (deg)</th><th>yaw (deg)</th><th>σ rotation x, y, z (deg)</th><th>quaternion x, y, z, w</th></tr>\n"
    ));
    for (name, kind, e) in rows {
        s.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{kind}</td>",
            escape(name)
        ));
        for (i, v) in e.xyz_m.iter().enumerate() {
            let cell = match e.sigma_xyz_m {
                Some(sg) => {
                    let (a, b) = value_and_sigma(*v, sg[i]);
                    format!("{a} ± {b}")
                }
                None => full(*v),
            };
            s.push_str(&format!("<td class=\"num\">{cell}</td>"));
        }
        for v in e.rpy_deg {
            s.push_str(&format!("<td class=\"num\">{}</td>", trimmed(v, 7)));
        }
        let sr = match e.sigma_rot_deg {
            Some(sr) => sr.map(|v| significant(v, 2)).join(", "),
            None => "—".to_string(),
        };
        s.push_str(&format!(
            "<td class=\"num wrap\">{sr}</td><td class=\"num wrap\">{}</td></tr>\n",
            e.quaternion_xyzw.map(|v| trimmed(v, 7)).join(", ")
        ));
    }
    s.push_str("</table></div>\n");
}

fn residual_stats_table(s: &mut String, stats: &[ResidualStats], sensor: &str) {
    let mine: Vec<&ResidualStats> = stats.iter().filter(|r| r.sensor == sensor).collect();
    if mine.is_empty() {
        s.push_str(
            "<p class=\"missing\">No residual statistics for this sensor in the calib file.</p>\n",
        );
    } else {
        stats_table(s, mine.into_iter(), false);
    }
}

fn stats_table<'a>(
    s: &mut String,
    rows: impl Iterator<Item = &'a ResidualStats>,
    with_sensor: bool,
) {
    s.push_str("<table class=\"residuals\">\n<tr>");
    if with_sensor {
        s.push_str("<th>sensor</th>");
    }
    s.push_str("<th>factor</th><th>residuals</th><th>RMS</th><th>median |r|</th><th>max |r|</th><th>outliers</th></tr>\n");
    for r in rows {
        s.push_str("<tr>");
        if with_sensor {
            s.push_str(&format!("<td><code>{}</code></td>", escape(&r.sensor)));
        }
        let u = escape(&r.unit);
        s.push_str(&format!(
            "<td>{}</td><td class=\"num\">{}</td><td class=\"num\">{} {u}</td><td class=\"num\">{} {u}</td><td class=\"num\">{} {u}</td><td class=\"num\">{}</td></tr>\n",
            escape(&r.factor),
            r.count,
            significant(r.rms, 4),
            significant(r.median_abs, 4),
            significant(r.max_abs, 4),
            r.outliers
        ));
    }
    s.push_str("</table>\n");
}

fn histogram_figure(s: &mut String, values: &[f64], unit: &str, label: &str, what: &str) {
    if let (Some(svg), Some(sum)) = (histogram_svg(values, unit, label), summarize(values)) {
        s.push_str(&format!(
            "<figure>{svg}<figcaption>{} {what}: RMS {} {unit}, median {} {unit}, range {} to {} {unit}{}.</figcaption></figure>\n",
            sum.count,
            significant(sum.rms, 3),
            significant(sum.median, 3),
            significant(sum.min, 3),
            significant(sum.max, 3),
            if sum.non_finite > 0 {
                format!("; {} non-finite values left out", sum.non_finite)
            } else {
                String::new()
            }
        ));
    } else {
        s.push_str("<p class=\"warnings\">Every residual is non-finite: nothing to plot.</p>\n");
    }
}
