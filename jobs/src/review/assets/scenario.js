// A scenario page: its 5 s played from the frames `render` draws, its facts, and the review
// keys. Decisions go to the server as POSTs carrying the session's token; a static export has no
// token and shows the decisions read-only.
const byId = (id) => document.getElementById(id);
const entry = DATA.entry;
const root = "../../";
let index = 0, playing = true, timer = null;

byId("title").textContent = `${entry.scenario_id} (${entry.dataset}, ${entry.origin})`;
byId("where").textContent = DATA.location;
byId("background").innerHTML = DATA.background;
byId("prompt").textContent = entry.prompt_text;
byId("z").textContent = entry.z_text || "(a logged scene: no z)";
const facts = [
  ["outcome", entry.outcome.replaceAll("_", " ") + (entry.split ? ` (${entry.split} split)` : "")],
  ["map", entry.map_id],
  ["intended side", entry.intended_side ?? "none"],
  ["measured side", entry.measured_side ?? "no contact"],
  ["road", entry.intersection === null ? "logged scene" : entry.intersection ? "intersection" : "open road"],
  ["feasible trajectories", entry.feasible_trajectories ?? "not scored"],
  ["best trajectory (green)", entry.best ? `#${entry.best[0]}: PDM score ${entry.best[1].toFixed(3)}` : "–"],
  ["worst trajectory (red)", entry.worst ? `#${entry.worst[0]}: PDM score ${entry.worst[1].toFixed(3)}` : "–"],
];
const outcome = document.createElement("table");
for (const [name, value] of facts) outcome.insertRow().append(...[name, String(value)].map((text) => Object.assign(document.createElement("td"), { textContent: text })));
byId("outcome").appendChild(outcome);
const measures = byId("measures");
measures.insertRow().append(...["agent", "role", "lane dev. m", "heading dev. °", "first contact s", "side", "z mismatches"].map((t) => Object.assign(document.createElement("th"), { textContent: t })));
for (const m of entry.measures) {
  const cells = [m.agent, m.role, m.max_lane_deviation_m.toFixed(2), m.max_heading_deviation_deg.toFixed(1), m.first_collision_s?.toFixed(1) ?? "–", m.impact_side ?? "–", m.z_mismatches.join(", ") || "–"];
  measures.insertRow().append(...cells.map((text) => Object.assign(document.createElement("td"), { textContent: String(text) })));
}
byId("reasons").textContent = entry.step1_reasons.length ? "step 1 rejected it: " + entry.step1_reasons.join("; ") : "";

const scrub = byId("scrub");
scrub.max = DATA.frames.length - 1;
function show(i) {
  index = (i + DATA.frames.length) % DATA.frames.length;
  byId("frame").innerHTML = DATA.frames[index];
  scrub.value = index;
  byId("time").textContent = `t = ${(index * DATA.dt_s).toFixed(1)} s`;
  document.body.dataset.frame = index;
}
function play(on) {
  playing = on;
  byId("play").textContent = on ? "pause" : "play";
  clearInterval(timer);
  if (on) timer = setInterval(() => show(index + 1), DATA.dt_s * 1000);
}
byId("play").addEventListener("click", () => play(!playing));
scrub.addEventListener("input", () => { play(false); show(Number(scrub.value)); });
if (DATA.impact_frame !== null) {
  byId("to-impact").hidden = false;
  byId("to-impact").addEventListener("click", () => { play(false); show(DATA.impact_frame); });
}
show(0);
play(true);

function describe(decision) {
  const state = byId("review-state");
  state.className = decision ? decision.decision : "";
  state.textContent = !decision ? "not reviewed"
    : `${decision.decision === "accept" ? "accepted" : "rejected"} by ${decision.reviewer}` + (decision.reason ? `: ${decision.reason}` : "");
}
describe(DATA.decision);

const queue = JSON.parse(sessionStorage.getItem("collisiongen-review-queue") || "[]");
function go(step) {
  const here = queue.indexOf(entry.path);
  const target = here < 0 ? null : queue[here + step];
  if (target) location.href = root + target + "index.html";
}

const reviewer = byId("reviewer");
reviewer.value = localStorage.getItem("collisiongen-reviewer") || DATA.reviewer || "";
reviewer.addEventListener("change", () => localStorage.setItem("collisiongen-reviewer", reviewer.value.trim()));
async function decide(decision) {
  const name = reviewer.value.trim();
  if (!name) { byId("review-error").textContent = "name yourself first (the field above)"; reviewer.focus(); return; }
  localStorage.setItem("collisiongen-reviewer", name);
  const body = { scenario_id: entry.scenario_id, decision, reason: decision === "reject" ? byId("reason").value.trim() : "", reviewer: name };
  const response = await fetch(root + "api/review", { method: "POST", headers: { "content-type": "application/json", "x-review-token": DATA.token }, body: JSON.stringify(body) });
  const answer = await response.json().catch(() => ({ error: response.statusText }));
  if (!response.ok) { byId("review-error").textContent = answer.error || response.statusText; return; }
  byId("review-error").textContent = "";
  describe(answer);
}
if (DATA.token) {
  byId("accept").addEventListener("click", () => decide("accept"));
  byId("reject").addEventListener("click", () => decide("reject"));
  byId("next").addEventListener("click", () => go(1));
} else {
  byId("review-controls").hidden = true;
}

document.addEventListener("keydown", (event) => {
  const typing = event.target instanceof HTMLInputElement;
  if (typing) {
    if (event.target.id === "reason" && event.key === "Enter") { event.preventDefault(); decide("reject"); event.target.blur(); }
    if (event.key === "Escape") event.target.blur();
    return;
  }
  const actions = {
    " ": () => play(!playing),
    ArrowRight: () => { play(false); show(index + 1); },
    ArrowLeft: () => { play(false); show(index - 1); },
    i: () => DATA.impact_frame !== null && (play(false), show(DATA.impact_frame)),
    a: () => DATA.token && decide("accept"),
    r: () => DATA.token && byId("reason").focus(),
    n: () => go(1),
    p: () => go(-1),
    g: () => { location.href = root + "index.html"; },
  };
  const action = actions[event.key];
  if (action) { event.preventDefault(); action(); }
});
