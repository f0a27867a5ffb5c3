// The page: the key, the robot, the log, model and method, a batch estimate, a stream.

import {
  ApiError, getAll, getJSON, keyRequired, postJSON, request, saveBlob, storedKey, storeKey, upload,
} from "./api.js";
import { ConvergenceChart } from "./chart.js";
import { streamLog } from "./stream.js";

const $ = (id) => document.getElementById(id);
const POLL_MS = 250;
const state = { job: null, figureURLs: [], stream: null, charts: [] };

function say(text, kind = "info") {
  const box = $("message");
  box.textContent = text;
  box.className = `message ${kind}`;
}

function fail(error) {
  say(error instanceof ApiError || error instanceof Error ? error.message : String(error), "error");
}

/** Run `action` with `button` disabled; errors go to the message line. */
async function busy(button, action) {
  button.disabled = true;
  try {
    await action();
  } catch (error) {
    fail(error);
  } finally {
    button.disabled = false;
  }
}

function fillSelect(select, items, { value, text, selected }) {
  select.replaceChildren(
    ...items.map((item) => {
      const option = document.createElement("option");
      option.value = value(item);
      option.textContent = text(item);
      return option;
    }),
  );
  if (selected !== undefined && items.some((item) => value(item) === selected)) {
    select.value = selected;
  }
}

// -- the key --------------------------------------------------------------------------------------

function showKey(required) {
  const has = Boolean(storedKey());
  $("key-form").hidden = !required || has;
  $("key-status").hidden = !has;
  $("key-state").textContent = has ? "API key set (this tab)" : "";
}

async function start() {
  const required = await keyRequired();
  showKey(required);
  if (required && !storedKey()) {
    say("This service needs an API key: enter it above.");
    $("api-key").focus();
    return;
  }
  await load();
}

async function load() {
  try {
    const choices = await getJSON("/choices");
    fillChoices(choices);
  } catch (error) {
    if (error instanceof ApiError && error.status === 401) {
      storeKey(null);
      showKey(true);
      say("The API key was refused: enter it again.", "error");
      return;
    }
    throw error;
  }
  await Promise.all([loadRobots(), loadLogs(), loadExamples()]);
  $("main").classList.remove("disabled");
  say("Ready: pick a robot and a log.");
}

// -- choices, robots, logs ------------------------------------------------------------------------

function fillChoices(choices) {
  const words = (c) => c.choices.map((w) => ({ w }));
  fillSelect($("model"), words(choices.model), {
    value: (x) => x.w, text: (x) => x.w, selected: choices.model.default,
  });
  fillSelect($("method"), words(choices.method), {
    value: (x) => x.w,
    text: (x) => (x.w === choices.method.default ? `${x.w} (default)` : x.w),
    selected: choices.method.default,
  });
  state.streamMethods = choices.method.stream_choices;
  $("report-every").value = String(choices.report_every);
  $("method-help").textContent = choices.method.help;
}

async function loadRobots(selected = $("robot").value || "planar3") {
  const robots = await getAll("/robots");
  fillSelect($("robot"), robots, {
    value: (r) => r.id,
    text: (r) => `${r.id} (${r.source}, ${r.n_joints} joints)`,
    selected,
  });
  state.robots = Object.fromEntries(robots.map((r) => [r.id, r]));
  showRobot();
}

function showRobot() {
  const robot = state.robots?.[$("robot").value];
  $("robot-info").textContent = robot
    ? `joints ${robot.joint_names.join(", ")}; sensor axes ${robot.sensor.axes.join(", ")}`
    : "";
}

async function loadLogs(selected = $("log").value) {
  const logs = await getAll("/logs");
  fillSelect($("log"), logs, {
    value: (l) => l.id,
    text: (l) => `${l.filename} (${l.summary?.log?.samples ?? "?"} samples, ${l.id})`,
    selected,
  });
  state.logs = Object.fromEntries(logs.map((l) => [l.id, l]));
  showLog();
}

function showLog() {
  const log = state.logs?.[$("log").value];
  const info = log?.summary?.log;
  $("log-info").textContent = info
    ? `${info.samples} samples, ${info.duration_s.toFixed(2)} s, joints ${info.joints.join(", ")}`
    : "";
}

async function loadExamples() {
  const examples = (await getJSON("/examples")).items;
  fillSelect($("example"), examples, {
    value: (e) => e.name,
    text: (e) => `${e.name} (${(e.size / 1e6).toFixed(2)} MB)`,
    selected: "planar3_excitation.csv",
  });
}

