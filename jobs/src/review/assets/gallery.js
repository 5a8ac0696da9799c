// The gallery: filters over the run's scenarios, cards linking to each scenario's page. The
// filtered order becomes the review queue the scenario pages step through with n / p.
const PAGE = 60;
const byId = (id) => document.getElementById(id);
const filters = ["outcome", "origin", "intended", "measured", "road", "feasible", "review"];
let shown = PAGE;

function options(select, values) {
  for (const value of [...new Set(values.filter((v) => v))].sort()) {
    const option = document.createElement("option");
    option.value = option.textContent = value;
    select.appendChild(option);
  }
}

function matches(entry, f) {
  const decision = DATA.decisions[entry.scenario_id];
  if (f.outcome === "dc" && !(entry.dataset === "collision" && entry.outcome === "in_dataset")) return false;
  if (f.outcome === "dr" && !(entry.dataset === "regular" && entry.outcome === "in_dataset")) return false;
  if (!["dc", "dr", "all"].includes(f.outcome) && entry.outcome !== f.outcome) return false;
  if (f.origin && entry.origin !== f.origin) return false;
  if (f.intended && entry.intended_side !== f.intended) return false;
  if (f.measured && entry.measured_side !== f.measured) return false;
  if (f.road === "intersection" && entry.intersection !== true) return false;
  if (f.road === "open" && entry.intersection !== false) return false;
  if (Number(f.feasible) > 0 && !((entry.feasible_trajectories ?? -1) >= Number(f.feasible))) return false;
  if (f.review === "none" && decision) return false;
  if ((f.review === "accept" || f.review === "reject") && (!decision || decision.decision !== f.review)) return false;
  return true;
}

function card(entry) {
  const decision = DATA.decisions[entry.scenario_id];
  const link = document.createElement("a");
  link.className = "card";
  link.href = entry.path + "index.html";
  link.dataset.id = entry.scenario_id;
  const picture = document.createElement("img");
  picture.loading = "lazy";
  picture.alt = "scenario " + entry.scenario_id;
  picture.src = entry.path + "thumb.png";
  const facts = document.createElement("div");
  facts.className = "facts";
  const sides = entry.intended_side ? `${entry.intended_side} → ${entry.measured_side ?? "no contact"}` : entry.map_id;
  const feasible = entry.feasible_trajectories === null ? "not scored" : `${entry.feasible_trajectories} feasible`;
  facts.innerHTML = `<div class="id"></div><div class="what"></div><div class="more"></div>`;
  facts.querySelector(".id").textContent = entry.scenario_id;
  facts.querySelector(".what").textContent = `${entry.origin} · ${sides}`;
  facts.querySelector(".more").textContent = `${feasible}${entry.intersection ? " · intersection" : ""} `;
  if (decision) {
    const badge = document.createElement("span");
    badge.className = "badge " + decision.decision;
    badge.textContent = decision.decision === "accept" ? "accepted" : "rejected";
    facts.querySelector(".more").appendChild(badge);
  }
  link.append(picture, facts);
  return link;
}

function render() {
  const f = Object.fromEntries(filters.map((name) => [name, byId("f-" + name).value]));
  const selected = DATA.entries.filter((entry) => matches(entry, f));
  sessionStorage.setItem("collisiongen-review-queue", JSON.stringify(selected.map((e) => e.path)));
  sessionStorage.setItem("collisiongen-review-filters", JSON.stringify(f));
  byId("count").textContent = `${selected.length} of ${DATA.entries.length} scenarios match`;
  const cards = byId("cards");
  cards.replaceChildren(...selected.slice(0, shown).map(card));
  byId("more").hidden = selected.length <= shown;
}

byId("where").textContent = DATA.location + (DATA.token ? "" : " (static export: read-only)");
options(byId("f-origin"), DATA.entries.map((e) => e.origin));
options(byId("f-intended"), DATA.entries.map((e) => e.intended_side));
options(byId("f-measured"), DATA.entries.map((e) => e.measured_side));
const saved = JSON.parse(sessionStorage.getItem("collisiongen-review-filters") || "{}");
for (const name of filters) {
  if (saved[name] !== undefined) byId("f-" + name).value = saved[name];
  for (const event of ["input", "change"]) byId("f-" + name).addEventListener(event, () => { shown = PAGE; render(); });
}
byId("more").addEventListener("click", () => { shown += PAGE; render(); });
render();
