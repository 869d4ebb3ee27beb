//! The one configuration error of every crate's config files (`hal.toml`, `robot.toml` and its
//! URDF, `controller.toml`, `planner.toml`, scenario files), and the collector that gathers
//! every error of every file so that a check reports them all at once.
//!
//! Each error names its file and, where there is one, its field (a dotted key path such as
//! `dingo.wheel_radius_m` or `sphere[3].radius`). Checks write into a [`FileErrors`] (the
//! collector bound to one file) with [`FileErrors::invalid`], [`FileErrors::check`] or
//! [`FileErrors::range`]; loaders return [`ConfigErrors`].

use serde::de::DeserializeOwned;
use std::fmt;
use std::path::Path;

/// An error in a configuration file, naming the file and, where known, the field.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The TOML did not parse or did not match the schema (unknown or missing key, wrong
    /// type, a value not among the choices).
    #[error("{file}: {}{message}", field.as_ref().map(|f| format!("{f}: ")).unwrap_or_default())]
    Parse {
        /// The file.
        file: String,
        /// The dotted key the parser stopped at, when the error points at one.
        field: Option<String>,
        /// The parser's message, with the line.
        message: String,
    },
    /// A value is out of its range, or contradicts another.
    #[error("{file}: {field}: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// The dotted field name (`dingo.wheel_radius_m`, `sphere[3].radius`).
        field: String,
        /// What is wrong (the value and its allowed range, where there is one).
        reason: String,
    },
}

impl ConfigError {
    /// The field this error names, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            ConfigError::Io { .. } => None,
            ConfigError::Parse { field, .. } => field.as_deref(),
            ConfigError::Invalid { field, .. } => Some(field),
        }
    }

    /// A TOML error of `text` (the contents of `file`), with the key it points at and its
    /// line, on one line.
    pub fn toml(file: &str, text: &str, e: &toml::de::Error) -> Self {
        let span = e.span();
        let field = span.clone().and_then(|s| key_at(text, s.start));
        let mut message = e.message().trim_end().replace('\n', "; ");
        if let Some(s) = span {
            let at = s.start.min(text.len());
            let line = text[..at].matches('\n').count() + 1;
            message = if field.is_some() {
                format!("{message} (line {line})")
            } else {
                // No key to name (a syntax error): show the line itself.
                let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
                let content: String = text[start..]
                    .lines()
                    .next()
                    .unwrap_or("")
                    .trim()
                    .chars()
                    .take(80)
                    .collect();
                format!("{message} (line {line}: `{content}`)")
            };
        }
        ConfigError::Parse {
            file: file.to_owned(),
            field,
            message,
        }
    }
}

impl crate::error::Error for ConfigError {
    fn kind(&self) -> crate::error::ErrorKind {
        crate::error::ErrorKind::Config
    }
}

/// The dotted key path of the value (or key) at byte `at` of the TOML document `text`:
/// `base.driver`, `sphere[3].radius`. `None` when the document does not parse or `at` is
/// outside every key and value.
fn key_at(text: &str, at: usize) -> Option<String> {
    use toml::de::DeValue;
    // A table's span is its header only (its keys are elsewhere in the text): search them all.
    fn value(v: &toml::Spanned<DeValue<'_>>, at: usize, path: &str) -> Option<String> {
        match v.get_ref() {
            DeValue::Table(t) => {
                table(t, at, path).or_else(|| v.span().contains(&at).then(|| path.to_owned()))
            }
            DeValue::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, x)| value(x, at, &format!("{path}[{i}]")))
                .or_else(|| v.span().contains(&at).then(|| path.to_owned())),
            _ => v.span().contains(&at).then(|| path.to_owned()),
        }
    }
    fn table(t: &toml::de::DeTable<'_>, at: usize, path: &str) -> Option<String> {
        t.iter().find_map(|(k, v)| {
            let p = if path.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{path}.{}", k.get_ref())
            };
            if k.span().contains(&at) {
                Some(p)
            } else {
                value(v, at, &p)
            }
        })
    }
    let doc = toml::de::DeTable::parse(text).ok()?;
    table(doc.get_ref(), at, "")
}

/// Every error found, in every file checked, in the order found. Displays one per line.
#[derive(Debug, Default)]
pub struct ConfigErrors(Vec<ConfigError>);

impl ConfigErrors {
    /// None yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one.
    pub fn push(&mut self, e: ConfigError) {
        self.0.push(e);
    }

