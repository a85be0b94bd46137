//! Reading rauv's TOML files (robots here, scenarios in `rauv-sim`) with one-line errors.

use std::io::Read;
use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;

/// Largest input file rauv reads whole (bytes): robot and scenario files are a few kB and
/// bench tables a few tens of kB, so 16 MiB is far above any real file and stops a mistaken
/// path (`/dev/urandom`, a log) from filling memory.
pub const MAX_TEXT_FILE_BYTES: u64 = 16 << 20;

/// Reads a UTF-8 text file of at most [`MAX_TEXT_FILE_BYTES`]; the error is one line.
pub fn read_text_file(path: &Path) -> Result<String, String> {
    read_text_file_up_to(path, MAX_TEXT_FILE_BYTES)
}

/// Reads a UTF-8 text file of at most `max_bytes` (reading stops there, so a device or a
/// huge file cannot fill memory); the error is one line.
pub fn read_text_file_up_to(path: &Path, max_bytes: u64) -> Result<String, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > max_bytes {
        return Err(format!(
            "larger than {} MiB: not a rauv input file",
            max_bytes >> 20
        ));
    }
    String::from_utf8(bytes).map_err(|_| "not UTF-8 text".to_string())
}

/// Parses `text` as a `T`, with every error on one line (`line L, column C, key `K`:
/// message`, the key left out where the error points at none, or `key `K`: message`).
/// Beyond what serde checks, a fixed-size array written with extra values is an error:
/// serde reads the first N values of a longer TOML array and drops the rest without a
/// word, which would let a typo such as a fourth gain pass unnoticed; and so is a table
/// written as an array, which serde reads by position.
pub fn parse_toml<T: DeserializeOwned + Serialize>(text: &str) -> Result<T, String> {
    let parsed: T = toml::from_str(text).map_err(|e| toml_error_line(text, &e))?;
    let written: toml::Value = text
        .parse::<toml::Table>()
        .map(toml::Value::Table)
        .map_err(|e| toml_error_line(text, &e))?;
    // What the typed value holds, as TOML; skipped optional keys simply do not appear.
    let read = toml::Value::try_from(&parsed).map_err(|e| e.to_string())?;
    check_lengths("", &written, &read)?;
    Ok(parsed)
}

