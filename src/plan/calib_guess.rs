//! `guess_from = "car-07.calib.toml"`: a calib file written by an earlier `rigcal solve` as
//! the initial guess of this one, so that a fleet's calib files evolve in git (each solve
//! starts from the last estimate instead of the rig file's rough numbers).
//!
//! For every sensor the calib file contains, its intrinsics, distortion coefficients and
//! extrinsic `T_reference_sensor` replace the rig file's own `guess` of that sensor (whole
//! sensor, not key by key: a calib file is one consistent estimate); sensors it does not
//! contain keep theirs. `fixed = […]` then holds parameters at the calib file's values.
//!
//! The calib file must describe this rig: the same reference sensor, and every sensor it
//! names present in the rig with the same kind, camera model and resolution. Anything else is
//! an error that names both files, with line and column in each.
//!
//! This is plan-level: [`Plan::load`] reads the one file named by the rig and rewrites the
//! guesses of [`Plan::new`]; nothing later needs to know where a guess came from.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::Plan;
use crate::config::{LoadedRig, SensorKind, SourceMap};
use crate::report::calib_file::{CalibError, CalibFile, line_column};

/// Largest calib file `guess_from` reads (a real one is a few kB).
pub const MAX_CALIB_FILE_BYTES: u64 = 16 << 20;

/// Why `guess_from` could not be applied: the place in the rig file (the `guess_from`
/// value), the calib file and, when the problem has one, the place in it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct GuessFromError {
    /// The rig file, as given.
    pub rig_file: PathBuf,
    /// Line of the `guess_from` value in the rig file, from 1.
    pub rig_line: usize,
    /// Column of the `guess_from` value in the rig file, from 1.
    pub rig_column: usize,
    /// The calib file, resolved against the rig file's folder.
    pub calib_file: PathBuf,
    /// `(line, column)` in the calib file, from 1, when the problem has a place there.
    pub calib_place: Option<(usize, usize)>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for GuessFromError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: guess_from: ",
            self.rig_file.display(),
            self.rig_line,
            self.rig_column
        )?;
        match self.calib_place {
            Some((l, c)) => write!(f, "{}:{l}:{c}: ", self.calib_file.display())?,
            None => write!(f, "{}: ", self.calib_file.display())?,
        }
        f.write_str(&self.message)
    }
}

/// The names of a calib file with their byte spans (a second, lenient parse of a file that
/// [`CalibFile::from_toml_str`] already accepted), so errors can point at them.
#[derive(Deserialize)]
struct SpannedNames {
    reference: toml::Spanned<String>,
    #[serde(default)]
    camera: Vec<SpannedName>,
    #[serde(default)]
    lidar: Vec<SpannedName>,
}

#[derive(Deserialize)]
struct SpannedName {
    name: toml::Spanned<String>,
}

impl Plan {
    /// The plan of a validated rig file with its `guess_from` calib file applied (see the
    /// module documentation); without `guess_from` it is [`Plan::new`]. Reads that one file.
    pub fn load(loaded: &LoadedRig) -> Result<Plan, GuessFromError> {
        let mut plan = Plan::new(loaded);
        let Some(rel) = &loaded.rig.guess_from else {
            return Ok(plan);
        };
        let at = SourceMap::new(&loaded.text).line_col(rel.span().start);
        let calib_path = loaded.resolve(rel.as_str());
        let fail = |place: Option<(usize, usize)>, message: String| GuessFromError {
            rig_file: loaded.path.clone(),
            rig_line: at.line,
            rig_column: at.column,
            calib_file: calib_path.clone(),
            calib_place: place,
            message,
        };
        let text = read_bounded(&calib_path).map_err(|m| fail(None, m))?;
        let shown = calib_path.display().to_string();
        let calib = CalibFile::from_toml_str(&text, &shown).map_err(|e| match e {
            CalibError::Parse {
                line,
                column,
                message,
                ..
            } => fail(Some((line, column)), message),
            CalibError::Invalid { message, .. } => fail(None, message),
            other => fail(None, other.to_string()),
        })?;
        let names: SpannedNames = toml::from_str(&text)
            .map_err(|e| fail(None, format!("cannot locate the sensor names: {e}")))?;
        let place = |span: std::ops::Range<usize>| Some(line_column(&text, span.start));
        plan.apply_calib_guess(loaded, &calib, &names, &place)
            .map_err(|(p, m)| fail(p, m))?;
        plan.guess_from = Some(rel.as_str().to_string());
        Ok(plan)
    }

