// The rig engineer's page: a client of the public /v1 API and nothing else. Every string
// from the API goes into the page as text (textContent), never as HTML; the SVG plots are
// parsed as SVG, their scripts and handlers removed, and the page's Content-Security-Policy
// runs no inline script in any case.
"use strict";

const $ = (id) => document.getElementById(id);
const TOKEN_KEY = "rotordiag-token";

class ApiError extends Error {
  constructor(message, field, status) {
    super(message);
    this.field = field;
    this.status = status;
  }
}

/** A fetch of the API with the session's token; a problem answer becomes an ApiError. */
async function api(path, options = {}) {
  const headers = new Headers(options.headers || {});
  const token = sessionStorage.getItem(TOKEN_KEY);
  if (token) headers.set("Authorization", "Bearer " + token);
  let response;
  try {
    response = await fetch(path, { ...options, headers });
  } catch (e) {
    throw new ApiError("The service did not answer: " + e.message, null, 0);
  }
  if (response.status === 401) {
    $("auth").hidden = false;
    throw new ApiError("This service needs a bearer token: enter it above and try again.", null, 401);
  }
  if (!response.ok) {
    let problem = {};
    try { problem = await response.json(); } catch (_) { /* not a problem body */ }
    throw new ApiError(problem.detail || response.status + " " + response.statusText, problem.field, response.status);
  }
  return response;
}

async function json(path, options) {
  return (await api(path, options)).json();
}

/** An element with text content, never parsed markup. */
function el(tag, text, attributes = {}) {
  const element = document.createElement(tag);
  if (text !== undefined && text !== null) element.textContent = String(text);
  for (const [name, value] of Object.entries(attributes)) element.setAttribute(name, value);
  return element;
}

function showError(box, error) {
  box.replaceChildren();
  box.append(el("p", error.message));
  if (error.field) {
    const field = el("p");
    field.append(el("strong", "Field: "), el("code", error.field));
    box.append(field);
  }
  box.hidden = false;
}

/** An SVG document's root, parsed as SVG and stripped of anything active. */
function svgElement(text) {
  const parsed = new DOMParser().parseFromString(text, "image/svg+xml");
  const root = parsed.documentElement;
  if (root.nodeName !== "svg") throw new ApiError("The plot is not SVG", null, 0);
  root.querySelectorAll("script, foreignObject").forEach((node) => node.remove());
  for (const node of [root, ...root.querySelectorAll("*")]) {
    for (const attribute of [...node.attributes]) {
      const value = attribute.value.trim().toLowerCase();
      if (attribute.name.startsWith("on") || value.startsWith("javascript:")) node.removeAttribute(attribute.name);
    }
  }
  root.removeAttribute("width");
  root.removeAttribute("height");
  root.setAttribute("role", "img");
  return document.importNode(root, true);
}

async function plotInto(container, path, label) {
  const text = await (await api(path, { headers: { Accept: "image/svg+xml" } })).text();
  const figure = el("figure", null, { class: "card plot" });
  const svg = svgElement(text);
  svg.setAttribute("aria-label", label);
  figure.append(svg, el("figcaption", label));
  container.append(figure);
  return figure;
}

// Tabs.
function select(tab) {
  for (const button of document.querySelectorAll(".tab")) {
    const chosen = button.dataset.tab === tab;
    button.setAttribute("aria-selected", String(chosen));
    $(button.dataset.tab).hidden = !chosen;
  }
  if (tab === "jobs") refreshJobs();
  if (tab === "machines") refreshMachines();
}
document.querySelectorAll(".tab").forEach((button) => button.addEventListener("click", () => select(button.dataset.tab)));

$("auth-form").addEventListener("submit", (event) => {
  event.preventDefault();
  sessionStorage.setItem(TOKEN_KEY, $("token").value);
  $("token").value = "";
  $("auth").hidden = true;
  loadMachineChoices();
});

// Diagnose.
let machines = [];

async function loadMachineChoices() {
  const choice = $("machine-choice");
  choice.replaceChildren(el("option", "none", { value: "" }));
  try {
    for (const preset of await json("/v1/presets")) {
      choice.append(el("option", "preset " + preset.name, { value: "preset:" + preset.name }));
    }
    // The preset by default: with the sensor's node it gives the model's verdict.
    if (choice.options.length > 1) choice.selectedIndex = 1;
    machines = (await json("/v1/machines")).machines;
    for (const machine of machines) choice.append(el("option", "machine " + machine.name, { value: "machine:" + machine.id }));
  } catch (_) { /* a token may be needed first */ }
}

