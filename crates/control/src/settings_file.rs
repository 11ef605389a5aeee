//! A settings file over a base: a scenario's `[settings]`, a study's defaults, a replay's. What the file gives
//! replaces the base's, field by field; what it leaves out stays the base's, so a file of two thresholds changes two
//! thresholds and not, say, the observer's input or the nominal model the scenario gave. A table that is one choice
//! (a `kind`-tagged variant: `switching.detector`, `switching.recovery`) or one identification (`model`) replaces
//! the base's as a whole: no field of the base's detector or model is pieced onto the file's.

use crate::{ControlError, Settings};

/// The settings of the file `text` (TOML of [`Settings`], unknown fields refused) over `base`; not validated, so
/// that a caller checks them on the model they will run on. The file is read alone first, so its errors (syntax,
/// an unknown field, a wrong type, a variant without its `kind`) name its own line and column.
pub fn layered(base: &Settings, text: &str) -> Result<Settings, ControlError> {
    let file = |e: toml::de::Error| ControlError::SettingsFile { message: e.to_string() };
    toml::from_str::<Settings>(text).map_err(file)?;
    let over: toml::Table = toml::from_str(text).map_err(file)?;
    let mut merged = toml::Table::try_from(base)
        .map_err(|e| ControlError::SettingsFile { message: format!("the base settings: {e}") })?;
    overlay(&mut merged, over);
    merged.try_into().map_err(file)
}

