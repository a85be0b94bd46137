//! `--set KEY=VALUE` overrides of scenario keys, applied to the file's TOML tree before it
//! is parsed, so that every override is checked exactly as the same key in the file would be.

use std::fmt;
use std::str::FromStr;

/// One override: a dotted key (with `[index]` for array entries, e.g. `cases[0].alpha_deg`)
/// and a TOML value (`1000`, `[0, 0, 90]`, `"dynamic"`; a bare word is taken as a string).
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    key: Vec<Segment>,
    value: toml::Value,
    text: String,
}

#[derive(Clone, Debug, PartialEq)]
enum Segment {
    Key(String),
    Index(usize),
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

impl Override {
    /// The dotted key, as written.
    pub fn key(&self) -> &str {
        self.text
            .split_once('=')
            .map_or(&self.text, |(k, _)| k.trim())
    }

    /// The value, as written.
    pub fn value_text(&self) -> &str {
        self.text.split_once('=').map_or("", |(_, v)| v)
    }
}

impl FromStr for Override {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let (key, value) = text
            .split_once('=')
            .ok_or_else(|| format!("`{text}`: expected KEY=VALUE"))?;
        let key_text = key.trim();
        let key = parse_key(key_text).map_err(|reason| format!("`{key_text}`: {reason}"))?;
        Ok(Self {
            key,
            value: parse_value(value.trim()),
            text: format!("{key_text}={}", value.trim()),
        })
    }
}

