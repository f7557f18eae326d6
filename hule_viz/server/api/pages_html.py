"""The HTML of the classroom's plain pages (:mod:`.pages`): the join form and the dashboard.

``{{name}}`` marks are replaced by JSON values (``<`` escaped) when a page is served.
"""

from __future__ import annotations

__all__ = ["JOIN_HTML", "TEACHER_HTML"]

_STYLE = """<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body{font-family:system-ui,sans-serif;margin:1rem;color:#222;max-width:80rem}
input,select,button{font-size:1rem;padding:.4rem .6rem;margin:.2rem}
table{border-collapse:collapse;width:100%;font-size:.9rem}
th,td{border-bottom:1px solid #ddd;padding:.3rem .4rem;text-align:left}
tr.row{cursor:pointer} tr.row:hover{background:#eef4ff} tr.on{background:#dde8ff}
.passive{color:#1a7f37}.active{color:#c62828}.cut{color:#e65100}.diverged{color:#c62828}
#msg{color:#c62828;min-height:1.2em} .code{font-size:2rem;letter-spacing:.3rem;font-weight:bold}
</style>"""

JOIN_HTML = (
    """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>Join the class</title>"""
    + _STYLE
    + """</head><body><h2>Join the class</h2>
<form id="f"><label>Code <input id="code" name="code" maxlength="16" autocomplete="off"
 required></label><br><label>Your name <input id="name" name="name" maxlength="40" required>
</label><br><button type="submit">Join</button></form><p id="msg"></p>
<script>
const LIVE = {{live}};
document.getElementById("code").value = {{code}};
document.getElementById("f").addEventListener("submit", async (e) => {
  e.preventDefault();
  const msg = document.getElementById("msg");
  msg.textContent = "";
  const r = await fetch("/api/classroom/join", {method: "POST",
    headers: {"Content-Type": "application/json"},
    body: JSON.stringify({code: document.getElementById("code").value,
                          name: document.getElementById("name").value})});
  const j = await r.json().catch(() => ({}));
  if (!r.ok) { msg.textContent = j.message || ("refused: " + r.status); return; }
  sessionStorage.setItem("hule_token", j.token);
  location.href = LIVE;
});
</script></body></html>"""
)