/// `over`'s entries into `base`: tables merged key by key, except a whole choice or model ([`replaces_whole`]).
fn overlay(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) if !replaces_whole(&key, &o) => overlay(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// A table that stands for one thing: a variant (its `kind` says which, and its fields are that variant's) or the
/// nominal model (one identification's k, d, α, bounds and spread).
fn replaces_whole(key: &str, table: &toml::Table) -> bool {
    key == "model" || table.contains_key("kind")
}

/// The line (from 1) at which the TOML `text` writes the value at the dotted `path` (`law.k_sf`,
/// `settings.switching.detector.threshold`, `obstacles[1].stiffness`), if it writes it: what an error found after
/// parsing (a value out of its range) names beside the field.
pub fn line_of(text: &str, path: &str) -> Option<usize> {
    use toml::de::DeValue;
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut table = doc.get_ref();
    let mut segments = path.split('.').peekable();
    while let Some(segment) = segments.next() {
        let (name, index) = match segment.split_once('[') {
            Some((n, i)) => (n, Some(i.strip_suffix(']')?.parse::<usize>().ok()?)),
            None => (segment, None),
        };
        let (_, value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
        let value = match (index, value.get_ref()) {
            (None, _) => value,
            (Some(i), DeValue::Array(a)) => a.get(i)?,
            (Some(_), _) => return None,
        };
        if segments.peek().is_none() {
            return Some(text[..value.span().start].matches('\n').count() + 1);
        }
        let DeValue::Table(t) = value.get_ref() else { return None };
        table = t;
    }
    None
}

/// The line at which the TOML `text` writes the setting `e` names ([`ControlError::field`]), under `prefix`
/// (`settings.` in a scenario; "" in a settings file), or under `prefix` and `model.` for a field of the model's.
pub fn setting_line(text: &str, prefix: &str, e: &ControlError) -> Option<usize> {
    let field = e.field()?;
    line_of(text, &format!("{prefix}{field}")).or_else(|| line_of(text, &format!("{prefix}model.{field}")))
}

/// `message` (about the setting `e` names) with the line at which `text` writes that setting before it
/// ([`setting_line`]), if it does.
pub fn at_setting_line(text: &str, prefix: &str, e: &ControlError, message: impl std::fmt::Display) -> String {
    match setting_line(text, prefix, e) {
        Some(n) => format!("line {n}: {message}"),
        None => message.to_string(),
    }
}

/// `message` with the line of `field` in `text` before it, if the text writes it ([`line_of`]).
pub fn at_line(text: &str, field: &str, message: impl std::fmt::Display) -> String {
    match line_of(text, field) {
        Some(n) => format!("line {n}: {message}"),
        None => message.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detector::Detector;
    use crate::settings::ObserverInput;

    fn base() -> Settings {
        let mut s = Settings::default();
        s.observer.input = ObserverInput::Measured;
        s.law.k_sf = 42.0;
        s.switching.detector = Detector::change_with_knee(0.05, 0.02, 1.5);
        s.model.identified.k = 0.7;
        s.model.identified.trial_spread = softsmart_model::TrialSpread::of(&[[0.5, 0.6, 1.5], [0.7, 0.8, 1.9]]);
        s
    }

    /// A file of one threshold changes that threshold and keeps every other field of the base; an empty file is
    /// the base; a whole file is itself, whatever the base.
    #[test]
    fn the_file_replaces_what_it_gives_and_keeps_the_rest() {
        let b = base();
        let s = layered(&b, "[switching]\ntracking_to_compliance_error = 0.01\n").unwrap();
        let mut want = b;
        want.switching.tracking_to_compliance_error = 0.01;
        assert_eq!(s, want);
        assert_eq!(layered(&b, "").unwrap(), b);
        let whole = toml::to_string(&Settings::default()).unwrap();
        assert_eq!(layered(&b, &whole).unwrap(), Settings::default());
    }

    /// The detector is one choice: the file's `change` without a knee has none, though the base's had one; the
    /// model is one identification: the file's replaces the base's whole, its k and all.
    #[test]
    fn a_variant_or_a_model_replaces_the_bases_whole() {
        let b = base();
        let s =
            layered(&b, "[switching.detector]\nkind = \"change\"\nmemory_angle = 0.03\nthreshold = 0.01\n").unwrap();
        assert_eq!(s.switching.detector, Detector::change(0.03, 0.01));
        assert_eq!((s.law.k_sf, s.observer.input), (42.0, ObserverInput::Measured));
        let m = toml::to_string(&Settings::default()).unwrap();
        let model = m.split("\n[").filter(|t| t.starts_with("model")).collect::<Vec<_>>().join("\n[");
        let s = layered(&b, &format!("[{model}")).unwrap();
        assert!(
            b.model.identified.trial_spread.is_some() && Settings::default().model.identified.trial_spread.is_none()
        );
        assert_eq!(s.model, Settings::default().model, "the file's model, without the base's trial spread");
        assert_eq!(s.law.k_sf, 42.0);
    }

    /// A value's line, through tables, dotted headers, inline tables and arrays of tables; none for a path the text
    /// does not write.
    #[test]
    fn a_values_line_is_found() {
        let text = "trials = 3\n\n[settings.law]\nk_sf = 20.0\n\n[settings.switching]\ndetector = { kind = \"change\", \
                    threshold = 0.02 }\n\n[[obstacles]]\nstiffness = 1.0\n\n[[obstacles]]\n\nstiffness = 2.0\n";
        for (path, line) in [
            ("trials", Some(1)),
            ("settings.law.k_sf", Some(4)),
            ("settings.switching.detector.threshold", Some(7)),
            ("obstacles[0].stiffness", Some(10)),
            ("obstacles[1].stiffness", Some(14)),
            ("obstacles[2].stiffness", None),
            ("settings.law.lambda", None),
            ("trials.x", None),
        ] {
            assert_eq!(line_of(text, path), line, "{path}");
        }
        assert_eq!(at_line(text, "settings.law.k_sf", "bad"), "line 4: bad");
        assert_eq!(at_line(text, "settings.law.lambda", "bad"), "bad");
        let e = |field| ControlError::InvalidSetting { field, value: -1.0, expected: "more" };
        assert_eq!(at_setting_line(text, "settings.", &e("law.k_sf"), "bad"), "line 4: bad");
        assert_eq!(at_setting_line(text, "settings.", &e("law.lambda"), "bad"), "bad");
    }

    /// The file's own errors name its line: an unknown field, a wrong type, a detector without its `kind`.
    #[test]
    fn the_files_errors_name_its_line() {
        let b = base();
        for (text, line, what) in [
            ("[law]\nk_sf = 10.0\nk_sff = 1.0\n", 3, "k_sff"),
            ("[law]\n\nk_sf = \"ten\"\n", 3, "k_sf"),
            ("\n[switching.detector]\nthreshold = 0.01\n", 2, "kind"),
        ] {
            let e = layered(&b, text).unwrap_err().to_string();
            assert!(e.contains(&format!("line {line}")) && e.contains(what), "{text:?}: {e}");
        }
    }
}
