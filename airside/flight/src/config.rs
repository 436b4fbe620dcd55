//! What a configuration value may be, and the error that says which value was wrong: the leaf
//! every config type's `validate` uses. The loader (`airside::config`) parses the TOML and fills in
//! where a value was written; the validators here name the key and the reason.

/// What can be wrong with a configuration. Every variant that comes from a file names the file
/// (`origin`), the line and column where the problem is, and the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {error}")]
    Io { path: std::path::PathBuf, error: std::io::Error },
    /// Not TOML, a value of the wrong type, or a key the schema does not have.
    #[error("config {}: {}{message}", place::describe(.origin, *.at), place::key_prefix(.key.as_deref()))]
    Parse { origin: String, at: Option<place::LineCol>, key: Option<String>, message: String },
    /// A value out of its range. The validators fill `key`, `value` and `reason`; the loader
    /// adds where the value was written (`origin` and `at` stay empty when the value did not come
    /// from a file).
    #[error("config {}key `{key}` = {value}: {reason}", place::describe_prefix(.origin, *.at))]
    Invalid {
        origin: String,
        at: Option<place::LineCol>,
        key: String,
        value: String,
        reason: String,
    },
}
/// Where a key or value is in a TOML text, for error messages: the dotted key at a place and
/// the place of a dotted key (`heli.mass_kg`, `landing.rules[2].max_speed_mps`).
pub mod place {
    use std::ops::Range;

    use toml::de::{DeTable, DeValue};

    /// A place in a text, both 1-based.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct LineCol {
        pub line: usize,
        pub column: usize,
    }

    /// The line and column of a byte offset into `text`.
    pub fn line_col(text: &str, offset: usize) -> LineCol {
        let before = &text[..text.floor_char_boundary(offset.min(text.len()))];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        LineCol { line, column }
    }

    /// `origin, line L, column C` (or just `origin` without a place).
    pub fn describe(origin: &str, at: Option<LineCol>) -> String {
        match at {
            Some(LineCol { line, column }) => format!("{origin}, line {line}, column {column}"),
            None => origin.to_string(),
        }
    }

    /// `origin, line L, column C: `, or nothing for a value that came from no file.
    pub fn describe_prefix(origin: &str, at: Option<LineCol>) -> String {
        if origin.is_empty() { String::new() } else { format!("{}: ", describe(origin, at)) }
    }

    /// ``key `k`: `` or nothing.
    pub fn key_prefix(key: Option<&str>) -> String {
        key.map(|k| format!("key `{k}`: ")).unwrap_or_default()
    }

    /// Where the error of `toml::from_str(text)` is: its line and column and its dotted key.
    pub fn locate(text: &str, e: &toml::de::Error) -> (Option<LineCol>, Option<String>) {
        let Some(span) = e.span() else { return (None, None) };
        let key = DeTable::parse(text).ok().and_then(|t| key_at(t.get_ref(), &span));
        (Some(line_col(text, span.start)), key)
    }

    /// Where the value of a dotted key was written in `text`, if it is there.
    pub fn line_of(text: &str, key: &str) -> Option<LineCol> {
        let t = DeTable::parse(text).ok()?;
        span_of(t.get_ref(), key).map(|s| line_col(text, s.start))
    }

    fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
        outer.start <= inner.start && inner.end <= outer.end
    }

    /// The dotted key whose key or value covers `span` most closely.
    pub fn key_at(table: &DeTable<'_>, span: &Range<usize>) -> Option<String> {
        for (k, v) in table {
            let name: &str = k.get_ref();
            if contains(&k.span(), span) {
                return Some(name.to_string());
            }
            // A table's or an array of tables' own span need not cover its contents.
            if contains(&v.span(), span)
                || matches!(v.get_ref(), DeValue::Table(_) | DeValue::Array(_))
            {
                if let Some(inner) = value_key_at(v.get_ref(), span) {
                    return Some(format!("{name}{inner}"));
                }
                if contains(&v.span(), span) {
                    return Some(name.to_string());
                }
            }
        }
        None
    }

    /// The rest of the key (`.b`, `[2].c`) inside a value, if `span` is inside it.
    fn value_key_at(v: &DeValue<'_>, span: &Range<usize>) -> Option<String> {
        match v {
            DeValue::Table(t) => key_at(t, span).map(|k| format!(".{k}")),
            DeValue::Array(items) => items.iter().enumerate().find_map(|(i, item)| {
                if !contains(&item.span(), span) && !matches!(item.get_ref(), DeValue::Table(_)) {
                    return None;
                }
                match value_key_at(item.get_ref(), span) {
                    Some(rest) => Some(format!("[{i}]{rest}")),
                    None => contains(&item.span(), span).then(|| format!("[{i}]")),
                }
            }),
            _ => None,
        }
    }

    /// Where the value of a dotted key (`a.b[2].c`) was written.
    pub fn span_of(table: &DeTable<'_>, key: &str) -> Option<Range<usize>> {
        let mut segments = Vec::new();
        for part in key.split('.') {
            let (name, mut rest) = part.split_once('[').map_or((part, ""), |(n, r)| (n, r));
            segments.push(Segment::Key(name));
            while let Some((index, after)) = rest.split_once(']') {
                segments.push(Segment::Index(index.parse().ok()?));
                rest = after.strip_prefix('[').unwrap_or(after);
            }
        }
        let Some((Segment::Key(first), rest)) = segments.split_first() else { return None };
        let mut value = table.get(*first)?;
        for s in rest {
            value = match (s, value.get_ref()) {
                (Segment::Key(k), DeValue::Table(t)) => t.get(*k)?,
                (Segment::Index(i), DeValue::Array(a)) => a.get(*i)?,
                _ => return None,
            };
        }
        Some(value.span())
    }

    enum Segment<'a> {
        Key(&'a str),
        Index(usize),
    }
}

