//! Where a JSON path's value starts in the text, and the closest known name to an unknown one.
//!
//! `serde_json` reports line and column for syntax and shape errors but keeps no spans for the
//! values it parsed, so range errors found after parsing would lose their place; and no
//! well-kept crate maps a `serde_path_to_error` path back to a position. This walker re-reads
//! the (already valid) text just far enough to find the path: a few dozen lines.

/// 1-based line and column of the value at `path` (`grains[1].growth.max_radius`), if present.
#[must_use]
pub fn locate(text: &str, path: &str) -> Option<(usize, usize)> {
    let segments = parse_path(path)?;
    let bytes = text.as_bytes();
    let mut pos = skip_ws(bytes, 0);
    for segment in &segments {
        pos = match segment {
            Segment::Key(key) => find_key(bytes, pos, key)?,
            Segment::Index(k) => find_index(bytes, pos, *k)?,
        };
    }
    Some(line_column(text, pos))
}

enum Segment {
    Key(String),
    Index(usize),
}

fn parse_path(path: &str) -> Option<Vec<Segment>> {
    let mut out = Vec::new();
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let (name, rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !name.is_empty() {
            out.push(Segment::Key(name.to_string()));
        }
        for index in rest.split('[').filter(|s| !s.is_empty()) {
            out.push(Segment::Index(index.trim_end_matches(']').parse().ok()?));
        }
    }
    Some(out)
}

fn skip_ws(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

/// End (exclusive) of the string starting at the quote `i`.
fn skip_string(b: &[u8], mut i: usize) -> usize {
    i += 1;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    i
}

/// End (exclusive) of the value starting at `i`.
fn skip_value(b: &[u8], i: usize) -> usize {
    match b.get(i) {
        Some(b'"') => skip_string(b, i),
        Some(b'{' | b'[') => {
            let mut depth = 0usize;
            let mut k = i;
            while k < b.len() {
                match b[k] {
                    b'"' => {
                        k = skip_string(b, k);
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return k + 1;
                        }
                    }
                    _ => {}
                }
                k += 1;
            }
            k
        }
        _ => {
            let mut k = i;
            while k < b.len() && !matches!(b[k], b',' | b'}' | b']') && !b[k].is_ascii_whitespace()
            {
                k += 1;
            }
            k
        }
    }
}

fn find_key(b: &[u8], obj: usize, key: &str) -> Option<usize> {
    if b.get(obj) != Some(&b'{') {
        return None;
    }
    let mut i = skip_ws(b, obj + 1);
    while i < b.len() && b[i] == b'"' {
        let end = skip_string(b, i);
        let name = std::str::from_utf8(&b[i + 1..end - 1]).ok()?;
        i = skip_ws(b, end);
        if b.get(i) != Some(&b':') {
            return None;
        }
        let value = skip_ws(b, i + 1);
        if name == key {
            return Some(value);
        }
        i = skip_ws(b, skip_value(b, value));
        if b.get(i) == Some(&b',') {
            i = skip_ws(b, i + 1);
        }
    }
    None
}

fn find_index(b: &[u8], arr: usize, index: usize) -> Option<usize> {
    if b.get(arr) != Some(&b'[') {
        return None;
    }
    let mut i = skip_ws(b, arr + 1);
    for _ in 0..index {
        if b.get(i) == Some(&b']') {
            return None;
        }
        i = skip_ws(b, skip_value(b, i));
        if b.get(i) != Some(&b',') {
            return None;
        }
        i = skip_ws(b, i + 1);
    }
    (b.get(i) != Some(&b']')).then_some(i)
}