    /// Adds every error of `other`.
    pub fn append(&mut self, other: ConfigErrors) {
        self.0.extend(other.0);
    }

    /// The collector for the errors of `file`.
    pub fn file(&mut self, file: impl Into<String>) -> FileErrors<'_> {
        FileErrors {
            file: file.into(),
            errors: self,
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// How many.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Each, in the order found.
    pub fn iter(&self) -> std::slice::Iter<'_, ConfigError> {
        self.0.iter()
    }

    /// `Ok(value)` when there are none, else these errors.
    pub fn into_result<T>(self, value: T) -> Result<T, ConfigErrors> {
        if self.is_empty() {
            Ok(value)
        } else {
            Err(self)
        }
    }
}

/// Every problem `check` finds, each naming `file`: `Ok` when there is none. The one
/// `validate` of every config type (hal.toml, controller.toml's sections, planner.toml,
/// scenario files) is this over its own `check`.
pub fn validated(file: &str, check: impl FnOnce(&mut FileErrors<'_>)) -> Result<(), ConfigErrors> {
    let mut all = ConfigErrors::new();
    check(&mut all.file(file));
    all.into_result(())
}

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ConfigErrors {}

impl From<ConfigError> for ConfigErrors {
    fn from(e: ConfigError) -> Self {
        Self(vec![e])
    }
}

impl IntoIterator for ConfigErrors {
    type Item = ConfigError;
    type IntoIter = std::vec::IntoIter<ConfigError>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.into_iter()
    }
}

impl<'a> IntoIterator for &'a ConfigErrors {
    type Item = &'a ConfigError;
    type IntoIter = std::slice::Iter<'a, ConfigError>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

impl Extend<ConfigError> for ConfigErrors {
    fn extend<I: IntoIterator<Item = ConfigError>>(&mut self, iter: I) {
        self.0.extend(iter);
    }
}

/// The collector bound to one file: what a config's checks write into.
#[derive(Debug)]
pub struct FileErrors<'a> {
    file: String,
    errors: &'a mut ConfigErrors,
}

impl FileErrors<'_> {
    /// The file these errors are in.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// `field` is invalid: `reason`.
    pub fn invalid(&mut self, field: impl Into<String>, reason: impl Into<String>) {
        self.errors.push(ConfigError::Invalid {
            file: self.file.clone(),
            field: field.into(),
            reason: reason.into(),
        });
    }

    /// Unless `ok`, `field` is invalid: `reason`.
    pub fn check(&mut self, ok: bool, field: impl Into<String>, reason: impl Into<String>) {
        if !ok {
            self.invalid(field, reason);
        }
    }

    /// Unless `v` is finite and in the range: "`field`: v must be in [lo, hi] unit";
    /// `(lo, lo_open, hi)`: the lower bound is excluded when `lo_open`. One wording for
    /// every config file's range errors.
    pub fn range(&mut self, v: f64, (lo, lo_open, hi): (f64, bool, f64), field: &str, unit: &str) {
        let above = if lo_open { v > lo } else { v >= lo };
        if !(v.is_finite() && above && v <= hi) {
            let l = if lo_open { "(" } else { "[" };
            let unit = if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            };
            self.invalid(
                field,
                format!("{} must be in {l}{lo}, {hi}]{unit}", show_number(v)),
            );
        }
    }

    /// How many errors have been found so far, in every file.
    pub fn count(&self) -> usize {
        self.errors.len()
    }
}

/// A number for an error message: plain when ordinary, in exponent form when huge or tiny
/// (`1e300`, not three hundred digits).
pub fn show_number(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Reads a whole text file, with an error that names it.
pub fn read_text(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        file: path.display().to_string(),
        source,
    })
}

/// Parses TOML text (the contents of `file`) into `T`; the error names the file, the key
/// and the line.
pub fn parse_toml<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::toml(file, text, &e))
}

