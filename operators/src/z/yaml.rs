//! z as YAML, for the `structured` interpreter: the same integers as LCTGen's text format,
//! in a file a person writes by hand.
//!
//! ```yaml
//! summary: A car from the right strikes the ego at an intersection.
//! explanation: [V1 is the ego, V2 comes from the right]   # optional
//! bins: text          # text: 5 m / 2.5 m/s bins (default); model: LCTGen's 20 m / 2.5 m/s
//! agents:             # ego first: [quadrant, distance, direction, speed, a1, a2, a3, a4]
//!   - [-1, 0, 0, 4, 4, 4, 4, 4]
//!   - [0, 4, 3, 4, 4, 4, 4, 4]
//! map: [2, 2, 1, 1, 3, 1]
//! ```

use serde::Deserialize;

use super::text::{agent_from_ints, map_from_ints};
use super::{Bins, Z};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Document {
    summary: String,
    #[serde(default)]
    explanation: Vec<String>,
    #[serde(default)]
    bins: Option<String>,
    agents: Vec<Vec<i32>>,
    map: Vec<i32>,
}

/// Parses YAML z into (summary, explanation lines, z in [`Bins::TEXT`]); errors name the line
/// or the agent.
pub fn parse_yaml(text: &str) -> Result<(String, Vec<String>, Z), String> {
    let doc: Document = serde_norway::from_str(text).map_err(|e| match e.location() {
        Some(at) => format!("YAML line {}, column {}: {e}", at.line(), at.column()),
        None => format!("YAML: {e}"),
    })?;
    let bins = match doc.bins.as_deref() {
        None | Some("text") => Bins::TEXT,
        Some("model") => Bins::MODEL,
        Some(other) => return Err(format!("bins: {other:?}; use text or model")),
    };
    let agents = doc
        .agents
        .iter()
        .enumerate()
        .map(|(i, v)| agent_from_ints(v).map_err(|m| format!("agent V{}: {m}", i + 1)))
        .collect::<Result<Vec<_>, _>>()?;
    if doc.map.len() != 6 {
        return Err(format!("map: 6 integers, found {}", doc.map.len()));
    }
    let z = Z { agents, map: map_from_ints(&doc.map), bins };
    z.validate().map_err(|e| e.to_string())?;
    Ok((doc.summary, doc.explanation, z.rebin(Bins::TEXT)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "summary: A car from the right strikes the ego.\nagents:\n  - [-1, 0, 0, 4, 4, 4, 4, 4]\n  - [0, 4, 3, 4, 4, 4, 4, 4]\nmap: [2, 2, 1, 1, 3, 1]\n";

    #[test]
    fn yaml_z_reads_and_errors_name_the_place() {
        let (summary, explanation, z) = parse_yaml(DOC).unwrap();
        assert_eq!(summary, "A car from the right strikes the ego.");
        assert!(explanation.is_empty());
        assert_eq!(z.agents.len(), 2);
        assert_eq!(z.agents[1].to_ints(), [0, 4, 3, 4, 4, 4, 4, 4]);
        assert_eq!(z.map.to_ints(), [2, 2, 1, 1, 3, 1]);

        let model = DOC.replace("agents:", "bins: model\nagents:").replace("[0, 4, 3,", "[0, 3, 3,");
        assert_eq!(parse_yaml(&model).unwrap().2.agents[1].distance_bin, 12, "20 m bins become the text's 5 m");
        let error = parse_yaml(&DOC.replace("[0, 4, 3, 4,", "[0, 4, 9, 4,")).unwrap_err();
        assert!(error.contains("agent V2") && error.contains("direction"), "{error}");
        let error = parse_yaml(&DOC.replace("map:", "mapp:")).unwrap_err();
        assert!(error.contains("line"), "{error}");
        assert!(parse_yaml("summary: x\nagents: []\nmap: [1, 0, 0, 0, -1, 1]\n").unwrap_err().contains("no agents"));
    }
}
