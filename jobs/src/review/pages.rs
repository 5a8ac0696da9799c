//! The two pages of the review app, for the server and for the static export alike: HTML
//! templates with the data inlined as JSON, so a page needs nothing else to show itself.

use serde::Serialize;
use serde_json::{Value, json};

use super::catalog::{Catalog, Entry};
use super::decisions::Decisions;

const CSS: &str = include_str!("assets/review.css");
const GALLERY_HTML: &str = include_str!("assets/gallery.html");
const GALLERY_JS: &str = include_str!("assets/gallery.js");
const SCENARIO_HTML: &str = include_str!("assets/scenario.html");
const SCENARIO_JS: &str = include_str!("assets/scenario.js");

/// Frame size of the scenario page and of the thumbnails, pixels.
pub const FRAME_PX: u32 = 640;
pub const THUMB_PX: u32 = 320;

/// JSON safe inside a `<script>` element: `</` never appears in it.
fn script_json(value: &impl Serialize) -> String {
    serde_json::to_string(value).expect("page data serialises").replace("</", "<\\/")
}

fn fill(template: &str, js: &str, data: &impl Serialize) -> String {
    template.replace("/*CSS*/", CSS).replace("/*JS*/", js).replace("/*DATA*/", &script_json(data))
}

/// The session a page belongs to: the server's token (none in an export: read-only pages) and
/// the reviewer name given on the command line.
pub struct Session<'a> {
    pub token: Option<&'a str>,
    pub reviewer: Option<&'a str>,
}

fn decision_json(decisions: &Decisions, id: &str) -> Value {
    decisions.latest().get(id).map_or(Value::Null, |row| json!(row))
}

/// The gallery of `entries` and the latest decision of each reviewed scenario.
pub fn gallery(location: &str, entries: &[&Entry], decisions: &Decisions, session: &Session) -> String {
    let latest: serde_json::Map<String, Value> =
        decisions.latest().into_iter().map(|(id, row)| (id, json!(row))).collect();
    let data = json!({
        "location": location,
        "entries": entries,
        "decisions": latest,
        "token": session.token,
    });
    fill(GALLERY_HTML, GALLERY_JS, &data)
}

/// A scenario's page: its facts, its frames as inline SVG over one background, its decision.
/// `None` when the scenario cannot be drawn (its scene is missing from the output).
pub fn scenario(catalog: &Catalog, entry: &Entry, decisions: &Decisions, session: &Session) -> Option<String> {
    let animation = catalog.animation(entry, FRAME_PX)?;
    let data = json!({
        "location": catalog.location,
        "entry": entry,
        "background": animation.background.to_svg(),
        "frames": animation.frames.iter().map(|f| f.to_svg()).collect::<Vec<_>>(),
        "impact_frame": animation.impact_frame,
        "dt_s": animation.dt_s,
        "decision": decision_json(decisions, &entry.scenario_id),
        "token": session.token,
        "reviewer": session.reviewer,
    });
    Some(fill(SCENARIO_HTML, SCENARIO_JS, &data))
}

/// A gallery thumbnail: the frame of first contact (else the middle one) over the background.
pub fn thumbnail(catalog: &Catalog, entry: &Entry) -> Option<Vec<u8>> {
    let animation = catalog.animation(entry, THUMB_PX)?;
    let index = animation.impact_frame.unwrap_or(animation.frames.len() / 2);
    let mut still = animation.still(index);
    // The card says in text what the frame's title would; at thumbnail size it cannot be read.
    still.items.retain(|item| !matches!(item, operators::render::Item::Text { .. }));
    still.to_png().ok()
}