/// The first array in `written` longer or shorter than its counterpart in `read`, as an
/// error naming its key; parts of the trees that differ in kind are not compared.
fn check_lengths(key: &str, written: &toml::Value, read: &toml::Value) -> Result<(), String> {
    match (written, read) {
        (toml::Value::Table(w), toml::Value::Table(r)) => {
            for (name, value) in w {
                if let Some(counterpart) = r.get(name) {
                    let key = if key.is_empty() {
                        name.clone()
                    } else {
                        format!("{key}.{name}")
                    };
                    check_lengths(&key, value, counterpart)?;
                }
            }
            Ok(())
        }
        // serde reads a struct from an array by position (`supervisor = [1, 2]` would set
        // its first two fields): a table must be written as one.
        (toml::Value::Array(w), toml::Value::Table(_)) => Err(format!(
            "key `{key}`: {} values where a table of named keys is expected",
            w.len()
        )),
        (toml::Value::Array(w), toml::Value::Array(r)) => {
            if w.len() != r.len() {
                return Err(format!(
                    "key `{key}`: {} values where {} are expected",
                    w.len(),
                    r.len()
                ));
            }
            for (k, (w, r)) in w.iter().zip(r).enumerate() {
                check_lengths(&format!("{key}[{k}]"), w, r)?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// A TOML parse error of `text` on one line, `line L, column C, key `K`: message` (the key
/// by its path, left out where the error points at none): toml's own `Display` is a
/// multi-line snippet, which breaks one-line error reports.
pub fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let mut message = e.message().trim().replace('\n', "; ");
    // serde's words for a table that must name exactly one kind (`[mission.legs]`,
    // `path.ellipse`, `from = { leg = .. }`) but holds several keys.
    if message.starts_with("wanted exactly 1 element") {
        message = "this table names one kind and holds more than one key: keep exactly one \
                   (docs/scenarios.md lists the kinds)"
            .into();
    }
    message = plain_types(&message);
    match e.span() {
        Some(span) => {
            let before = text.get(..span.start).unwrap_or(text);
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |k| k + 1) + 1;
            match key_at(text, span.start) {
                Some(key) => format!("line {line}, column {column}, key `{key}`: {message}"),
                None => format!("line {line}, column {column}: {message}"),
            }
        }
        None => message,
    }
}

/// serde's Rust type names in the last `expected ...` of an error (`f64`, `usize`, `struct
/// SupervisorSettings with 11 elements`) in the words of a TOML file; the rest of the
/// message (which may quote the user's own text) is left as it is.
fn plain_types(message: &str) -> String {
    let Some(at) = message.rfind("expected ") else {
        return message.to_string();
    };
    let (head, tail) = message.split_at(at + "expected ".len());
    let plain = match tail {
        "f64" => "a number",
        "usize" | "u64" | "u32" => "a whole number, at least 0",
        _ if tail.starts_with("struct ") => "a table",
        _ => tail,
    };
    format!("{head}{plain}")
}

/// The dotted path (`cases[2].alpha_deg`) of the key, the innermost value or else the table
/// of `text` whose span holds byte `at`; `None` when `text` does not parse or `at` is in
/// none of them (a comment between tables).
fn key_at(text: &str, at: usize) -> Option<String> {
    let document = toml_edit::ImDocument::parse(text).ok()?;
    let mut path = Vec::new();
    in_table(document.as_table(), at, &mut path).then(|| path.concat())
}

/// Whether a key, value or table inside `table` holds `at`, its path pushed onto `path`
/// if so.
fn in_table(table: &toml_edit::Table, at: usize, path: &mut Vec<String>) -> bool {
    table.iter().any(|(key, item)| {
        let key_span = table.get_key_value(key).and_then(|(k, _)| k.span());
        in_entry(path, key, key_span, at, |path| match item {
            toml_edit::Item::Value(value) => in_value(value, at, path),
            toml_edit::Item::Table(inner) => in_table_or_header(inner, at, path),
            toml_edit::Item::ArrayOfTables(tables) => tables.iter().enumerate().any(|(k, t)| {
                descend(path, format!("[{k}]"), |path| {
                    in_table_or_header(t, at, path)
                })
            }),
            toml_edit::Item::None => false,
        })
    })
}

/// [`in_table`], or else the table's own span (its header), which is where serde points
/// for a key the table lacks.
fn in_table_or_header(table: &toml_edit::Table, at: usize, path: &mut Vec<String>) -> bool {
    in_table(table, at, path) || holds(table.span(), at)
}

/// Whether `value` holds `at`, the path of the innermost value inside it that does pushed
/// onto `path`.
fn in_value(value: &toml_edit::Value, at: usize, path: &mut Vec<String>) -> bool {
    let span = value.span();
    if span.as_ref().is_some_and(|span| !span.contains(&at)) {
        return false;
    }
    let inside = match value {
        toml_edit::Value::Array(array) => array
            .iter()
            .enumerate()
            .any(|(k, v)| descend(path, format!("[{k}]"), |path| in_value(v, at, path))),
        toml_edit::Value::InlineTable(table) => table.iter().any(|(key, v)| {
            let key_span = table.get_key_value(key).and_then(|(k, _)| k.span());
            in_entry(path, key, key_span, at, |path| in_value(v, at, path))
        }),
        _ => false,
    };
    // A value without a span (the implicit table of a dotted key, `{ a.x = 1 }`) holds `at`
    // only through what is inside it.
    inside || span.is_some()
}

/// Whether the entry `key` (its key's span `key_span`) or what `inside` searches holds `at`,
/// with the key pushed onto `path` if so.
fn in_entry(
    path: &mut Vec<String>,
    key: &str,
    key_span: Option<std::ops::Range<usize>>,
    at: usize,
    inside: impl FnOnce(&mut Vec<String>) -> bool,
) -> bool {
    let on_key = holds(key_span, at);
    let part = key_path_part(path, key);
    descend(path, part, |path| on_key || inside(path))
}

/// Whether a span (of a key or a value) holds byte `at`.
fn holds(span: Option<std::ops::Range<usize>>, at: usize) -> bool {
    span.is_some_and(|span| span.contains(&at))
}

/// Runs `inside` with `part` pushed onto `path`, and pops it again unless `inside` found
/// the byte there.
fn descend(
    path: &mut Vec<String>,
    part: String,
    inside: impl FnOnce(&mut Vec<String>) -> bool,
) -> bool {
    path.push(part);
    let found = inside(path);
    if !found {
        path.pop();
    }
    found
}

/// `key` as the next part of a dotted path (no dot at the start).
fn key_path_part(path: &[String], key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!(".{key}")
    }
}

#[cfg(test)]
mod key_tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    struct File {
        duration_s: f64,
        cases: Vec<Case>,
    }

    #[derive(Debug, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    struct Case {
        alpha_deg: Vec<f64>,
        schedule: Option<Vec<Entry>>,
    }

    #[derive(Debug, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    struct Entry {
        time_s: f64,
    }

    /// serde's Rust type names read as TOML words.
    #[test]
    fn types_are_named_in_toml_words() {
        assert_eq!(
            plain_types("invalid type: string \"x\", expected f64"),
            "invalid type: string \"x\", expected a number"
        );
        assert_eq!(
            plain_types("invalid value: integer `-1`, expected usize"),
            "invalid value: integer `-1`, expected a whole number, at least 0"
        );
        assert_eq!(
            plain_types("invalid type: integer `1`, expected struct SupervisorSettings"),
            "invalid type: integer `1`, expected a table"
        );
        assert_eq!(plain_types("missing field `x`"), "missing field `x`");
        assert_eq!(
            plain_types("invalid length 1, expected struct Ellipse with 5 elements"),
            "invalid length 1, expected a table"
        );
        // The user's own text is left alone; only the last `expected` is serde's.
        assert_eq!(
            plain_types("unknown variant `expected f64`, expected one of `fixed`, `dynamic`"),
            "unknown variant `expected f64`, expected one of `fixed`, `dynamic`"
        );
    }

    /// A value of the wrong type is named by its whole path, however deep: top-level key,
    /// array of tables, array element, inline table.
    #[test]
    fn a_wrong_type_names_its_key() {
        let named = |text: &str| parse_toml::<File>(text).unwrap_err();
        let cases = "[[cases]]\nalpha_deg = [45.0]\n";
        assert_eq!(
            named(&format!("duration_s = \"abc\"\n{cases}")),
            "line 1, column 14, key `duration_s`: invalid type: string \"abc\", expected a number"
        );
        let e = named(&format!(
            "duration_s = 1.0\n{cases}[[cases]]\nalpha_deg = [45.0, \"x\"]\n"
        ));
        assert!(
            e.starts_with("line 5, column 20, key `cases[1].alpha_deg[1]`:"),
            "{e}"
        );
        let e = named(&format!(
            "duration_s = 1.0\n{cases}schedule = [{{ time_s = 1.0 }}, {{ time_s = true }}]\n"
        ));
        assert!(e.contains("key `cases[0].schedule[1].time_s`"), "{e}");
        // A key the file should not have is named with its table.
        let e = named("duration_s = 1.0\n[[cases]]\nalpha = [1.0]\n");
        assert!(
            e.starts_with("line 3, column 1, key `cases[0].alpha`: unknown field"),
            "{e}"
        );
        // A key it lacks is named by the table that lacks it.
        let e = named(&format!(
            "duration_s = 1.0\n{cases}[[cases]]\nschedule = []\n"
        ));
        assert!(
            e.starts_with("line 4, column 1, key `cases[1]`: missing field"),
            "{e}"
        );
        let e = named("[[cases]]\nalpha_deg = [1.0]\n");
        assert!(e.contains("missing field `duration_s`"), "{e}");
        // The implicit table of a dotted key in an inline table has no span of its own.
        let e = named(&format!(
            "duration_s = 1.0\n{cases}schedule = [{{ time_s.x = 1.0 }}]\n"
        ));
        assert!(e.contains("key `cases[0].schedule[0].time_s"), "{e}");
    }
}