$("machine-choice").addEventListener("change", () => {
  const sensors = $("sensor-choice");
  sensors.replaceChildren();
  const [kind, id] = $("machine-choice").value.split(":");
  const machine = kind === "machine" ? machines.find((m) => m.id === id) : null;
  sensors.disabled = !machine;
  $("node-choice").disabled = kind !== "preset";
  $("direction-choice").disabled = kind !== "preset";
  for (const sensor of machine ? machine.sensors : []) sensors.append(el("option", sensor.name, { value: sensor.name }));
});

const drop = $("drop");
drop.addEventListener("dragover", (event) => { event.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (event) => {
  event.preventDefault();
  drop.classList.remove("over");
  if (event.dataTransfer.files.length) {
    $("signal-file").files = event.dataTransfer.files;
    $("file-name").textContent = event.dataTransfer.files[0].name;
    offerChannels();
  }
});
drop.addEventListener("keydown", (event) => {
  if (event.key === "Enter" || event.key === " ") { event.preventDefault(); $("signal-file").click(); }
});
$("signal-file").addEventListener("change", () => {
  $("file-name").textContent = $("signal-file").files[0]?.name || "";
  offerChannels();
});

// Run-ups: the file's channels offered by name, the measured cascade drawn.
/** A channel's choice: its name, with its rate and unit when the file gives them. */
function channelOption(channel) {
  const details = [channel.sample_rate_hz ? channel.sample_rate_hz + " Hz" : null, channel.unit].filter(Boolean);
  return el("option", details.length ? `${channel.name} (${details.join(", ")})` : channel.name, { value: channel.name });
}

async function offerChannels() {
  const form = $("runup-form");
  form.hidden = true;
  $("runup-error").hidden = true;
  $("runup-plots").replaceChildren();
  const file = $("signal-file").files[0];
  if (!file) return;
  const upload = new FormData();
  upload.append("file", file, file.name);
  if ($("sample-rate").value !== "") upload.append("sample_rate_hz", $("sample-rate").value);
  let list;
  try {
    list = await json("/v1/recordings/channels", { method: "POST", body: upload });
  } catch (_) {
    return; // The diagnosis says what is wrong with the file, naming its field.
  }
  const isTach = (c) => /tach|key|pulse|trig/i.test(c.name);
  const measured = $("runup-channel");
  measured.replaceChildren(...list.channels.map(channelOption));
  const vibration = list.channels.find((c) => !isTach(c));
  if (vibration) measured.value = vibration.name;
  const tachs = list.channels.filter(isTach);
  for (const [id, shaft, fallback] of [["tach-lp", /lp|low|n1/i, 0], ["tach-hp", /hp|high|n2/i, 1]]) {
    const select = $(id);
    select.replaceChildren(el("option", "none", { value: "" }), ...list.channels.map(channelOption));
    const chosen = tachs.find((c) => shaft.test(c.name)) || (tachs.length === 2 ? tachs[fallback] : null);
    select.value = chosen ? chosen.name : "";
  }
  form.hidden = false;
}

$("runup-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const box = $("runup-error");
  box.hidden = true;
  const plots = $("runup-plots");
  plots.replaceChildren();
  const status = $("runup-status");
  try {
    const file = $("signal-file").files[0];
    if (!file) throw new ApiError("Choose a signal file first.", "file", 0);
    const form = new FormData();
    form.append("file", file, file.name);
    form.append("channel", $("runup-channel").value);
    const [lp, hp] = [$("tach-lp").value, $("tach-hp").value];
    if (lp !== "" || hp !== "") {
      form.append("tach", JSON.stringify({ lp, hp, pulses_per_rev: Number($("tach-ppr").value || 1) }));
    }
    if ($("sample-rate").value !== "") form.append("sample_rate_hz", $("sample-rate").value);
    if ($("node-choice").value !== "") form.append("node", $("node-choice").value);
    form.append("direction", $("direction-choice").value);
    status.textContent = "Cutting the run-up into windows and order tracking them…";
    status.hidden = false;
    let job = await json("/v1/cascades?wait=60", { method: "POST", body: form });
    while (job.state === "queued" || job.state === "running") {
      await new Promise((resolve) => setTimeout(resolve, 250));
      job = await json(`/v1/jobs/${encodeURIComponent(job.id)}`);
    }
    if (job.state !== "succeeded") throw new ApiError(job.error ? job.error.detail : "The run-up was " + job.state, job.error && job.error.field, 0);
    const band = job.result.points.filter((p) => p.channels[0]?.verdict?.reading === "rub").map((p) => p.speeds_rpm[job.result.rotors[0]]);
    status.textContent = band.length
      ? `${job.result.points.length} windows; rub read in ${band.length}, N1 ${Math.min(...band).toFixed(0)} to ${Math.max(...band).toFixed(0)} rpm`
      : `${job.result.points.length} windows; none reads rub`;
    const base = `/v1/jobs/${encodeURIComponent(job.id)}/plots`;
    (await plotInto(plots, `${base}/cascade.svg`, "Measured cascade: each window's order-tracked spectrum at its speeds")).id = "runup-cascade";
    (await plotInto(plots, `${base}/tracks.svg`, "Each combination line against LP speed")).id = "runup-tracks";
  } catch (error) {
    status.hidden = true;
    showError(box, error);
  }
});

