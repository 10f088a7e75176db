//! `swarmtrack view RUN_DIR`: a self-contained `replay.html` that animates
//! a run from its `trace.jsonl`.
//!
//! The page carries the trace as JSON inside the file and draws it with
//! inline script into SVG: the regions (filled per agent), the targets
//! (coloured by the region holding them), the agents, a step slider, a
//! play/pause button and the cost curve with a marker at the current step.
//! Its Content-Security-Policy (`default-src 'none'`) forbids every fetch,
//! so opening it makes no network request.
//!
//! The field is drawn in world coordinates: an agent at `[E, N]` is a
//! circle with `cx = E` and `cy = -N` (the SVG `y` axis points down), so
//! the drawn positions can be compared with the trace directly.

use crate::record::{StepRecord, Summary};
use crate::runner::RunError;
use serde::Serialize;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use swarmtrack_core::Area;

fn io(path: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::Io { path: path.display().to_string(), message: e.to_string() }
}

/// One step as the page needs it.
#[derive(Serialize)]
struct Frame {
    k: usize,
    cost: f64,
    agents: Vec<[f64; 2]>,
    altitudes: Vec<f64>,
    /// Per agent, whether it is out of the team (empty: everyone is in).
    away: Vec<bool>,
    targets: Vec<[f64; 2]>,
    assignment: Vec<Option<usize>>,
    regions: Vec<Vec<Vec<[f64; 2]>>>,
}

#[derive(Serialize)]
struct ReplayData {
    name: String,
    area: [f64; 4],
    palette: Vec<String>,
    frames: Vec<Frame>,
}

/// Reads the step records of a `trace.jsonl`.
///
/// # Errors
/// [`RunError::Io`] when the file cannot be read or a line is not a step
/// record (the message gives the line number).
pub fn read_trace(path: &Path) -> Result<Vec<StepRecord>, RunError> {
    let file = std::fs::File::open(path).map_err(|e| io(path, e))?;
    let mut records = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| io(path, e))?;
        if line.trim().is_empty() {
            continue;
        }
        let r: StepRecord =
            serde_json::from_str(&line).map_err(|e| io(path, format!("line {}: not a step record: {e}", i + 1)))?;
        records.push(r);
    }
    Ok(records)
}

/// Writes `RUN_DIR/replay.html` from `RUN_DIR/trace.jsonl` (and the name
/// and area from `RUN_DIR/summary.json` when it is there; otherwise the
/// area is the bounding box of everything drawn).
///
/// # Errors
/// [`RunError::Io`] when the trace is missing, empty or unreadable, or the
/// page cannot be written.
pub fn write_replay(run_dir: &Path) -> Result<PathBuf, RunError> {
    let trace = run_dir.join("trace.jsonl");
    if !trace.is_file() {
        return Err(io(&trace, "no trace here: RUN_DIR must be a directory written by `swarmtrack run`"));
    }
    let records = read_trace(&trace)?;
    if records.is_empty() {
        return Err(io(&trace, "the trace has no steps"));
    }
    let summary: Option<Summary> =
        std::fs::read_to_string(run_dir.join("summary.json")).ok().and_then(|s| serde_json::from_str(&s).ok());
    let name = summary
        .as_ref()
        .map(|s| s.scenario.clone())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| run_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
    let area = summary.as_ref().map(|s| s.area).unwrap_or_else(|| bounding_area(&records));
    let frames: Vec<Frame> = records
        .into_iter()
        .map(|r| Frame {
            k: r.k,
            cost: r.cost,
            agents: r.agents.iter().map(|a| [a[0], a[1]]).collect(),
            altitudes: r.agents.iter().map(|a| a[2]).collect(),
            away: r.active.iter().map(|on| !on).collect(),
            targets: r.targets,
            assignment: r.assignment,
            regions: r.regions,
        })
        .collect();
    let data = ReplayData {
        name: name.clone(),
        area: [area.e_min, area.e_max, area.n_min, area.n_max],
        palette: (0..crate::palette::RGB.len()).map(crate::palette::hex).collect(),
        frames,
    };
    // non-finite costs (a step without any plan) are written as null
    let json = serde_json::to_string(&data).map_err(|e| io(&trace, e))?;
    let page = page(&name, &area, &json);
    let out = run_dir.join("replay.html");
    std::fs::write(&out, page).map_err(|e| io(&out, e))?;
    Ok(out)
}

