//! Per-sensor checks: camera resolution, model parameters named by `fixed` and `guess`,
//! principal point inside the image, line-detection options, lidar ranges.

use super::*;

pub(super) fn check_camera(c: &mut Checker<'_>, rig: &RigFile, cam: &dyn CameraConfig) {
    let name = cam.name().as_str();
    let res = cam.resolution();
    if res[0] == 0 || res[1] == 0 {
        c.at(
            res,
            format!(
                "camera `{name}`: resolution must be positive, found {}",
                fmt_arr(&**res)
            ),
        )
        .hint("resolution is `[width, height]` in pixels");
    }
    let model: CameraModel = **cam.model();
    let params = model.parameters();
    let mut fixed_seen: HashMap<&str, &Spanned<String>> = HashMap::new();
    let guess = cam.guess();
    for f in cam.fixed() {
        let p = f.as_str();
        if !model.has_parameter(p) {
            let msg = match nearest(p, params.iter().copied()) {
                Some(best) if best != p => format!(
                    "camera `{name}`: `{p}` is not a parameter of `{}`, did you mean `{best}`?",
                    model.key()
                ),
                _ => format!(
                    "camera `{name}`: `{p}` is not a parameter of `{}`",
                    model.key()
                ),
            };
            let others = models_with(p);
            let help = if others.is_empty() {
                format!("`{}` has {}", model.key(), one_of(params))
            } else {
                format!(
                    "`{}` has {}; `{p}` belongs to {}",
                    model.key(),
                    one_of(params),
                    one_of(&others)
                )
            };
            c.at(f, msg).hint(help);
            continue;
        }
        if let Some(first) = fixed_seen.get(p) {
            let span = first.span();
            c.at(
                f,
                format!("camera `{name}`: `{p}` is listed twice in `fixed`"),
            )
            .also(span, "first listed here");
            continue;
        }
        fixed_seen.insert(p, f);
        let guessed = guess.is_some_and(|g| g.intrinsic_entries().iter().any(|(n, _)| *n == p));
        if (p == "fx" || p == "fy") && !guessed {
            c.at(f, format!("camera `{name}`: fixed `{p}` needs a guess"))
                .hint(format!(
                    "a fixed parameter is held at its guess; add `guess = {{ {p} = … }}` (cx, cy default to the image centre, distortion to zero)"
                ));
        }
    }
    if let Some(g) = guess {
        for (p, v) in g.intrinsic_entries() {
            if !model.has_parameter(p) {
                c.at(
                    v,
                    format!(
                        "camera `{name}`: guess of `{p}`, which `{}` does not have",
                        model.key()
                    ),
                )
                .hint(format!(
                    "`{}` has {}; `{p}` belongs to {}",
                    model.key(),
                    one_of(params),
                    one_of(&models_with(p))
                ));
                continue;
            }
            if !v.is_finite() {
                c.at(
                    v,
                    format!("camera `{name}`: guess of `{p}` must be a finite number"),
                );
                continue;
            }
            if (p == "fx" || p == "fy") && **v <= 0.0 {
                c.at(
                    v,
                    format!(
                        "camera `{name}`: focal length guess `{p}` must be positive, found {}",
                        **v
                    ),
                );
            }
        }
        for (p, v, axis) in [("cx", &g.cx, 0usize), ("cy", &g.cy, 1usize)] {
            if let Some(v) = v {
                let size = res[axis] as f64;
                if size > 0.0 && v.is_finite() && !(-0.5..=size - 0.5).contains(&**v) {
                    c.at(
                        v,
                        format!(
                            "camera `{name}`: principal point guess `{p}` = {} is outside the image (0 to {})",
                            **v,
                            size - 1.0
                        ),
                    )
                    .hint("pixels follow OpenCV: the centre of the top-left pixel is (0, 0)");
                }
            }
        }
        c.finite3(&g.xyz_m, &format!("camera `{name}`: guess xyz_m"));
        c.finite3(&g.rpy_deg, &format!("camera `{name}`: guess rpy_deg"));
        if g.extrinsic().is_some() && rig.reference_name() == Some(name) {
            let span = g.xyz_m.as_ref().or(g.rpy_deg.as_ref()).map(|v| v.span());
            c.error(
                span,
                format!("camera `{name}` is the reference sensor and has no extrinsic to guess"),
            )
            .hint("extrinsics are relative to the reference; remove `xyz_m`/`rpy_deg` here");
        }
    }
}