fn line_column(text: &str, pos: usize) -> (usize, usize) {
    let before = &text[..pos.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The known name closest to `unknown` (Levenshtein distance at most a third of its length,
/// and at most 3), if any.
#[must_use]
pub fn closest<'a>(unknown: &str, known: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (unknown.chars().count() / 3).clamp(1, 3);
    known
        .into_iter()
        .map(|k| (strsim::levenshtein(unknown, k), k))
        .filter(|&(d, _)| d <= limit)
        .min_by_key(|&(d, k)| (d, k))
        .map(|(_, k)| k)
}

/// A "did you mean" for serde's `unknown field` / `unknown variant` messages, which list the
/// expected names in backticks after the unknown one.
#[must_use]
pub fn suggestion(message: &str) -> Option<String> {
    let is_unknown = message.starts_with("unknown field") || message.starts_with("unknown variant");
    if !is_unknown {
        return None;
    }
    let names: Vec<&str> = message.split('`').skip(1).step_by(2).collect();
    let (unknown, known) = names.split_first()?;
    closest(unknown, known.iter().copied()).map(|k| format!("did you mean `{k}`?"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "{\n  \"a\": 1,\n  \"grains\": [\n    { \"r\": [1, 2] },\n    { \"r\": 3, \"g\": { \"m\": -1 } }\n  ]\n}";

    #[test]
    fn locates_nested_keys_and_indices() {
        assert_eq!(locate(TEXT, "a"), Some((2, 8)));
        assert_eq!(locate(TEXT, "grains[1].g.m"), Some((5, 27)));
        assert_eq!(locate(TEXT, "grains[0].r[1]"), Some((4, 16)));
        assert_eq!(locate(TEXT, "grains[2]"), None);
        assert_eq!(locate(TEXT, "nope"), None);
    }

    #[test]
    fn skips_strings_with_escapes_and_brackets_and_counts_characters() {
        let text = r#"{"s": "a\"b, \\", "o": {"t": "}], {[", "u": [1, {"v": "]"}]}, "x": 2}"#;
        assert_eq!(locate(text, "x"), Some((1, 68)));
        assert_eq!(locate(text, "o.u[1].v"), Some((1, 55)));
        assert_eq!(locate(text, "o.u[0]"), Some((1, 46)));
        assert_eq!(locate(r#"{"é": "ü", "x": true}"#, "x"), Some((1, 17)));
        assert_eq!(locate("\n  \t{ \"a\" :\n 1 }", "a"), Some((3, 2)));
        // A key of the same name inside an earlier value is not the top-level one.
        assert_eq!(locate(r#"{"g": {"x": 1}, "x": 2}"#, "x"), Some((1, 22)));
        assert_eq!(locate(r#"{"g": [1, 2]}"#, "g.x"), None);
        assert_eq!(locate(r#"{"g": {"x": 1}}"#, "g[0]"), None);
    }

    #[test]
    fn text_that_ends_early_gives_no_place_and_no_panic() {
        for text in [
            "",
            "   ",
            "{",
            r#"{"a"#,
            r#"{"a\"#,
            r#"{"a": 1"#,
            r#"{"a": 1, "#,
            r#"{"a": {"b": 1"#,
            r#"{"a": "x"#,
            r#"{"a": [1, "#,
            r#"{"a" 1}"#,
        ] {
            assert_eq!(locate(text, "b"), None, "{text:?}");
            assert_eq!(locate(text, "a[3]"), None, "{text:?}");
        }
    }

    #[test]
    fn the_closest_name_is_within_a_third_of_the_length() {
        // Six characters allow two edits, three allow one.
        assert_eq!(closest("abcdef", ["abXdeY"]), Some("abXdeY"));
        assert_eq!(closest("abc", ["xbz"]), None);
        assert_eq!(closest("ab", ["xb"]), Some("xb"));
        // Never more than three, and the nearest (then the first in order) wins.
        assert_eq!(closest("abcdefghijklmnop", ["abcdefghijklXYZW"]), None);
        assert_eq!(
            closest("abcdefghijkl", ["abcdefghiXYZ"]),
            Some("abcdefghiXYZ")
        );
        assert_eq!(
            closest("densty", ["destiny", "density", "dense"]),
            Some("density")
        );
        assert_eq!(closest("cat", ["cut", "bat"]), Some("bat"));
    }

    #[test]
    fn suggests_the_closest_name() {
        let m = "unknown field `densty`, expected one of `name`, `dimension`, `density`";
        assert_eq!(suggestion(m).as_deref(), Some("did you mean `density`?"));
        let m = "unknown variant `end`, expected `end_of_step` or `midpoint`";
        assert_eq!(suggestion(m), None, "too far to guess");
        let m = "unknown variant `midpont`, expected `end_of_step` or `midpoint`";
        assert_eq!(suggestion(m).as_deref(), Some("did you mean `midpoint`?"));
        assert_eq!(suggestion("missing field `time`"), None);
    }
}