fn bounding_area(records: &[StepRecord]) -> Area {
    let (mut e0, mut e1, mut n0, mut n1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut add = |e: f64, n: f64| {
        if e.is_finite() && n.is_finite() {
            e0 = e0.min(e);
            e1 = e1.max(e);
            n0 = n0.min(n);
            n1 = n1.max(n);
        }
    };
    for r in records {
        r.agents.iter().for_each(|a| add(a[0], a[1]));
        r.targets.iter().for_each(|t| add(t[0], t[1]));
        r.regions.iter().flatten().flatten().for_each(|p| add(p[0], p[1]));
    }
    if !(e0.is_finite() && e1 > e0 && n1 > n0) {
        return Area::default();
    }
    Area { e_min: e0, e_max: e1, n_min: n0, n_max: n1 }
}

/// Escapes text for HTML element content and attribute values.
fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn page(name: &str, area: &Area, json: &str) -> String {
    // `</` inside the JSON would close the script element; `<\/` is the
    // same JSON string
    let json = json.replace("</", "<\\/");
    let title = escape_html(name);
    let (w, h) = (area.width(), area.height());
    let pad = 0.03 * w.max(h);
    let view_box = format!("{} {} {} {}", area.e_min - pad, -area.n_max - pad, w + 2.0 * pad, h + 2.0 * pad);
    let unit = 0.006 * w.max(h);
    PAGE.replace("{{TITLE}}", &title)
        .replace("{{VIEWBOX}}", &view_box)
        .replace("{{UNIT}}", &format!("{unit}"))
        .replace("{{DATA}}", &json)
}

const PAGE: &str = r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'">
<title>{{TITLE}}: replay</title>
<style>
body { font-family: sans-serif; margin: 16px; color: #222; }
h1 { font-size: 18px; margin: 0 0 8px 0; }
#controls { display: flex; gap: 12px; align-items: center; margin-bottom: 8px; }
#step { width: 420px; }
#field { width: 640px; height: 640px; border: 1px solid #999; background: #fff; }
#cost { width: 640px; height: 200px; border: 1px solid #999; background: #fff; display: block; margin-top: 8px; }
.area { fill: none; stroke: #000; }
.agent { stroke: #000; }
.caption { font-size: 12px; color: #555; }
</style>
</head>
<body>
<h1>{{TITLE}}</h1>
<div id="controls">
<button id="play" type="button">play</button>
<input id="step" type="range" min="0" max="0" value="0" step="1" aria-label="time step">
<span id="label">k = 0</span>
</div>
<svg id="field" xmlns="http://www.w3.org/2000/svg" viewBox="{{VIEWBOX}}" preserveAspectRatio="xMidYMid meet">
<g id="regions"></g>
<rect id="area" class="area"></rect>
<g id="targets"></g>
<g id="agents"></g>
</svg>
<svg id="cost" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 640 200" preserveAspectRatio="none">
<polyline id="cost-line" fill="none" stroke="#1f77b4" stroke-width="1.5"></polyline>
<line id="cost-cursor" y1="0" y2="200" stroke="#999" stroke-dasharray="3,3"></line>
<circle id="marker" r="4" fill="#d62728"></circle>
<text id="cost-label" x="8" y="16" font-size="12"></text>
</svg>
<p class="caption">Regions filled per agent; targets (small dots) in the colour of the region holding them
(black: in none); agents as large circles with their index (hollow, dashed and "away" while out of the team). Below: cost J-bar (2.8) against k, the marker at the
shown step. East to the right, North up, metres.</p>
<script id="data" type="application/json">{{DATA}}</script>
<script>
(function () {
  "use strict";
  const data = JSON.parse(document.getElementById("data").textContent);
  const frames = data.frames;
  const unit = {{UNIT}};
  const NS = "http://www.w3.org/2000/svg";
  const colour = (i) => (i === null || i === undefined) ? "#000000" : data.palette[i % data.palette.length];
  const slider = document.getElementById("step");
  const label = document.getElementById("label");
  const play = document.getElementById("play");
  slider.max = String(frames.length - 1);
  const a = data.area;
  const area = document.getElementById("area");
  area.setAttribute("x", a[0]); area.setAttribute("y", -a[3]);
  area.setAttribute("width", a[1] - a[0]); area.setAttribute("height", a[3] - a[2]);

  // cost curve, scaled into the 640 x 200 box
  const costs = frames.map((f) => (typeof f.cost === "number" && isFinite(f.cost)) ? f.cost : null);
  const finite = costs.filter((c) => c !== null);
  const cmin = finite.length ? Math.min(...finite) : 0;
  const cmax = finite.length ? Math.max(...finite) : 1;
  const cx = (i) => frames.length > 1 ? 10 + 620 * i / (frames.length - 1) : 320;
  const cy = (c) => 190 - 170 * (cmax > cmin ? (c - cmin) / (cmax - cmin) : 0.5);
  document.getElementById("cost-line").setAttribute("points",
    costs.map((c, i) => c === null ? null : cx(i) + "," + cy(c)).filter((p) => p !== null).join(" "));

  function clear(g) { while (g.firstChild) { g.removeChild(g.firstChild); } }
  function el(name, attrs) {
    const e = document.createElementNS(NS, name);
    for (const [k, v] of Object.entries(attrs)) { if (v !== null && v !== undefined) { e.setAttribute(k, v); } }
    return e;
  }

  function render(i) {
    const f = frames[i];
    slider.value = String(i);
    label.textContent = "k = " + f.k;
    label.dataset.index = String(i);
    const regions = document.getElementById("regions");
    clear(regions);
    (f.regions || []).forEach((rings, j) => {
      rings.forEach((ring) => {
        regions.appendChild(el("polygon", {
          points: ring.map((p) => p[0] + "," + (-p[1])).join(" "),
          fill: colour(j), "fill-opacity": "0.25", stroke: colour(j), "stroke-width": unit * 0.3,
          class: "region", "data-agent": j,
        }));
      });
    });
    const targets = document.getElementById("targets");
    clear(targets);
    (f.targets || []).forEach((t, q) => {
      const owner = f.assignment ? f.assignment[q] : null;
      targets.appendChild(el("circle", { class: "target", cx: t[0], cy: -t[1], r: unit * 0.8, fill: colour(owner),
        "data-target": q }));
    });
    const agents = document.getElementById("agents");
    clear(agents);
    f.agents.forEach((p, j) => {
      const away = !!(f.away && f.away[j]);
      const c = el("circle", { class: away ? "agent away" : "agent", cx: p[0], cy: -p[1], r: unit * 2.2,
        fill: away ? "none" : colour(j), stroke: away ? "#6e6e6e" : null, "stroke-dasharray": away ? unit + "," + unit : null,
        "stroke-width": unit * 0.4, "data-agent": j });
      const tip = el("title", {});
      tip.textContent = "agent " + j + (away ? " (away, where it left)" : "") + ": E " + p[0].toFixed(2) + ", N " + p[1].toFixed(2) + ", h " + Number(f.altitudes[j]).toFixed(2);
      c.appendChild(tip);
      agents.appendChild(c);
      const t = el("text", { x: p[0] + unit * 2.6, y: -p[1] - unit * 2.6, "font-size": unit * 4, class: "agent-label" });
      t.textContent = away ? j + " away" : String(j);
      agents.appendChild(t);
    });
    const m = document.getElementById("marker");
    const c = costs[i];
    m.setAttribute("cx", cx(i)); m.setAttribute("cy", c === null ? 190 : cy(c));
    const cursor = document.getElementById("cost-cursor");
    cursor.setAttribute("x1", cx(i)); cursor.setAttribute("x2", cx(i));
    document.getElementById("cost-label").textContent =
      "cost J-bar at k = " + f.k + ": " + (c === null ? "none" : c.toExponential(4));
  }

  let timer = null;
  function stop() { if (timer !== null) { clearInterval(timer); timer = null; } play.textContent = "play"; }
  play.addEventListener("click", () => {
    if (timer !== null) { stop(); return; }
    if (Number(slider.value) >= frames.length - 1) { render(0); }
    play.textContent = "pause";
    timer = setInterval(() => {
      const next = Number(slider.value) + 1;
      if (next >= frames.length) { stop(); } else { render(next); }
    }, 150);
  });
  slider.addEventListener("input", () => { stop(); render(Number(slider.value)); });
  render(0);
})();
</script>
</body>
</html>
"##;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_end_tags_in_names_cannot_close_the_data_element() {
        let json = serde_json::to_string(&serde_json::json!({ "name": "</script><b>" })).unwrap();
        let html = page("</script>", &Area::default(), &json);
        assert_eq!(html.matches("</script>").count(), 2, "only the two real script elements end");
        assert!(html.contains("&lt;/script&gt;: replay"));
    }

    #[test]
    fn the_page_fetches_nothing() {
        let html = page("x", &Area::default(), "{}");
        assert!(html.contains("default-src 'none'"));
        // the only URL is the SVG namespace, which is a name, not a fetch
        let urls: Vec<&str> =
            html.match_indices("http:").chain(html.match_indices("https:")).map(|(i, _)| &html[i..i + 26]).collect();
        assert!(urls.iter().all(|u| u.starts_with("http://www.w3.org/2000/svg")), "{urls:?}");
        assert!(!html.contains("src=") && !html.contains("href="));
    }
}