/// Parses TOML text (the contents of `file`) into `T`, adding every error to `errors`; the
/// parsed value, unless the text does not parse or match the schema. A value that is not
/// among its field's choices (an unknown enum variant) does not hide the rest of the file:
/// it is reported, replaced by the first choice and parsing goes on, so every such value is
/// reported and the rest is still parsed (and the caller's range checks still run: the file
/// is refused either way). Any other schema error is reported alone, as the parser stops.
pub fn parse_toml_all<T: DeserializeOwned>(
    text: &str,
    file: &str,
    errors: &mut ConfigErrors,
) -> Option<T> {
    let mut text = std::borrow::Cow::Borrowed(text);
    for _ in 0..64 {
        let e = match toml::from_str(&text) {
            Ok(v) => return Some(v),
            Err(e) => e,
        };
        errors.push(ConfigError::toml(file, &text, &e));
        let patched = e.span().and_then(|span| {
            let first = e
                .message()
                .strip_prefix("unknown variant `")?
                .split_once("expected ")?
                .1
                .split('`')
                .nth(1)?;
            let value = text.get(span.clone())?;
            (value.starts_with('"') || value.starts_with('\''))
                .then(|| format!("{}\"{first}\"{}", &text[..span.start], &text[span.end..]))
        });
        match patched {
            Some(t) => text = t.into(),
            None => return None,
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Doc {
        base: Base,
        #[serde(default)]
        sphere: Vec<Sphere>,
    }
    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Base {
        driver: Driver,
        rate: f64,
    }
    #[derive(Debug, Deserialize)]
    #[serde(rename_all = "snake_case")]
    enum Driver {
        Can,
        CmdVel,
    }
    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Sphere {
        radius: f64,
    }

    fn parse_error(text: &str) -> String {
        parse_toml::<Doc>(text, "x.toml").unwrap_err().to_string()
    }

    #[test]
    fn parse_errors_name_file_key_and_line() {
        let e = parse_error("[base]\nrate = 1.0\ndriver = \"ethercat\"\n");
        assert_eq!(
            e,
            "x.toml: base.driver: unknown variant `ethercat`, expected `can` or `cmd_vel` (line 3)"
        );
        let e = parse_error("[base]\nrate = 1.0\ndriver = \"can\"\nbogus = 2\n");
        assert!(
            e.starts_with("x.toml: base.bogus: unknown field `bogus`") && e.ends_with("(line 4)"),
            "{e}"
        );
        let e = parse_error(
            "[base]\nrate = 1.0\ndriver = \"can\"\n[[sphere]]\nradius = 1.0\n[[sphere]]\nradius = \"big\"\n",
        );
        assert!(e.starts_with("x.toml: sphere[1].radius: "), "{e}");
        let e = parse_error("[base]\nrate = 1.0\n");
        assert!(e.contains("missing field `driver`"), "{e}");
        assert!(!e.contains('\n'), "one line: {e}");
        // Syntax errors have a line but no key.
        let e = parse_error("[base]\nrate = = 1.0\n");
        assert!(
            e.starts_with("x.toml: ") && e.ends_with("(line 2: `rate = = 1.0`)"),
            "{e}"
        );
    }

    #[test]
    fn unknown_choices_do_not_hide_the_rest() {
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct Two {
            a: Driver,
            b: Driver,
            rate: f64,
        }
        let mut all = ConfigErrors::new();
        let t: Option<Two> =
            parse_toml_all("a = \"x\"\nb = \"y\"\nrate = -1.0\n", "x.toml", &mut all);
        let t = t.expect("parsed past both");
        assert_eq!(t.rate, -1.0);
        assert_eq!(all.len(), 2, "{all}");
        assert!(
            all.to_string()
                .starts_with("x.toml: a: unknown variant `x`"),
            "{all}"
        );
        assert!(
            all.to_string().contains("\nx.toml: b: unknown variant `y`"),
            "{all}"
        );
        // Another schema error stops the parse.
        let mut all = ConfigErrors::new();
        let t: Option<Two> = parse_toml_all("a = \"x\"\nb = 3\nrate = 1.0\n", "x.toml", &mut all);
        assert!(t.is_none());
        assert_eq!(all.len(), 2, "{all}");
    }

    #[test]
    fn every_error_one_per_line() {
        let mut all = ConfigErrors::new();
        let mut f = all.file("a.toml");
        f.range(1e300, (0.0, true, 10.0), "loop.rate_hz", "Hz");
        f.range(5.0, (0.0, true, 10.0), "loop.ok", "Hz");
        f.check(false, "loop.priority", "100 must be in 1..=99");
        all.file("b.toml").invalid("x", "bad");
        assert_eq!(
            all.to_string(),
            "a.toml: loop.rate_hz: 1e300 must be in (0, 10] Hz\n\
             a.toml: loop.priority: 100 must be in 1..=99\n\
             b.toml: x: bad"
        );
        assert_eq!(all.len(), 3);
        assert!(ConfigErrors::new().into_result(()).is_ok());
    }
}