async function useExample() {
  const name = $("example").value;
  if (!name) {
    throw new Error("no example log to use");
  }
  say(`Uploading the example ${name} ...`);
  const blob = await (await request(`/examples/${encodeURIComponent(name)}`)).blob();
  const log = await upload("/logs", blob, name);
  await loadLogs(log.id);
  say(`Example ${name} stored as ${log.id}.`);
}

async function uploadLog(event) {
  event.preventDefault();
  const file = $("log-file").files[0];
  say(`Uploading ${file.name} ...`);
  const log = await upload("/logs", file, file.name);
  await loadLogs(log.id);
  say(`${file.name} stored as ${log.id}.`);
}

async function uploadRobot(event) {
  event.preventDefault();
  const file = $("robot-file").files[0];
  const robot = await upload("/robots", file, file.name);
  await loadRobots(robot.id);
  say(`${file.name} stored as robot ${robot.id}.`);
}

function chosen() {
  const robot = $("robot").value;
  const logId = $("log").value;
  if (!robot || !logId) {
    throw new Error("pick a robot and a log first");
  }
  return { robot, logId, model: $("model").value, method: $("method").value };
}

// -- estimate tables ------------------------------------------------------------------------------

function fmt(value) {
  return value === null || value === undefined ? "—" : Number(value).toPrecision(6);
}

/** Fill `table` with names, expressions, values and std; cells keep the exact numbers. */
function fillTable(table, { names, expressions, values, std }) {
  const rows = names.map((name, i) => {
    const tr = document.createElement("tr");
    const cells = [name, expressions?.[i] ?? "", values?.[i], std?.[i]];
    cells.forEach((cell, k) => {
      const td = document.createElement("td");
      if (k < 2) {
        td.textContent = cell;
      } else {
        td.textContent = fmt(cell);
        td.className = "num";
        td.dataset.value = cell === null || cell === undefined ? "" : String(cell);
      }
      tr.append(td);
    });
    return tr;
  });
  table.tBodies[0].replaceChildren(...rows);
  table.hidden = false;
}

// -- the batch estimate ---------------------------------------------------------------------------

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

async function runBatch() {
  const { robot, logId, model, method } = chosen();
  $("estimate-table").hidden = true;
  $("downloads").hidden = true;
  clearFigures();
  let job = await postJSON("/estimates", { log_ids: [logId], robot, model, method });
  $("batch-status").textContent = `job ${job.id}: ${job.status}`;
  $("batch-status").dataset.job = job.id;
  while (job.status === "queued" || job.status === "running") {
    await sleep(POLL_MS);
    job = await getJSON(`/estimates/${job.id}`);
    $("batch-status").textContent = `job ${job.id}: ${job.status}`;
  }
  state.job = job;
  $("batch-status").dataset.status = job.status;
  if (job.status !== "done") {
    throw new Error(`job ${job.id} ${job.status}: ${job.error ?? "no estimate"}`);
  }
  const e = job.estimate;
  $("batch-status").textContent =
    `job ${job.id}: done in ${job.duration_s?.toFixed(1) ?? "?"} s, ${e.method}, ` +
    `${e.names.length} base parameters`;
  fillTable($("estimate-table"), e);
  $("downloads").hidden = false;
  await showFigures(job);
  say(`Estimate ${job.id} done.`);
}

function clearFigures() {
  state.figureURLs.forEach((url) => URL.revokeObjectURL(url));
  state.figureURLs = [];
  $("figures").replaceChildren();
}

async function showFigures(job) {
  for (const name of job.figures) {
    const blob = await (await request(`/estimates/${job.id}/figures/${name}`)).blob();
    const url = URL.createObjectURL(blob);
    state.figureURLs.push(url);
    const figure = document.createElement("figure");
    const img = document.createElement("img");
    img.src = url;
    img.alt = name;
    const caption = document.createElement("figcaption");
    caption.textContent = name;
    figure.append(img, caption);
    $("figures").append(figure);
  }
}

async function downloadEstimate() {
  const job = await getJSON(`/estimates/${state.job.id}`);
  const text = JSON.stringify(job.estimate, null, 2);
  saveBlob(new Blob([text], { type: "application/json" }), `${job.id}.json`);
  $("download-status").textContent = `saved ${job.id}.json`;
}