TEACHER_HTML = (
    """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>Teacher</title>"""
    + _STYLE
    + """</head><body><h2>The class</h2>
<div style="display:flex;gap:2rem;flex-wrap:wrap;align-items:center">
<div>Join code <div class="code" id="code">…</div><div id="join"></div>
<div id="lan"></div></div><div id="qr"></div></div>
<p><select id="preset"></select><button id="push">Push preset to all</button>
<select id="lesson"></select><label><input type="checkbox" id="then"> next step</label>
<button id="pushl">Push lesson to all</button>
<button id="reset">Reset all</button><button id="lock">Lock sliders</button>
<button id="unlock">Unlock sliders</button>
<a id="proj" target="_blank">Open the projector view</a> ·
<a id="live" target="_blank">My own sandbox</a></p>
<p id="msg"></p>
<table><thead><tr><th>name</th><th>sandbox</th><th>plant</th><th>element</th>
<th>k_e [N/m]</th><th>b_e [N s/m]</th><th>m_d [kg]</th><th>light</th><th>E_c [mJ]</th>
<th>E_meas [mJ]</th><th>f_c [N]</th><th>last activity</th><th></th></tr></thead>
<tbody id="rows"></tbody></table>
<script>
const LIVE = {{live}}, PROJECTOR = {{projector}};
const q = new URLSearchParams(location.search);
if (q.get("token")) { sessionStorage.setItem("hule_teacher", q.get("token"));
  history.replaceState(null, "", location.pathname); }
const TOKEN = sessionStorage.getItem("hule_teacher");
const H = {"Authorization": "Bearer " + TOKEN, "Content-Type": "application/json"};
const msg = (t) => { document.getElementById("msg").textContent = t || ""; };
async function api(method, path, body) {
  const r = await fetch(path, {method, headers: H,
    body: body === undefined ? undefined : JSON.stringify(body)});
  const j = r.status === 204 ? {} : await r.json().catch(() => ({}));
  if (!r.ok) { msg(j.message || ("refused: " + r.status)); throw new Error(j.message); }
  return j;
}
const fmt = (x, k) => (x === null || x === undefined) ? "" :
  (typeof x === "number" ? (x * (k || 1)).toFixed(k ? 2 : 1) : String(x));
function ago(t) { const s = Date.now() / 1000 - t; return s < 60 ? s.toFixed(0) + " s ago" :
  (s / 60).toFixed(0) + " min ago"; }
async function info() {
  const i = await api("GET", "/api/classroom");
  document.getElementById("code").textContent = i.join_code;
  document.getElementById("join").textContent = i.join_url || "";
  document.getElementById("lan").textContent = (i.lan_urls || []).join("  ");
  if (i.qr_svg) document.getElementById("qr").innerHTML = i.qr_svg;
  for (const [id, items] of [["preset", i.presets || []], ["lesson", i.lessons || []]]) {
    const sel = document.getElementById(id); sel.innerHTML = "";
    for (const it of items) { const o = document.createElement("option");
      o.value = it.id; o.textContent = it.name; sel.appendChild(o); }
  }
  document.getElementById("proj").href = PROJECTOR + "?token=" + encodeURIComponent(TOKEN);
  document.getElementById("live").href = LIVE;
}
function cell(tr, text, cls) { const td = document.createElement("td");
  td.textContent = text; if (cls) td.className = cls; tr.appendChild(td); return td; }
async function rows() {
  let list; try { list = await api("GET", "/api/classroom/students"); } catch (e) { return; }
  const tb = document.getElementById("rows"); tb.innerHTML = "";
  for (const s of list) {
    const tr = document.createElement("tr"); tr.className = "row" + (s.projected ? " on" : "");
    tr.dataset.session = s.session || "";
    cell(tr, s.name + (s.locked ? " (locked)" : "")); cell(tr, s.session || "");
    cell(tr, s.plant || ""); cell(tr, s.element || ""); cell(tr, fmt(s.k_e));
    cell(tr, fmt(s.b_e)); cell(tr, fmt(s.m_d, 1));
    const l = s.light || {}; cell(tr, l.state || "", l.state).title = l.text || "";
    cell(tr, fmt(s.E_c, 1000)); cell(tr, fmt(s.E_meas, 1000)); cell(tr, fmt(s.f_c));
    cell(tr, ago(s.last_seen));
    const b = document.createElement("button"); b.textContent = "Free"; b.className = "free";
    b.onclick = async (e) => { e.stopPropagation();
      if (confirm("Free " + s.session + " (" + s.name + ")?"))
        await api("DELETE", "/api/classroom/sandboxes/" + s.session).then(rows); };
    const td = document.createElement("td"); td.appendChild(b); tr.appendChild(td);
    tr.onclick = () => api("PUT", "/api/classroom/projector", {session: s.session}).then(rows);
    tb.appendChild(tr);
  }
}
const done = (r) => msg(r.failed && Object.keys(r.failed).length ?
  "not applied: " + JSON.stringify(r.failed) : "applied to " + (r.applied || []).length);
document.getElementById("push").onclick = () => api("POST", "/api/classroom/push",
  {preset: document.getElementById("preset").value}).then(done);
document.getElementById("pushl").onclick = () => api("POST", "/api/classroom/push",
  {lesson: document.getElementById("lesson").value,
   then: document.getElementById("then").checked}).then(done);
document.getElementById("reset").onclick = () => api("POST", "/api/classroom/reset", {})
  .then(done);
document.getElementById("lock").onclick = () => api("POST", "/api/classroom/lock",
  {locked: true}).then(() => { msg("locked"); rows(); });
document.getElementById("unlock").onclick = () => api("POST", "/api/classroom/lock",
  {locked: false}).then(() => { msg("unlocked"); rows(); });
info().then(rows); setInterval(rows, 1000);
</script></body></html>"""
)
