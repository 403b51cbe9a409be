//! `[[stereo]]` and `[[lidar_camera]]` pairs: members exist, have the right kind, are distinct
//! and listed once.

use super::*;

pub(super) fn check_pairs(
    c: &mut Checker<'_>,
    rig: &RigFile,
    names: &HashMap<&str, (SensorKind, &Spanned<String>)>,
) {
    let mut seen: HashMap<(String, String), Range<usize>> = HashMap::new();
    for pair in &rig.stereo {
        let mut ok = true;
        for (role, member) in [("stereo.left", &pair.left), ("stereo.right", &pair.right)] {
            match names.get(member.as_str()) {
                None => {
                    unknown_sensor(c, member, role, names, SensorKind::is_camera);
                    ok = false;
                }
                Some((kind, _)) if !kind.is_camera() => {
                    c.at(
                        member,
                        format!("{role} `{}` is a lidar, not a camera", member.as_str()),
                    )
                    .hint("a stereo pair is two cameras; pair lidars with `[[lidar_camera]]`");
                    ok = false;
                }
                _ => {}
            }
        }
        if !ok {
            continue;
        }
        if pair.left.as_str() == pair.right.as_str() {
            let span = pair.left.span();
            c.at(
                &pair.right,
                format!(
                    "stereo pair of `{}` with itself; a stereo pair is two distinct cameras",
                    pair.left.as_str()
                ),
            )
            .also(span, "left camera");
            continue;
        }
        let mut key = [pair.left.to_string(), pair.right.to_string()];
        key.sort();
        let key = (key[0].clone(), key[1].clone());
        match seen.get(&key) {
            Some(first) => {
                let first = first.clone();
                c.at(
                    &pair.left,
                    format!(
                        "stereo pair `{}`–`{}` is listed twice",
                        pair.left.as_str(),
                        pair.right.as_str()
                    ),
                )
                .also(first, "first listed here");
            }
            None => {
                seen.insert(key, pair.left.span());
            }
        }
    }
    let Some(pairs) = &rig.lidar_camera else {
        return;
    };
    let mut seen: HashMap<(String, String), Range<usize>> = HashMap::new();
    for pair in pairs {
        let mut ok = true;
        match names.get(pair.lidar.as_str()) {
            None => {
                unknown_sensor(c, &pair.lidar, "lidar_camera.lidar", names, |k| {
                    k == SensorKind::Lidar
                });
                ok = false;
            }
            Some((kind, _)) if *kind != SensorKind::Lidar => {
                c.at(
                    &pair.lidar,
                    format!(
                        "lidar_camera.lidar `{}` is a camera, not a lidar",
                        pair.lidar.as_str()
                    ),
                );
                ok = false;
            }
            _ => {}
        }
        match names.get(pair.camera.as_str()) {
            None => {
                unknown_sensor(
                    c,
                    &pair.camera,
                    "lidar_camera.camera",
                    names,
                    SensorKind::is_camera,
                );
                ok = false;
            }
            Some((kind, _)) if !kind.is_camera() => {
                c.at(
                    &pair.camera,
                    format!(
                        "lidar_camera.camera `{}` is a lidar, not a camera",
                        pair.camera.as_str()
                    ),
                );
                ok = false;
            }
            _ => {}
        }
        if !ok {
            continue;
        }
        let key = (pair.lidar.to_string(), pair.camera.to_string());
        match seen.get(&key) {
            Some(first) => {
                let first = first.clone();
                c.at(
                    &pair.lidar,
                    format!(
                        "lidar–camera pair `{}`–`{}` is listed twice",
                        pair.lidar.as_str(),
                        pair.camera.as_str()
                    ),
                )
                .also(first, "first listed here");
            }
            None => {
                seen.insert(key, pair.lidar.span());
            }
        }
    }
}