async function downloadFeedforward() {
  const format = $("ff-format").value;
  const body = {
    trajectory: $("ff-trajectory").value.trim(),
    rate: Number($("ff-rate").value),
    format,
  };
  const response = await request(`/estimates/${state.job.id}/feedforward`, {
    method: "POST", json: body,
  });
  const blob = await response.blob();
  const text = await blob.text();
  const rows = format === "csv" ? text.trim().split("\n").length - 1 : JSON.parse(text).t.length;
  saveBlob(blob, `${state.job.id}-feedforward.${format}`);
  $("download-status").textContent =
    `saved ${state.job.id}-feedforward.${format} (${rows} rows)`;
  $("download-status").dataset.rows = String(rows);
}

// -- the stream -----------------------------------------------------------------------------------

function makeCharts(ready) {
  const charts = ready.names.map((name, i) => {
    const canvas = document.createElement("canvas");
    canvas.className = "chart";
    canvas.dataset.name = name;
    return new ConvergenceChart(canvas, `${name} = ${ready.expressions[i]}`);
  });
  $("charts").replaceChildren(...charts.map((c) => c.canvas));
  charts.forEach((c) => c.draw());
  return charts;
}

async function runStream() {
  const { robot, logId, model, method } = chosen();
  if (state.streamMethods && !state.streamMethods.includes(method)) {
    throw new Error(`${method} is batch only; the stream takes ${state.streamMethods.join(", ")}`);
  }
  const status = $("stream-status");
  const positive = (id) => {
    const n = Math.floor(Number($(id).value));
    if (!(n >= 1)) {
      throw new Error(`${$(id).labels[0].textContent} must be a whole number >= 1`);
    }
    return n;
  };
  const options = {
    logId, robot, model, method,
    batchRows: positive("batch-rows"),
    reportEvery: positive("report-every"),
    paceMs: Math.max(0, Number($("pace").value) || 0),
  };
  let charts = [];
  let expressions = [];
  let total = 0;
  $("stream-table").hidden = true;
  status.dataset.state = "running";
  status.textContent = "reading the log ...";
  $("stream-progress").value = 0;
  const handle = streamLog({
    ...options,
    onReady(ready, rows) {
      total = rows.rows;
      charts = makeCharts(ready);
      charts.forEach((chart) => (chart.total = rows.rows));
      state.charts = charts;
      expressions = ready.expressions;
      status.textContent = `streaming ${rows.rows} samples (${ready.method}, ${ready.model})`;
    },
    onProgress(sent, of) {
      $("stream-progress").value = sent / of;
      $("stream-progress").dataset.sent = String(sent);
    },
    onEstimate(message, final) {
      if (message.values) {
        charts.forEach((chart, i) => {
          chart.push(message.n_samples, message.values[i], message.std?.[i] ?? null);
          chart.draw();
        });
      }
      if (final) {
        if (message.values) {
          fillTable($("stream-table"), { ...message, expressions });
        }
        status.textContent = `final estimate after ${message.n_samples} of ${total} samples` +
          (message.values ? "" : `: ${message.note}`);
      }
    },
  });
  state.stream = handle;
  $("stream-stop").disabled = false;
  try {
    await handle.done;
    status.dataset.state = "done";
  } catch (error) {
    status.dataset.state = "failed";
    status.textContent = error.message;
    throw error;
  } finally {
    state.stream = null;
    $("stream-stop").disabled = true;
  }
}

// -- wiring ---------------------------------------------------------------------------------------

function wire() {
  $("key-form").addEventListener("submit", (event) => {
    event.preventDefault();
    storeKey($("api-key").value.trim());
    $("api-key").value = "";
    showKey(true);
    load().catch(fail);
  });
  $("key-forget").addEventListener("click", () => {
    storeKey(null);
    window.location.reload();
  });
  $("robot").addEventListener("change", showRobot);
  $("log").addEventListener("change", showLog);
  $("logs-refresh").addEventListener("click", (e) => busy(e.target, () => loadLogs()));
  $("example-use").addEventListener("click", (e) => busy(e.target, useExample));
  $("log-upload").addEventListener("submit", (e) => busy(e.submitter, () => uploadLog(e)));
  $("robot-upload").addEventListener("submit", (e) => busy(e.submitter, () => uploadRobot(e)));
  $("batch-run").addEventListener("click", (e) => busy(e.target, runBatch));
  $("download-estimate").addEventListener("click", (e) => busy(e.target, downloadEstimate));
  $("download-feedforward").addEventListener("click", (e) => busy(e.target, downloadFeedforward));
  $("stream-start").addEventListener("click", (e) => busy(e.target, runStream));
  $("stream-stop").addEventListener("click", () => state.stream?.stop());
  window.addEventListener("resize", () => {
    state.charts?.forEach((chart) => chart.draw());
  });
}

wire();
start().catch(fail);