#[cfg(test)]
mod one_kind_tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, Serialize)]
    #[serde(rename_all = "snake_case")]
    enum Kind {
        A(f64),
        B(f64),
    }

    #[derive(Debug, Deserialize, Serialize)]
    struct Holder {
        kind: Kind,
    }

    #[test]
    fn a_table_of_one_kind_with_two_keys_is_named_plainly() {
        let e = parse_toml::<Holder>("[kind]\na = 1.0\nb = 2.0\n").unwrap_err();
        assert!(e.contains("keep exactly one"), "{e}");
        assert!(e.starts_with("line "), "{e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    /// Reading stops at the cap, so an endless device is refused, not read.
    #[test]
    fn reading_stops_at_the_cap() {
        let message = read_text_file_up_to(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert_eq!(message, "larger than 1 MiB: not a rauv input file");
        let dir = std::env::temp_dir().join(format!("rauv-cap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("small.txt");
        std::fs::write(&path, "x".repeat(1 << 20)).unwrap();
        assert_eq!(read_text_file_up_to(&path, 1 << 20).unwrap().len(), 1 << 20);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[derive(Debug, Deserialize, Serialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Sample {
        v: [f64; 3],
        points: Vec<[f64; 2]>,
        inner: Option<Inner>,
    }

    #[derive(Debug, Deserialize, Serialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        w: [f64; 2],
    }

    #[test]
    fn exact_lengths_parse() {
        let s: Sample = parse_toml("v = [1, 2, 3]\npoints = [[1, 2], [3, 4]]\n").unwrap();
        assert_eq!(s.v, [1.0, 2.0, 3.0]);
        assert_eq!(s.points.len(), 2);
        assert!(s.inner.is_none());
    }

    #[test]
    fn extra_values_name_the_key() {
        let long = |text| parse_toml::<Sample>(text).unwrap_err();
        assert_eq!(
            long("v = [1, 2, 3, 4]\npoints = []\n"),
            "key `v`: 4 values where 3 are expected"
        );
        assert_eq!(
            long("v = [1, 2, 3]\npoints = [[1, 2], [3, 4, 5]]\n"),
            "key `points[1]`: 3 values where 2 are expected"
        );
        assert_eq!(
            long("v = [1, 2, 3]\npoints = []\n[inner]\nw = [1, 2, 3]\n"),
            "key `inner.w`: 3 values where 2 are expected"
        );
    }

    /// Regression: `inner = [[1, 2]]` set `inner.w` by position without a word.
    #[test]
    fn a_table_written_as_an_array_is_refused() {
        let e = parse_toml::<Sample>("v = [1, 2, 3]\npoints = []\ninner = [[1, 2]]\n").unwrap_err();
        assert_eq!(
            e,
            "key `inner`: 1 values where a table of named keys is expected"
        );
        let s: Sample = parse_toml("v = [1, 2, 3]\npoints = []\n[inner]\nw = [1, 2]\n").unwrap();
        assert_eq!(s.inner, Some(Inner { w: [1.0, 2.0] }));
    }

    #[test]
    fn short_arrays_and_syntax_errors_stay_serde_errors_on_one_line() {
        let e = parse_toml::<Sample>("v = [1, 2]\npoints = []\n").unwrap_err();
        assert!(e.starts_with("line 1, column 5, key `v`:"), "{e}");
        let e = parse_toml::<Sample>("v = [1,\n").unwrap_err();
        assert!(e.starts_with("line 2,") && !e.contains('\n'), "{e}");
    }
}
