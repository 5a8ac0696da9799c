//! LCTGen's interpreter output format, parsed strictly:
//!
//! ```text
//! Summary: <free text>
//! Explanation: <free text, may continue on following lines>
//! Actor Vector:
//! - 'V1': [-1, 0, 0, 4, 4, 4, 4, 4]
//! - 'V2': [3, 6, 2, 5, 5, 5, 4, 4]
//! Map Vector:
//! - 'Map': [2, 2, 1, 1, 6, 1]
//! ```
//!
//! Unlike LCTGen's `eval`-based reader, every line must have its exact shape, agents must be
//! numbered V1, V2, … in order, and every value must lie in its range; an error names the line.

use super::{Action, AgentVector, Bins, Direction, MapVector, Quadrant, Z};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: {message} (`{text}`)")]
pub struct ParseError {
    pub line: usize,
    pub text: String,
    pub message: String,
}

fn ints(list: &str) -> Option<Vec<i32>> {
    let inner = list.trim().strip_prefix('[')?.strip_suffix(']')?;
    inner.split(',').map(|v| v.trim().parse::<i32>().ok()).collect()
}

/// Splits `- 'NAME': [..]` into its name and integers.
fn entry(line: &str) -> Option<(&str, Vec<i32>)> {
    let rest = line.trim().strip_prefix("- ")?;
    let rest = rest.strip_prefix('\'')?;
    let (name, rest) = rest.split_once('\'')?;
    let values = ints(rest.trim().strip_prefix(':')?)?;
    Some((name, values))
}

/// Parses the interpreter text; the z is in `bins` (the text format's are [`Bins::TEXT`]).
pub fn parse_lctgen(text: &str, bins: Bins) -> Result<(String, String, Z), ParseError> {
    let lines: Vec<&str> = text.lines().collect();
    let err = |i: usize, message: &str| ParseError {
        line: i + 1,
        text: lines.get(i).unwrap_or(&"").trim().to_string(),
        message: message.to_string(),
    };
    let mut i = 0;
    let skip_blank = |i: &mut usize| {
        while *i < lines.len() && lines[*i].trim().is_empty() {
            *i += 1;
        }
    };
    skip_blank(&mut i);
    let summary = lines
        .get(i)
        .and_then(|l| l.trim().strip_prefix("Summary:"))
        .ok_or_else(|| err(i, "expected `Summary: …`"))?
        .trim()
        .to_string();
    i += 1;
    skip_blank(&mut i);
    let first = lines
        .get(i)
        .and_then(|l| l.trim().strip_prefix("Explanation:"))
        .ok_or_else(|| err(i, "expected `Explanation: …`"))?;
    let mut explanation = vec![first.trim().to_string()];
    i += 1;
    while i < lines.len() && lines[i].trim() != "Actor Vector:" {
        explanation.push(lines[i].trim_end().to_string());
        i += 1;
    }
    if i == lines.len() {
        return Err(err(i.saturating_sub(1), "no `Actor Vector:` line"));
    }
    i += 1;
    let mut agents = Vec::new();
    while i < lines.len() && lines[i].trim() != "Map Vector:" {
        if lines[i].trim().is_empty() {
            i += 1;
            continue;
        }
        let (name, v) = entry(lines[i]).ok_or_else(|| err(i, "expected `- 'Vn': [8 integers]`"))?;
        let expected = format!("V{}", agents.len() + 1);
        if name != expected {
            return Err(err(i, &format!("expected agent {expected}")));
        }
        if v.len() != 8 {
            return Err(err(i, &format!("an agent vector has 8 integers, found {}", v.len())));
        }
        agents.push(agent_from_ints(&v).map_err(|m| err(i, &m))?);
        i += 1;
    }
    if i == lines.len() {
        return Err(err(i.saturating_sub(1), "no `Map Vector:` line"));
    }
    i += 1;
    skip_blank(&mut i);
    let (name, m) = lines.get(i).and_then(|l| entry(l)).ok_or_else(|| err(i, "expected `- 'Map': [6 integers]`"))?;
    if name != "Map" || m.len() != 6 {
        return Err(err(i, "expected `- 'Map': [6 integers]`"));
    }
    let map = map_from_ints(&m);
    let map_line = i;
    i += 1;
    skip_blank(&mut i);
    if i < lines.len() {
        return Err(err(i, "unexpected text after the map vector"));
    }
    let z = Z { agents, map, bins };
    z.validate().map_err(|e| err(map_line, &e.to_string()))?;
    while explanation.last().is_some_and(|l| l.trim().is_empty()) {
        explanation.pop();
    }
    Ok((summary, explanation.join("\n"), z))
}