/// Validation helpers: each names the full key on failure.
pub mod check {
    use super::ConfigError;

    fn invalid(key: &str, value: impl std::fmt::Debug, reason: &str) -> ConfigError {
        ConfigError::Invalid {
            origin: String::new(),
            at: None,
            key: key.to_string(),
            value: format!("{value:?}"),
            reason: reason.to_string(),
        }
    }

    pub fn key(section: &str, name: &str) -> String {
        format!("{section}.{name}")
    }

    pub fn finite(section: &str, name: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "must be a finite number"))
        }
    }

    pub fn positive(section: &str, name: &str, v: f64) -> Result<(), ConfigError> {
        finite(section, name, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "must be greater than zero"))
        }
    }

    pub fn non_negative(section: &str, name: &str, v: f64) -> Result<(), ConfigError> {
        finite(section, name, v)?;
        if v >= 0.0 { Ok(()) } else { Err(invalid(&key(section, name), v, "must not be negative")) }
    }

    pub fn in_range(
        section: &str,
        name: &str,
        v: f64,
        lo: f64,
        hi: f64,
    ) -> Result<(), ConfigError> {
        finite(section, name, v)?;
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, &format!("must be within [{lo}, {hi}]")))
        }
    }

    pub fn all_finite(section: &str, name: &str, v: &[f64]) -> Result<(), ConfigError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "every element must be finite"))
        }
    }

    pub fn all_non_negative(section: &str, name: &str, v: &[f64]) -> Result<(), ConfigError> {
        all_finite(section, name, v)?;
        if v.iter().all(|x| *x >= 0.0) {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "no element may be negative"))
        }
    }

    pub fn all_positive(section: &str, name: &str, v: &[f64]) -> Result<(), ConfigError> {
        all_finite(section, name, v)?;
        if v.iter().all(|x| *x > 0.0) {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "every element must be greater than zero"))
        }
    }

    pub fn rule(
        ok: bool,
        section: &str,
        name: &str,
        v: impl std::fmt::Debug,
        reason: &str,
    ) -> Result<(), ConfigError> {
        if ok { Ok(()) } else { Err(invalid(&key(section, name), v, reason)) }
    }
}