    /// Rewrites the guesses from `calib`; an error is `(place in the calib file, message)`.
    fn apply_calib_guess(
        &mut self,
        loaded: &LoadedRig,
        calib: &CalibFile,
        names: &SpannedNames,
        place: &dyn Fn(std::ops::Range<usize>) -> Option<(usize, usize)>,
    ) -> Result<(), (Option<(usize, usize)>, String)> {
        let rig_path = loaded.path.display();
        if calib.reference != self.reference {
            return Err((
                place(names.reference.span()),
                format!(
                    "the calib file's reference is `{}`, but the rig file {rig_path} has \
                     reference `{}`: its extrinsics are relative to another sensor",
                    calib.reference, self.reference
                ),
            ));
        }
        let rig_sensors = || {
            loaded
                .rig
                .sensors()
                .iter()
                .map(|s| s.name.as_str().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        for (cc, spanned) in calib.cameras.iter().zip(&names.camera) {
            let at = place(spanned.name.span());
            match loaded.rig.sensor_kind(&cc.name) {
                None => {
                    return Err((
                        at,
                        format!(
                            "camera `{}` is not in the rig file {rig_path} (its sensors: {})",
                            cc.name,
                            rig_sensors()
                        ),
                    ));
                }
                Some(SensorKind::Lidar) => {
                    return Err((
                        at,
                        format!(
                            "`{}` is a camera here but a lidar in the rig file {rig_path}",
                            cc.name
                        ),
                    ));
                }
                Some(_) => {}
            }
            // A camera the plan could not take (its problem is already listed) keeps nothing.
            let Some(cam) = self.cameras.iter_mut().find(|c| c.name == cc.name) else {
                continue;
            };
            if cc.model != cam.model.kalibr_name() {
                return Err((
                    at,
                    format!(
                        "camera `{}` has model `{}` here but `{}` in the rig file {rig_path}",
                        cc.name,
                        cc.model,
                        cam.model.kalibr_name()
                    ),
                ));
            }
            if cc.resolution != cam.resolution {
                return Err((
                    at,
                    format!(
                        "camera `{}` has resolution {:?} here but {:?} in the rig file {rig_path}",
                        cc.name, cc.resolution, cam.resolution
                    ),
                ));
            }
            let mut guess = Vec::with_capacity(cam.parameters.len());
            for p in &cam.parameters {
                let v = cc.intrinsics.get(p).or_else(|| cc.distortion.get(p));
                let Some(v) = v else {
                    return Err((at, format!("camera `{}` has no value for `{p}`", cc.name)));
                };
                guess.push(Some(v));
            }
            cam.guess = guess;
            if !cam.is_reference {
                cam.extrinsic_guess = Some(xyz_rpy(&cc.extrinsic, &cc.name).map_err(|m| (at, m))?);
            }
        }
        for (lc, spanned) in calib.lidars.iter().zip(&names.lidar) {
            let at = place(spanned.name.span());
            match loaded.rig.sensor_kind(&lc.name) {
                None => {
                    return Err((
                        at,
                        format!(
                            "lidar `{}` is not in the rig file {rig_path} (its sensors: {})",
                            lc.name,
                            rig_sensors()
                        ),
                    ));
                }
                Some(SensorKind::Lidar) => {}
                Some(kind) => {
                    return Err((
                        at,
                        format!(
                            "`{}` is a lidar here but an {} in the rig file {rig_path}",
                            lc.name,
                            kind.key()
                        ),
                    ));
                }
            }
            if let Some(l) = self.lidars.iter_mut().find(|l| l.name == lc.name)
                && !l.is_reference
            {
                l.extrinsic_guess = Some(xyz_rpy(&lc.extrinsic, &lc.name).map_err(|m| (at, m))?);
            }
        }
        Ok(())
    }
}

/// `(xyz_m, rpy_deg)` of an extrinsic, from its quaternion (the authoritative rotation).
fn xyz_rpy(
    e: &crate::report::calib_file::Extrinsic,
    name: &str,
) -> Result<([f64; 3], [f64; 3]), String> {
    let pose = e
        .pose()
        .ok_or_else(|| format!("sensor `{name}`: quaternion_xyzw is not a rotation"))?;
    let t = pose.translation();
    Ok(([t.x, t.y, t.z], pose.rotation().to_rpy_deg()))
}

/// The file's text, refusing files over [`MAX_CALIB_FILE_BYTES`] and non-UTF-8 bytes.
fn read_bounded(path: &Path) -> Result<String, String> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read: {e}"))?;
    let mut bytes = Vec::new();
    file.take(MAX_CALIB_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() as u64 > MAX_CALIB_FILE_BYTES {
        return Err(format!(
            "larger than {MAX_CALIB_FILE_BYTES} bytes: not a calib file"
        ));
    }
    String::from_utf8(bytes)
        .map_err(|e| format!("not UTF-8 (byte {})", e.utf8_error().valid_up_to()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::SE3;

    const DEMO: &str = include_str!("../../rigs/demo-stereo-evk4-os1.toml");

    /// The demo rig with `guess_from = "prev.calib.toml"`, written with `calib` into a fresh
    /// folder; returns the folder (kept alive by the caller) and the loaded rig.
    fn rig_with(calib_text: &str) -> (tempfile::TempDir, LoadedRig) {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let text = DEMO.replacen(
            "reference = \"os1\"",
            "reference = \"os1\"\nguess_from = \"prev.calib.toml\"",
            1,
        );
        assert!(
            text.contains("guess_from"),
            "the demo rig's reference line moved"
        );
        std::fs::write(dir.path().join("prev.calib.toml"), calib_text).expect("write calib");
        let path = dir.path().join("car.toml");
        let loaded = crate::config::load_str(&path, &text).expect("a valid rig");
        (dir, loaded)
    }

    /// A calib file of the demo rig's left camera only (reference `os1`).
    fn left_only() -> CalibFile {
        let mut c = crate::testing::sample_calib::sample();
        c.reference = "os1".into();
        c.cameras.retain(|c| c.name == "evk4_left");
        c.stereo.clear();
        c.cameras[0].extrinsic = crate::report::calib_file::Extrinsic::from_pose(
            &SE3::from_xyz_rpy_deg([0.0512, 0.0607, -0.0991], [-90.3, 0.2, -89.6]),
            None,
        );
        c
    }

    #[test]
    fn a_calib_file_gives_exactly_its_values_as_guesses_and_other_sensors_keep_theirs() {
        let text = left_only().to_toml_string().expect("finite");
        let (dir, loaded) = rig_with(&text);
        let plan = Plan::load(&loaded).expect("guess_from applies");
        assert_eq!(plan.guess_from.as_deref(), Some("prev.calib.toml"));
        // The values as written in the file (rounded), not the in-memory ones.
        let written = CalibFile::read(&dir.path().join("prev.calib.toml")).expect("readable");
        let cc = &written.cameras[0];
        let left = &plan.cameras[0];
        assert_eq!(left.name, "evk4_left");
        let expected: Vec<Option<f64>> = left
            .parameters
            .iter()
            .map(|p| cc.intrinsics.get(p).or_else(|| cc.distortion.get(p)))
            .collect();
        assert_eq!(left.guess, expected);
        assert_eq!(left.guess[0], Some(cc.intrinsics.get("fx").expect("fx")));
        assert_eq!(left.guess[4], Some(cc.distortion.get("k1").expect("k1")));
        let pose = plan.guessed_pose("evk4_left").expect("extrinsic guess");
        let truth = cc.extrinsic.pose().expect("a rotation");
        let d = pose.inverse().compose(&truth).log();
        assert!(d.norm() < 1e-12, "extrinsic guess differs by {d}");
        // Not in the calib file: the rig file's own guess, untouched by the load.
        let plain = Plan::new(&loaded);
        assert_eq!(plan.cameras[1], plain.cameras[1]);
        assert_eq!(plan.cameras[1].guess[0], Some(1600.0));
        assert_eq!(plan.lidars, plain.lidars);
        assert_ne!(plan.cameras[0], plain.cameras[0]);
        assert!(plan.to_text().contains("guesses from: prev.calib.toml"));
    }

    #[test]
    fn a_calib_file_of_another_reference_is_an_error_at_its_reference() {
        let mut c = left_only();
        c.reference = "evk4_left".into();
        let text = c.to_toml_string().expect("finite");
        let (_dir, loaded) = rig_with(&text);
        let e = Plan::load(&loaded).expect_err("reference differs");
        let line = text
            .lines()
            .position(|l| l.starts_with("reference = "))
            .expect("a reference line")
            + 1;
        assert_eq!(e.calib_place, Some((line, 13)), "{e}");
        assert!(
            e.message.contains("`evk4_left`") && e.message.contains("`os1`"),
            "{e}"
        );
        assert_eq!((e.rig_line, e.rig_column), (16, 14), "{e}");
        let shown = e.to_string();
        assert!(shown.contains("car.toml:16:14: guess_from: "), "{shown}");
        assert!(
            shown.contains(&format!("prev.calib.toml:{line}:13: ")),
            "{shown}"
        );
    }

    #[test]
    fn a_sensor_the_rig_does_not_have_is_an_error_naming_both_files() {
        let mut c = left_only();
        c.cameras[0].name = "evk4_middle".into();
        let text = c.to_toml_string().expect("finite");
        let (_dir, loaded) = rig_with(&text);
        let e = Plan::load(&loaded).expect_err("unknown sensor");
        let line = text
            .lines()
            .position(|l| l == "name = \"evk4_middle\"")
            .expect("the camera's name line")
            + 1;
        assert_eq!(e.calib_place, Some((line, 8)), "{e}");
        let shown = e.to_string();
        assert!(
            shown.contains("evk4_middle")
                && shown.contains("car.toml")
                && shown.contains("prev.calib.toml")
                && shown.contains("evk4_left, evk4_right, os1"),
            "{shown}"
        );
    }

    #[test]
    fn a_model_or_resolution_mismatch_and_a_missing_or_broken_file_are_errors() {
        let mut c = left_only();
        c.cameras[0].model = "pinhole-equi".into();
        c.cameras[0].distortion = crate::report::named_values::NamedValues::from_pairs(
            &["k1", "k2", "k3", "k4"],
            &[0.0; 4],
        );
        c.cameras[0].distortion_sigma = None;
        let (_d, loaded) = rig_with(&c.to_toml_string().expect("finite"));
        let e = Plan::load(&loaded).expect_err("model differs");
        assert!(e.message.contains("pinhole-equi") && e.message.contains("pinhole-radtan"));

        let mut c = left_only();
        c.cameras[0].resolution = [640, 480];
        let (_d, loaded) = rig_with(&c.to_toml_string().expect("finite"));
        let e = Plan::load(&loaded).expect_err("resolution differs");
        assert!(e.message.contains("[640, 480]"), "{e}");

        let (d, loaded) = rig_with("");
        std::fs::remove_file(d.path().join("prev.calib.toml")).expect("remove");
        let e = Plan::load(&loaded).expect_err("no file");
        assert!(
            e.message.starts_with("cannot read") && e.calib_place.is_none(),
            "{e}"
        );

        let (_d, loaded) = rig_with("format = \"rigcal-calib\"\nversion = [1\n");
        let e = Plan::load(&loaded).expect_err("not TOML");
        assert_eq!(e.calib_place.map(|p| p.0), Some(2), "{e}");
    }

    #[test]
    fn a_rig_without_guess_from_plans_as_before() {
        let loaded = crate::config::load_str(Path::new("rigs/demo.toml"), DEMO).expect("valid");
        assert_eq!(
            Plan::load(&loaded).expect("no file to read"),
            Plan::new(&loaded)
        );
    }
}
