//! Operator profiles: a subject's hand size and side, where the hand is held, how fast the
//! subject moves and how much the hand trembles (docs/teleop/core.md section 1.4). The four
//! subjects of the MediaPipe-to-uHand paper (Sec. 5: an adult man, an adult woman and two
//! young men) are built in as TOML files under `host/teleop/core/profiles/`; any other
//! profile is a TOML file of the same fields.

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::operator::error::{MAX_FILE_BYTES, line_column, parse_toml, read_text};
use crate::operator::{FieldError, OperatorError, Side};

/// The fields of a profile, in the units of the file. Check them with [`ProfileConfig::validate`].
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileConfig {
    pub name: String,
    /// Multiplies every bone length; 0.85-1.15.
    pub scale: f64,
    pub side: Side,
    /// Distance from the camera to the wrist, metres; 0.3-0.6.
    pub distance_m: f64,
    /// Range of the time of one transition between poses, seconds.
    pub transition_s: [f64; 2],
    /// Range of the time a pose is held, seconds.
    pub hold_s: [f64; 2],
    /// Physiological tremor amplitude per joint, degrees (RMS = amplitude / sqrt 2).
    pub tremor_deg: f64,
    /// Centre frequency of the tremor, Hz.
    pub tremor_hz: f64,
    /// Largest onset offset of a finger behind the others, milliseconds.
    pub onset_ms: f64,
}

/// A checked profile: every field finite and in range.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    config: ProfileConfig,
}

/// Bounds of the profile fields (docs/teleop/core.md section 1.4).
pub mod bounds {
    pub const SCALE: [f64; 2] = [0.85, 1.15];
    pub const DISTANCE_M: [f64; 2] = [0.3, 0.6];
    pub const TRANSITION_S: [f64; 2] = [0.1, 10.0];
    pub const HOLD_S: [f64; 2] = [0.0, 60.0];
    pub const TREMOR_DEG: [f64; 2] = [0.0, 2.0];
    pub const TREMOR_HZ: [f64; 2] = [4.0, 15.0];
    pub const ONSET_MS: [f64; 2] = [0.0, 50.0];
}

/// The built-in profiles: (name, TOML text).
const BUILTIN: [(&str, &str); 4] = [
    ("adult_m", include_str!("../../profiles/adult_m.toml")),
    ("adult_f", include_str!("../../profiles/adult_f.toml")),
    ("young_a", include_str!("../../profiles/young_a.toml")),
    ("young_b", include_str!("../../profiles/young_b.toml")),
];

fn check(field: &str, v: f64, [lo, hi]: [f64; 2], unit: &str) -> Result<(), FieldError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(FieldError {
            field: field.to_string(),
            value: v.to_string(),
            reason: format!("must be finite and in [{lo}, {hi}]{unit}"),
        })
    }
}

fn check_range(field: &str, r: [f64; 2], b: [f64; 2], unit: &str) -> Result<(), FieldError> {
    check(field, r[0], b, unit)?;
    check(field, r[1], b, unit)?;
    if r[0] > r[1] {
        return Err(FieldError {
            field: field.to_string(),
            value: format!("[{}, {}]", r[0], r[1]),
            reason: "must be [low, high] with low <= high".to_string(),
        });
    }
    Ok(())
}

impl ProfileConfig {
    /// Check every field into a [`Profile`].
    pub fn validate(self) -> Result<Profile, OperatorError> {
        self.check().map_err(OperatorError::Invalid)?;
        Ok(Profile { config: self })
    }

    fn check(&self) -> Result<(), FieldError> {
        if self.name.is_empty() || self.name.len() > 64 {
            return Err(FieldError {
                field: "name".into(),
                value: format!("{:?}", self.name.chars().take(64).collect::<String>()),
                reason: "must have 1 to 64 bytes".into(),
            });
        }
        check("scale", self.scale, bounds::SCALE, "")?;
        check("distance_m", self.distance_m, bounds::DISTANCE_M, " m")?;
        check_range(
            "transition_s",
            self.transition_s,
            bounds::TRANSITION_S,
            " s",
        )?;
        check_range("hold_s", self.hold_s, bounds::HOLD_S, " s")?;
        check("tremor_deg", self.tremor_deg, bounds::TREMOR_DEG, " deg")?;
        check("tremor_hz", self.tremor_hz, bounds::TREMOR_HZ, " Hz")?;
        check("onset_ms", self.onset_ms, bounds::ONSET_MS, " ms")
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    name: Spanned<String>,
    scale: Spanned<f64>,
    #[serde(default = "right")]
    hand: Spanned<Side>,
    distance_m: Spanned<f64>,
    transition_s: Spanned<[f64; 2]>,
    hold_s: Spanned<[f64; 2]>,
    tremor_deg: Spanned<f64>,
    tremor_hz: Spanned<f64>,
    onset_ms: Spanned<f64>,
}

fn right() -> Spanned<Side> {
    Spanned::new(0..0, Side::Right)
}

impl Profile {
    /// The names of the built-in profiles.
    pub const BUILTIN_NAMES: [&str; 4] = ["adult_m", "adult_f", "young_a", "young_b"];

    /// A built-in profile by name.
    pub fn builtin(name: &str) -> Result<Profile, OperatorError> {
        let (n, text) =
            BUILTIN
                .iter()
                .find(|(n, _)| *n == name)
                .ok_or_else(|| OperatorError::Unknown {
                    what: "operator profile",
                    name: name.chars().take(64).collect(),
                    known: Self::BUILTIN_NAMES.join(", "),
                })?;
        Profile::from_toml(text, &format!("<built-in profile {n}>"))
    }