function diagnosisForm() {
  const form = new FormData();
  const file = $("signal-file").files[0];
  if (!file) throw new ApiError("Choose a signal file first.", "file", 0);
  form.append("file", file, file.name);
  for (const [id, name] of [["n1-rpm", "n1_rpm"], ["n2-rpm", "n2_rpm"], ["sample-rate", "sample_rate_hz"]]) {
    if ($(id).value !== "") form.append(name, $(id).value);
  }
  return form;
}

$("diagnose-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  $("diagnose-error").hidden = true;
  $("diagnose-result").hidden = true;
  try {
    const [kind, id] = $("machine-choice").value.split(":");
    let report, svg;
    if (kind === "machine") {
      const form = diagnosisForm();
      form.append("sensor", $("sensor-choice").value);
      const measurement = await json(`/v1/machines/${encodeURIComponent(id)}/measurements`, { method: "POST", body: form });
      report = measurement.report;
      svg = await (await api(measurement.plot)).text();
    } else {
      const node = kind === "preset" ? $("node-choice").value : "";
      const request = () => {
        const form = diagnosisForm();
        if (kind === "preset") form.append("preset", id);
        if (node !== "") {
          form.append("node", node);
          form.append("direction", $("direction-choice").value);
        }
        const reference = $("reference-file").files[0];
        if (reference) form.append("baseline", reference, reference.name);
        return form;
      };
      if (node !== "") {
        // Judged against the machine's family: a job, followed to its end.
        const job = await json("/v1/diagnoses?wait=60", { method: "POST", body: request() });
        report = await finished(job);
        svg = await (await api(`/v1/jobs/${encodeURIComponent(job.id)}/plots/spectrum.svg`)).text();
      } else {
        report = await json("/v1/diagnoses", { method: "POST", body: request() });
        svg = await (await api("/v1/diagnoses", { method: "POST", body: request(), headers: { Accept: "image/svg+xml" } })).text();
      }
    }
    showReport(report, svg);
  } catch (error) {
    showError($("diagnose-error"), error);
  }
});

/** A model-based diagnosis job's report, once the job has ended; its progress shown meanwhile. */
async function finished(job) {
  const status = $("diagnose-status");
  status.hidden = false;
  try {
    for (;;) {
      status.textContent = `Simulating the machine's family: ${percent(job.progress || 0)}`;
      if (job.state === "succeeded") return job.result;
      if (job.state === "failed") throw new ApiError(job.error.detail, job.error.field, 0);
      if (job.state === "cancelled") throw new ApiError("The diagnosis was cancelled.", null, 0);
      await new Promise((resolve) => setTimeout(resolve, 250));
      job = await json(`/v1/jobs/${encodeURIComponent(job.id)}`);
    }
  } finally {
    status.hidden = true;
  }
}

function percent(x) { return (100 * x).toFixed(1) + "%"; }