fn parse_key(text: &str) -> Result<Vec<Segment>, String> {
    let mut segments = Vec::new();
    for part in text.split('.') {
        let (name, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if name.is_empty() {
            return Err("empty key part".into());
        }
        segments.push(Segment::Key(name.to_string()));
        while !rest.is_empty() {
            let close = rest.find(']').ok_or("`[` without `]`")?;
            let index = rest[1..close]
                .parse()
                .map_err(|_| format!("`{}` is not an array index", &rest[1..close]))?;
            segments.push(Segment::Index(index));
            rest = &rest[close + 1..];
            if !(rest.is_empty() || rest.starts_with('[')) {
                return Err(format!("unexpected `{rest}` after `]`"));
            }
        }
    }
    Ok(segments)
}

/// A TOML value, or the text as a string when it is not one (`mode=dynamic`).
fn parse_value(text: &str) -> toml::Value {
    format!("v = {text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

/// Applies `overrides` in order to scenario text; returns the text to parse. Without
/// overrides the text is returned as it is, so errors keep the file's line numbers.
pub fn apply(text: &str, overrides: &[Override]) -> Result<String, (String, String)> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut root = toml::Value::Table(
        text.parse::<toml::Table>()
            .map_err(|e| (String::new(), rauv_geometry::toml_error_line(text, &e)))?,
    );
    for o in overrides {
        set(&mut root, &o.key, o.value.clone()).map_err(|reason| (o.key().to_string(), reason))?;
    }
    toml::to_string(&root).map_err(|e| (String::new(), e.to_string()))
}

/// Rewrites a parse error of the text [`apply`] returned (`line L, column C, key `K`: ...`
/// from [`rauv_geometry::toml_error_line`], with lines of the rewritten text, which the
/// user never sees) to name only the key, marked as read with the overrides applied.
pub fn name_the_key(message: &str) -> String {
    let Some((location, reason)) = message
        .strip_prefix("line ")
        .and_then(|rest| rest.split_once(": "))
    else {
        return message.to_string();
    };
    match location.split_once(", key ") {
        Some((_, key)) => format!("key {key} (with the overrides applied): {reason}"),
        None => format!("{reason} (with the overrides applied)"),
    }
}

fn set(node: &mut toml::Value, path: &[Segment], value: toml::Value) -> Result<(), String> {
    let Some((first, rest)) = path.split_first() else {
        *node = value;
        return Ok(());
    };
    match first {
        Segment::Key(name) => {
            let table = node
                .as_table_mut()
                .ok_or_else(|| format!("`{name}` is inside a value that is not a table"))?;
            if !table.contains_key(name) {
                if matches!(rest.first(), Some(Segment::Index(_))) {
                    return Err(format!("`{name}` is not in the file, so it has no entries"));
                }
                table.insert(name.clone(), toml::Value::Table(toml::Table::new()));
            }
            set(table.get_mut(name).expect("just inserted"), rest, value)
        }
        Segment::Index(index) => {
            let array = node
                .as_array_mut()
                .ok_or_else(|| format!("[{index}]: not an array"))?;
            let len = array.len();
            let entry = array
                .get_mut(*index)
                .ok_or_else(|| format!("index {index} is out of range: {len} entries"))?;
            set(entry, rest, value)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn applied(text: &str, sets: &[&str]) -> Result<toml::Table, (String, String)> {
        let overrides: Vec<Override> = sets.iter().map(|s| s.parse().unwrap()).collect();
        Ok(apply(text, &overrides)?.parse().unwrap())
    }

    const TEXT: &str = "duration_s = 10.0\n[allocator]\nwrench_weights = [1, 1]\n\
                        [[cases]]\nname = \"a\"\nalpha_deg = [45, 45]\n";

    #[test]
    fn sets_values_of_every_kind_and_creates_tables() {
        let t = applied(
            TEXT,
            &[
                "duration_s=2",
                "allocator.wrench_weights=[10, 20]",
                "allocator.supervisor.hysteresis = 0.05",
                "cases[0].alpha_deg=[70,70]",
                "cases[0].mode=dynamic",
            ],
        )
        .unwrap();
        assert_eq!(t["duration_s"].as_integer(), Some(2));
        assert_eq!(t["allocator"]["wrench_weights"][1].as_integer(), Some(20));
        assert_eq!(
            t["allocator"]["supervisor"]["hysteresis"].as_float(),
            Some(0.05)
        );
        let case = &t["cases"][0];
        assert_eq!(case["alpha_deg"][0].as_integer(), Some(70));
        assert_eq!(case["mode"].as_str(), Some("dynamic"));
        assert_eq!(case["name"].as_str(), Some("a"));
    }

    #[test]
    fn bad_keys_are_named() {
        let err = |s: &str| applied(TEXT, &[s]).unwrap_err();
        assert_eq!(err("cases[3].name=x").0, "cases[3].name");
        assert!(err("cases[3].name=x").1.contains("out of range: 1 entries"));
        assert!(err("duration_s.x=1").1.contains("not a table"));
        assert!(err("legs[0].name=x").1.contains("not in the file"));
        for bad in ["novalue", "a..b=1", "a[x]=1", "a[1=1", "a[1]b=1"] {
            assert!(bad.parse::<Override>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_parse_error_of_the_rewritten_text_names_its_key() {
        #[derive(Debug, serde::Deserialize, serde::Serialize)]
        struct Weights {
            wrench_weights: [f64; 6],
        }
        #[derive(Debug, serde::Deserialize, serde::Serialize)]
        struct File {
            allocator: Weights,
        }
        let text = "[allocator]\nwrench_weights = [1, 1, 1, 1, 1, 1]\n";
        let edited = apply(text, &["allocator.wrench_weights=[1]".parse().unwrap()]).unwrap();
        let message = rauv_geometry::parse_toml::<File>(&edited).unwrap_err();
        assert!(message.starts_with("line "), "{message}");
        let named = name_the_key(&message);
        assert!(
            named.starts_with("key `allocator.wrench_weights` (with the overrides applied): "),
            "{named}"
        );
        assert!(named.contains("invalid length 1"), "{named}");
        assert_eq!(name_the_key("no line here"), "no line here");
        assert_eq!(
            name_the_key("line 3, column 1: missing field `x`"),
            "missing field `x` (with the overrides applied)"
        );
    }

    #[test]
    fn no_override_keeps_the_text() {
        assert_eq!(apply("x = 1 # c\n", &[]).unwrap(), "x = 1 # c\n");
    }
}