    /// `--operator PROFILE`: a built-in name, or else the path of a TOML file.
    pub fn load(name_or_path: &str) -> Result<Profile, OperatorError> {
        if name_or_path.ends_with(".toml") {
            Profile::from_file(Path::new(name_or_path))
        } else {
            Profile::builtin(name_or_path)
        }
    }

    /// Read a profile file (size-limited).
    pub fn from_file(path: &Path) -> Result<Profile, OperatorError> {
        let text = read_text(path, MAX_FILE_BYTES, "operator profile")?;
        Profile::from_toml(&text, &path.display().to_string())
    }

    /// Parse profile TOML; `path` names the origin in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Profile, OperatorError> {
        let raw: RawProfile = parse_toml(text, path)?;
        let config = ProfileConfig {
            name: raw.name.get_ref().clone(),
            scale: *raw.scale.get_ref(),
            side: *raw.hand.get_ref(),
            distance_m: *raw.distance_m.get_ref(),
            transition_s: *raw.transition_s.get_ref(),
            hold_s: *raw.hold_s.get_ref(),
            tremor_deg: *raw.tremor_deg.get_ref(),
            tremor_hz: *raw.tremor_hz.get_ref(),
            onset_ms: *raw.onset_ms.get_ref(),
        };
        config.check().map_err(|error| {
            let at = match error.field.as_str() {
                "name" => raw.name.span(),
                "scale" => raw.scale.span(),
                "distance_m" => raw.distance_m.span(),
                "transition_s" => raw.transition_s.span(),
                "hold_s" => raw.hold_s.span(),
                "tremor_deg" => raw.tremor_deg.span(),
                "tremor_hz" => raw.tremor_hz.span(),
                _ => raw.onset_ms.span(),
            };
            OperatorError::Field {
                path: path.to_string(),
                line: line_column(text, at.start).0,
                error,
            }
        })?;
        Ok(Profile { config })
    }

    /// The same profile for the other hand (or the same one).
    pub fn with_side(&self, side: Side) -> Profile {
        Profile {
            config: ProfileConfig {
                side,
                ..self.config.clone()
            },
        }
    }

    pub fn config(&self) -> &ProfileConfig {
        &self.config
    }

    pub fn name(&self) -> &str {
        &self.config.name
    }

    pub fn scale(&self) -> f64 {
        self.config.scale
    }

    pub fn side(&self) -> Side {
        self.config.side
    }

    pub fn distance_m(&self) -> f64 {
        self.config.distance_m
    }

    pub fn transition_s(&self) -> [f64; 2] {
        self.config.transition_s
    }

    pub fn hold_s(&self) -> [f64; 2] {
        self.config.hold_s
    }

    pub fn tremor_deg(&self) -> f64 {
        self.config.tremor_deg
    }

    pub fn tremor_hz(&self) -> f64 {
        self.config.tremor_hz
    }

    pub fn onset_ms(&self) -> f64 {
        self.config.onset_ms
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_are_the_papers_four_subjects() {
        let scales: Vec<f64> = Profile::BUILTIN_NAMES
            .iter()
            .map(|n| Profile::load(n).unwrap().scale())
            .collect();
        assert_eq!(scales, [1.05, 0.92, 0.88, 0.95]);
        for n in Profile::BUILTIN_NAMES {
            let p = Profile::builtin(n).unwrap();
            assert_eq!(p.name(), n);
            let [lo, hi] = p.transition_s();
            assert!(lo >= 0.5 && hi <= 1.5, "{n}");
            let [lo, hi] = p.hold_s();
            assert!(lo >= 1.0 && hi <= 2.0, "{n}");
            assert!((0.2..=0.5).contains(&p.tremor_deg()));
            assert!((8.0..=12.0).contains(&p.tremor_hz()));
            assert!(p.onset_ms() <= 20.0);
        }
    }

    #[test]
    fn bad_files_name_file_line_and_field() {
        let good = BUILTIN[0].1;
        let bad = good.replace("scale = 1.05", "scale = 1.5");
        let e = Profile::from_toml(&bad, "me.toml").unwrap_err();
        let line = bad.lines().position(|l| l.starts_with("scale")).unwrap() + 1;
        assert_eq!(
            e.to_string(),
            format!("me.toml:{line}: scale = 1.5: must be finite and in [0.85, 1.15]")
        );
        let typo = good.replace("tremor_hz", "tremor_hertz");
        let e = Profile::from_toml(&typo, "me.toml").unwrap_err();
        assert!(matches!(e, OperatorError::Toml { .. }), "{e}");
        assert!(e.to_string().contains("tremor_hertz"), "{e}");
        let reversed = good.replace("hold_s = [1.0, 1.5]", "hold_s = [1.5, 1.0]");
        assert!(
            Profile::from_toml(&reversed, "me.toml")
                .unwrap_err()
                .to_string()
                .contains("hold_s")
        );
        let e = Profile::load("nobody").unwrap_err();
        assert!(e.to_string().contains("adult_m"), "{e}");
        let e = Profile::load("/nonexistent/p.toml").unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/p.toml:"), "{e}");
    }

    #[test]
    fn a_profile_file_loads_by_path() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("me.toml");
        std::fs::write(&p, BUILTIN[1].1.replace("adult_f", "me")).unwrap();
        let prof = Profile::load(p.to_str().unwrap()).unwrap();
        assert_eq!((prof.name(), prof.scale()), ("me", 0.92));
    }
}