function showReport(report, svgText) {
  const verdict = report.verdict;
  const box = $("verdict");
  box.replaceChildren();
  box.append(el("h3", "Verdict: " + verdict.reading, { class: verdict.reading, id: "verdict-reading" }));
  const facts = el("dl");
  const fact = (name, value) => { facts.append(el("dt", name), el("dd", value)); };
  fact("Basis", verdict.basis);
  if (verdict.probability !== undefined) fact("Probability of rub", percent(verdict.probability));
  if (verdict.false_alarm_rate !== undefined) fact("False-alarm rate", percent(verdict.false_alarm_rate));
  if (verdict.estimate) {
    const c = verdict.estimate.contact_fraction;
    fact("Contact fraction", `${percent(c.value)} (${percent(c.low)} to ${percent(c.high)})`);
  }
  fact("Severity (indicator / threshold)", verdict.severity.toFixed(2));
  fact("Speeds", `N1 ${(report.speeds.n1_hz * 60).toFixed(1)} rpm, N2 ${(report.speeds.n2_hz * 60).toFixed(1)} rpm`);
  box.append(facts);
  if (verdict.note) box.append(el("p", verdict.note, { class: "muted" }));
  if (verdict.evidence.length) {
    box.append(el("h4", "Evidence"));
    const list = el("ul", null, { id: "evidence" });
    for (const line of verdict.evidence) {
      list.append(el("li", `${line.label} at ${line.frequency_hz.toFixed(2)} Hz, amplitude ${line.amplitude.toExponential(2)}`));
    }
    box.append(list);
  }
  const image = $("spectrum-plot");
  const svg = svgElement(svgText);
  svg.id = "spectrum-plot";
  svg.setAttribute("aria-label", "The labelled spectrum");
  image.replaceWith(svg);
  peakRows = report.peaks;
  drawPeaks();
  const download = $("download-report");
  URL.revokeObjectURL(download.href);
  download.href = URL.createObjectURL(new Blob([JSON.stringify(report, null, 2)], { type: "application/json" }));
  $("diagnose-result").hidden = false;
}

let peakRows = [];
let peakSort = { key: "frequency_hz", ascending: true };

function drawPeaks() {
  const { key, ascending } = peakSort;
  const rows = [...peakRows].sort((a, b) => {
    const x = a[key] ?? "", y = b[key] ?? "";
    const order = typeof x === "number" && typeof y === "number" ? x - y : String(x).localeCompare(String(y));
    return ascending ? order : -order;
  });
  const body = $("peaks").tBodies[0];
  body.replaceChildren();
  for (const peak of rows) {
    const row = el("tr");
    row.append(el("td", peak.label), el("td", peak.kind), el("td", peak.frequency_hz.toFixed(3)),
      el("td", peak.amplitude.toExponential(3)), el("td", peak.error_hz === null || peak.error_hz === undefined ? "" : peak.error_hz.toFixed(3)));
    body.append(row);
  }
  for (const header of $("peaks").tHead.querySelectorAll("th")) {
    const button = header.querySelector("button");
    header.setAttribute("aria-sort", button.dataset.sort === key ? (ascending ? "ascending" : "descending") : "none");
  }
}
$("peaks").tHead.querySelectorAll("button").forEach((button) => button.addEventListener("click", () => {
  const key = button.dataset.sort;
  peakSort = { key, ascending: peakSort.key === key ? !peakSort.ascending : true };
  drawPeaks();
}));

// Simulate and sweep.
let currentJob = null;

async function simulationRequest() {
  const source = document.querySelector("input[name=source]:checked").value;
  const request = {};
  let rotors = ["lp", "hp"];
  if (source === "system") {
    const file = $("system-file").files[0];
    if (!file) throw new ApiError("Choose a system JSON file, or the preset.", "system", 0);
    try { request.system = JSON.parse(await file.text()); } catch (e) { throw new ApiError("The system file is not JSON: " + e.message, "system", 0); }
    rotors = (request.system.rotors || []).map((r) => r.id);
  } else {
    request.preset = "dual-rotor-rig";
  }
  const match = /^([0-9]+)([xy])$/.exec($("channel").value.trim());
  if (!match) throw new ApiError("A channel is a node and a direction, 7y.", "channels", 0);
  const node = Number(match[1]);
  const lp = Number($("lp-rpm").value), ratio = Number($("ratio").value);
  request.transient_time = 1.0;
  request.record_time = Number($("record").value);
  const cascade = document.querySelector("input[name=mode]:checked").value === "cascade";
  if (cascade) {
    request.speeds = { range: { lp_rpm_start: lp, lp_rpm_stop: Number($("lp-stop").value), steps: Number($("steps").value), speed_ratio: ratio } };
    request.channels = [{ node, direction: match[2] }];
  } else {
    request.speeds_rpm = { [rotors[0]]: lp, [rotors[1]]: lp * ratio };
    request.channels = [{ node, direction: "x" }, { node, direction: "y" }];
    request.include_waveforms = true;
  }
  return { cascade, request, channel: match[0] };
}