pub(super) fn check_lidar(c: &mut Checker<'_>, rig: &RigFile, lidar: &crate::config::lidar::Lidar) {
    let name = lidar.name.as_str();
    if let Some(v) = &lidar.min_range_m {
        c.non_negative(v, &format!("lidar `{name}`: min_range_m"));
    }
    if let Some(v) = &lidar.max_range_m {
        c.positive(v, &format!("lidar `{name}`: max_range_m"));
        if lidar.max_range_m() <= lidar.min_range_m() && **v > 0.0 {
            let d = c.at(
                v,
                format!(
                    "lidar `{name}`: max_range_m ({}) must be greater than min_range_m ({})",
                    lidar.max_range_m(),
                    lidar.min_range_m()
                ),
            );
            if let Some(min) = &lidar.min_range_m {
                d.related.push(crate::config::diagnostic::Related {
                    span: min.span(),
                    message: "min_range_m set here".into(),
                });
            }
        }
    }
    if let Some(f) = &lidar.intensity_field
        && f.trim().is_empty()
    {
        c.at(f, format!("lidar `{name}`: intensity_field is empty"));
    }
    if let Some(g) = &lidar.guess {
        c.finite3(&g.xyz_m, &format!("lidar `{name}`: guess xyz_m"));
        c.finite3(&g.rpy_deg, &format!("lidar `{name}`: guess rpy_deg"));
        if rig.reference_name() == Some(name) && (g.xyz_m.is_some() || g.rpy_deg.is_some()) {
            c.at(
                g,
                format!("lidar `{name}` is the reference sensor and has no extrinsic to guess"),
            )
            .hint("extrinsics are relative to the reference; remove this guess");
        }
    }
}

/// Line-detection options: positive lengths and scales, enough neighbours, a stride ≥ 1.
pub(super) fn check_line_detection(c: &mut Checker<'_>, rig: &RigFile) {
    for cam in &rig.event_camera {
        let ld = &cam.line_detection;
        for (key, v) in ld.positive_entries() {
            c.positive(
                v,
                &format!("camera `{}`: line_detection.{key}", cam.name.as_str()),
            );
        }
        if let Some(k) = &ld.k_neighbours
            && !(3..=128).contains(&**k)
        {
            c.at(
                k,
                format!(
                    "camera `{}`: line_detection.k_neighbours must be between 3 and 128, found {}",
                    cam.name.as_str(),
                    **k
                ),
            )
            .hint("a plane normal needs 3 or more neighbours; the default is 16");
        }
        if let (Some(d), Some(m)) = (&ld.drop_late_runs, &ld.run_middles)
            && **d
            && **m
        {
            c.at(
                m,
                format!(
                    "camera `{}`: line_detection.run_middles and drop_late_runs are both on; \
                     they are two ways of choosing a run's events",
                    cam.name.as_str()
                ),
            )
            .hint("keep one: run_middles for a target's many edges, drop_late_runs for a single edge swept back and forth");
        }
    }
    for cam in &rig.frame_camera {
        let ld = &cam.line_detection;
        if let Some(v) = &ld.min_length_px {
            c.positive(
                v,
                &format!(
                    "camera `{}`: line_detection.min_length_px",
                    cam.name.as_str()
                ),
            );
        }
        if let Some(s) = &ld.stride
            && **s == 0
        {
            c.at(
                s,
                format!(
                    "camera `{}`: line_detection.stride must be at least 1, found 0",
                    cam.name.as_str()
                ),
            );
        }
    }
}