/// An agent row from its 8 integers (ranges of the categorical columns checked here, bins by
/// [`Z::validate`]).
pub fn agent_from_ints(v: &[i32]) -> Result<AgentVector, String> {
    if v.len() != 8 {
        return Err(format!("an agent vector has 8 integers, found {}", v.len()));
    }
    let quadrant =
        if v[0] == -1 { None } else { Some(Quadrant::from_id(v[0]).ok_or("quadrant must be -1 (ego) or 0..3")?) };
    let direction = Direction::from_id(v[2]).ok_or("direction must be 0..3")?;
    let mut actions = [None; 4];
    for (slot, id) in actions.iter_mut().zip(&v[4..8]) {
        *slot = if *id == -1 { None } else { Some(Action::from_id(*id).ok_or("actions must be -1 or 0..7")?) };
    }
    Ok(AgentVector { quadrant, distance_bin: v[1], direction, speed_bin: v[3], actions })
}

/// The map vector from its 6 integers (the caller checks there are 6).
pub fn map_from_ints(m: &[i32]) -> MapVector {
    MapVector {
        same_direction_lanes: m[0],
        opposite_direction_lanes: m[1],
        perpendicular_up_lanes: m[2],
        perpendicular_down_lanes: m[3],
        intersection_distance_bin: m[4],
        ego_lane: m[5],
    }
}

fn list(values: &[i32]) -> String {
    format!("[{}]", values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", "))
}

/// Prints z in the interpreter format.
pub fn print_lctgen(summary: &str, explanation: &str, z: &Z) -> String {
    let mut out = format!("Summary: {summary}\nExplanation: {explanation}\nActor Vector:\n");
    for (i, a) in z.agents.iter().enumerate() {
        out.push_str(&format!("- 'V{}': {}\n", i + 1, list(&a.to_ints())));
    }
    out.push_str(&format!("Map Vector:\n- 'Map': {}\n", list(&z.map.to_ints())));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = "Summary: V2 runs into the ego from the right at an intersection.
Explanation: - V1 (ego) drives straight at 11 m/s.
- V2 comes from the right, 30 m ahead, heading left, at 12 m/s.
- Map: two lanes each way, an intersection 25 m ahead.
Actor Vector:
- 'V1': [-1, 0, 0, 4, 4, 4, 4, 4]
- 'V2': [3, 6, 2, 4, 4, 4, 4, 4]
Map Vector:
- 'Map': [2, 2, 2, 2, 5, 1]
";

    #[test]
    fn round_trips() {
        let (summary, explanation, z) = parse_lctgen(EXAMPLE, Bins::TEXT).unwrap();
        assert_eq!(z.agents.len(), 2);
        assert_eq!(z.agents[1].quadrant, Some(Quadrant::FrontRight));
        assert_eq!(print_lctgen(&summary, &explanation, &z), EXAMPLE);
    }

    #[test]
    fn malformed_lines_are_named() {
        let cases = [
            (EXAMPLE.replace("'V2': [3, 6, 2, 4, 4, 4, 4, 4]", "'V2': [3, 6, 2, 4, 4, 4, 4]"), 7, "8 integers"),
            (EXAMPLE.replace("'V2'", "'V3'"), 7, "expected agent V2"),
            (EXAMPLE.replace("[3, 6, 2, 4,", "[3, 6, 9, 4,"), 7, "direction"),
            (EXAMPLE.replace("[3, 6, 2, 4,", "[3, x, 2, 4,"), 7, "8 integers"),
            (EXAMPLE.replace("Summary:", "Summery:"), 1, "Summary"),
            (EXAMPLE.replace("- 'Map': [2, 2, 2, 2, 5, 1]", "- 'Map': [0, 2, 2, 2, 5, 1]"), 9, "same-direction"),
            (EXAMPLE.replace("Map Vector:\n- 'Map': [2, 2, 2, 2, 5, 1]\n", ""), 7, "Map Vector"),
        ];
        for (text, line, needle) in cases {
            let e = parse_lctgen(&text, Bins::TEXT).unwrap_err();
            assert_eq!(e.line, line, "{e}");
            assert!(e.to_string().contains(needle), "{e}");
        }
    }
}