$("simulate-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  $("simulate-error").hidden = true;
  $("job-plots").replaceChildren();
  try {
    const { cascade, request, channel } = await simulationRequest();
    const job = await json(cascade ? "/v1/cascades" : "/v1/simulations", {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(request),
    });
    currentJob = job.id;
    $("job").hidden = false;
    await follow(job.id, cascade, channel);
  } catch (error) {
    showError($("simulate-error"), error);
  }
});

function showJob(job) {
  $("job-progress").value = job.progress;
  $("job-status").textContent = `Job ${job.id}: ${job.state}, ${percent(job.progress)}`;
  $("cancel-job").disabled = ["succeeded", "failed", "cancelled"].includes(job.state);
}

async function follow(id, cascade, channel) {
  for (;;) {
    const job = await json(`/v1/jobs/${encodeURIComponent(id)}`);
    showJob(job);
    if (job.state === "succeeded") break;
    if (job.state === "failed") throw new ApiError(job.error.detail, job.error.field, 0);
    if (job.state === "cancelled") return;
    await new Promise((resolve) => setTimeout(resolve, 250));
  }
  const plots = cascade
    ? [["cascade", "Spectrum cascade"], ["tracks", "Tracked lines against speed"]]
    : [["spectrum", "Spectrum"], ["orbit", "Orbit"], ["waveform", "Waveform"]];
  for (const [kind, label] of plots) {
    const query = kind === "orbit" ? "" : "?channel=" + encodeURIComponent(channel);
    await plotInto($("job-plots"), `/v1/jobs/${encodeURIComponent(id)}/plots/${kind}.svg${query}`, `${label}, ${channel}`);
  }
}

$("cancel-job").addEventListener("click", async () => {
  if (!currentJob) return;
  try {
    await api(`/v1/jobs/${encodeURIComponent(currentJob)}/cancel`, { method: "POST" });
  } catch (error) {
    showError($("simulate-error"), error);
  }
});

// Jobs.
async function refreshJobs() {
  const body = $("job-list").tBodies[0];
  try {
    const page = await json("/v1/jobs?limit=50");
    body.replaceChildren();
    for (const job of page.jobs) {
      const row = el("tr");
      const bar = el("progress", null, { max: "1", "aria-label": "progress of job " + job.id });
      bar.value = job.progress;
      const cell = el("td");
      cell.append(bar);
      row.append(el("td", job.id), el("td", job.kind), el("td", job.state), cell);
      body.append(row);
    }
  } catch (error) {
    body.replaceChildren(el("tr")).append(el("td", error.message));
  }
}
$("refresh-jobs").addEventListener("click", refreshJobs);

// Machines.
function sparkline(trend) {
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("viewBox", "0 0 100 30");
  svg.setAttribute("class", "sparkline");
  svg.setAttribute("role", "img");
  svg.setAttribute("aria-label", "probability of rub over the last measurements");
  const points = trend.filter((p) => p.probability !== null && p.probability !== undefined);
  const line = document.createElementNS(ns, "polyline");
  line.setAttribute("fill", "none");
  line.setAttribute("stroke", "#b3261e");
  line.setAttribute("stroke-width", "2");
  line.setAttribute("points", points.map((p, i) => `${points.length > 1 ? (100 * i) / (points.length - 1) : 50},${28 - 26 * p.probability}`).join(" "));
  svg.append(line);
  return svg;
}

async function refreshMachines() {
  const list = $("machine-list");
  try {
    const fleet = await json("/v1/machines/health?trend=50");
    list.replaceChildren();
    if (!fleet.machines.length) list.append(el("p", "No machines yet: add one through POST /v1/machines.", { class: "muted" }));
    for (const machine of fleet.machines) {
      const card = el("div", null, { class: "card" });
      card.append(el("h3", machine.name));
      const table = el("table");
      const head = el("tr");
      for (const name of ["Sensor", "Latest", "Probability of rub", "Trend"]) head.append(el("th", name, { scope: "col" }));
      table.append(head);
      for (const sensor of machine.sensors) {
        const row = el("tr");
        const latest = sensor.latest;
        const trend = el("td");
        trend.append(sparkline(sensor.trend));
        row.append(el("td", sensor.sensor), el("td", latest ? latest.reading : "no measurement"),
          el("td", latest && latest.probability !== undefined ? percent(latest.probability) : ""), trend);
        table.append(row);
      }
      card.append(table);
      list.append(card);
    }
  } catch (error) {
    list.replaceChildren(el("p", error.message, { class: "error" }));
  }
}
$("refresh-machines").addEventListener("click", refreshMachines);

loadMachineChoices();
