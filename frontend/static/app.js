/* NavHealth dashboard: draws the server's figure dicts, sorts/filters tables, uploads logs.
   No inline scripts anywhere (the pages' CSP forbids them); everything is wired up here. */
(function () {
  "use strict";

  // plotly.js's own words (mode bar, hints) in Russian: a locale module, as plotly defines them
  var RU_PLOTLY = {
    "Download plot as a PNG": "Сохранить график в PNG", "Download plot": "Сохранить график",
    "Zoom": "Масштаб", "Pan": "Сдвиг", "Box Select": "Выделение прямоугольником",
    "Lasso Select": "Выделение лассо", "Zoom in": "Увеличить", "Zoom out": "Уменьшить",
    "Autoscale": "Автомасштаб", "Reset axes": "Сбросить оси", "Reset view": "Сбросить вид",
    "Toggle Spike Lines": "Линии-указатели", "Show closest data on hover": "Ближайшая точка",
    "Compare data on hover": "Сравнить точки", "Toggle show closest data on hover": "Ближайшая точка",
    "Snapshot succeeded": "Снимок сохранён",
    "Taking snapshot - this may take a few seconds": "Снимок: это займёт несколько секунд",
    "Double-click to zoom back out": "Двойной щелчок — вернуть масштаб"
  };
  var locale = null;
  function plotLocale() {
    if (locale !== null) return locale;
    locale = "";
    if (document.body.dataset.lang === "ru" && window.Plotly) {
      window.Plotly.register({ moduleType: "locale", name: "ru", dictionary: RU_PLOTLY, format: {} });
      locale = "ru";
    }
    return locale;
  }

  function draw(el) {
    if (el.dataset.drawn || !window.Plotly) return;
    // in a closed <details>: drawn when it opens. (Not offsetParent: Chromium keeps a closed
    // details' content laid out, content-visibility hidden, so every figure was drawn at load.)
    if (el.closest("details:not([open])")) return;
    el.dataset.drawn = "1";
    var fig = JSON.parse(el.getAttribute("data-figure"));
    var layout = Object.assign({ autosize: true, font: { size: 11 } }, fig.layout || {});
    var config = { responsive: true, displaylogo: false, modeBarButtonsToRemove: ["sendDataToCloud"] };
    if (plotLocale()) config.locale = plotLocale();
    window.Plotly.newPlot(el, fig.data || [], layout, config);
  }
  function drawAll(root) {
    (root || document).querySelectorAll(".fig[data-figure]").forEach(draw);
  }

  function sortTable(th) {
    var table = th.closest("table"), tbody = table.tBodies[0];
    var idx = Array.prototype.indexOf.call(th.parentNode.children, th);
    var num = th.dataset.sort === "num";
    var asc = th.dataset.dir !== "asc";
    th.parentNode.querySelectorAll("th").forEach(function (h) { delete h.dataset.dir; });
    th.dataset.dir = asc ? "asc" : "desc";
    var rows = Array.prototype.slice.call(tbody.rows);
    rows.sort(function (a, b) {
      var ca = a.cells[idx], cb = b.cells[idx];
      var va = ca.dataset.value !== undefined ? ca.dataset.value : ca.textContent.trim();
      var vb = cb.dataset.value !== undefined ? cb.dataset.value : cb.textContent.trim();
      var r = num ? (parseFloat(va) || 0) - (parseFloat(vb) || 0) : va.localeCompare(vb);
      return asc ? r : -r;
    });
    rows.forEach(function (r) { tbody.appendChild(r); });
  }

  function filterTable(input) {
    var table = document.querySelector(input.dataset.filter);
    if (!table) return;
    var q = input.value.toLowerCase();
    Array.prototype.forEach.call(table.tBodies[0].rows, function (r) {
      r.hidden = q && r.textContent.toLowerCase().indexOf(q) < 0;
    });
  }

  // --- upload page ---------------------------------------------------------------------
  // Each file is its own request (one bad file sinks only itself) and its own row:
  // waiting -> uploading n % -> queued -> analysing (stage, n %) -> done | failed | rejected.
  // The jobs' progress comes from one server-sent event stream for all of the page's jobs
  // (a browser opens at most 6 connections to a server: one stream per job would stall the
  // uploads); polling /jobs/{id}/status when EventSource is absent or its stream fails.
  var UPLOADS_AT_ONCE = 2;

  function text(el, s) { el.textContent = s; return el; }
  function mk(tag, cls) { var e = document.createElement(tag); if (cls) e.className = cls; return e; }

  function words(zone) {
    if (!zone._words) { try { zone._words = JSON.parse(zone.dataset.tWords || "{}"); } catch (e) { zone._words = {}; } }
    return zone._words;
  }
  function word(zone, prefix, value) { var w = words(zone)[prefix + value]; return w || value; }

  function setState(item, state, s) {
    item.dataset.state = state;
    text(item.querySelector(".status"), s);
  }

  // a job's state (the body of GET /api/v1/jobs/{id} or of /jobs/{id}/status) on its row
  function showJob(up, item, j) {
    var zone = up.zone, bar = item.querySelector("progress.job"), status = item.querySelector(".status");
    var pct = Math.round(100 * (j.progress || 0));
    bar.value = j.progress || 0;
    item.dataset.status = j.status;
    if (j.status === "succeeded") {
      item.finished = true;
      setState(item, "done", zone.dataset.tDone + " ");
      var a = mk("a", "result"); a.href = "/flights/" + encodeURIComponent(item.dataset.flight);
      status.appendChild(text(a, zone.dataset.tOpen));
      item.classList.add("ok");
    } else if (j.status === "failed") {
      item.finished = true;
      setState(item, "failed", zone.dataset.tFailed + ": " + (j.error || ""));
      item.classList.add("bad");
    } else if (j.status === "running") {
      setState(item, "analysing", zone.dataset.tAnalysing + (j.stage ? " · " + word(zone, "stage_", j.stage) : "") + " · " + pct + " %");
    } else {
      setState(item, "queued", word(zone, "status_", j.status));
    }
  }

  function gone(up, item) {
    item.finished = true;
    item.classList.add("bad");
    setState(item, "failed", up.zone.dataset.tGone);
  }

  function poll(up, item) {
    var jobId = item.dataset.job;
    fetch("/jobs/" + encodeURIComponent(jobId) + "/status", { credentials: "same-origin" })
      .then(function (r) {
        if (r.status === 404) { gone(up, item); return null; }
        if (!r.ok) throw new Error(String(r.status));
        return r.json();
      })
      .then(function (j) {
        if (!j) return;
        showJob(up, item, j);
        if (!item.finished) setTimeout(function () { poll(up, item); }, 1000);
      })
      .catch(function () { setTimeout(function () { poll(up, item); }, 2000); });
  }

  function pending(up) {
    return Object.keys(up.jobs).filter(function (id) { return !up.jobs[id].finished; });
  }

  function usePolling(up) {
    up.polling = true;
    if (up.stream) { up.stream.close(); up.stream = null; }
    pending(up).forEach(function (id) { poll(up, up.jobs[id]); });
  }

  // (re)open the page's one stream on every unfinished job; soon after a new job, so that
  // files finishing their upload together cost one reconnection
  function openStream(up) {
    if (up.stream) { up.stream.close(); up.stream = null; }
    var ids = pending(up);
    if (!ids.length || up.polling) return;
    var url = "/api/v1/jobs/events?" + ids.map(function (id) { return "id=" + encodeURIComponent(id); }).join("&");
    var es = new window.EventSource(url, { withCredentials: true }), errors = 0;
    up.stream = es;
    es.addEventListener("job", function (e) {
      errors = 0;
      var j = JSON.parse(e.data), item = up.jobs[j.id];
      if (item && !item.finished) showJob(up, item, j);
    });
    es.addEventListener("end", function (e) {
      es.close();
      if (up.stream === es) up.stream = null;
      var found = (JSON.parse(e.data || "{}").jobs) || [];
      ids.forEach(function (id) {
        var item = up.jobs[id];
        if (item && !item.finished && found.indexOf(id) < 0) gone(up, item);
      });
      if (pending(up).length) openStream(up); // jobs added while this stream ran
    });
    es.onerror = function () {
      // CLOSED: the server refused the stream (EventSource gives up); CONNECTING: it retries
      // by itself (a stream's time limit), but three failures without an event in between mean
      // the stream does not work here (a proxy buffering it): poll instead
      errors += 1;
      if (es.readyState === window.EventSource.CLOSED || errors >= 3) usePolling(up);
    };
  }

  function watch(up, item) {
    up.jobs[item.dataset.job] = item;
    if (up.polling) { poll(up, item); return; }
    clearTimeout(up.reopen);
    up.reopen = setTimeout(function () { openStream(up); }, 150);
  }

  function showProblems(item, body) {
    var ul = mk("ul", "problems");
    (body.problems || []).slice(0, 50).forEach(function (p) {
      var where = p.member ? p.member + (p.line ? ":" + p.line : "") + (p.column ? " [" + p.column + "]" : "") + " — " : "";
      ul.appendChild(text(mk("li"), where + (p.message || JSON.stringify(p))));
    });
    item.appendChild(ul);
  }

  function send(up, item, file) {
    var zone = up.zone, bar = item.querySelector("progress.upload");
    up.active += 1;
    setState(item, "uploading", zone.dataset.tUploading + " · 0 %");
    var fd = new FormData(); fd.append("file", file, file.name);
    var xhr = new XMLHttpRequest();
    xhr.open("POST", "/upload/file");
    xhr.setRequestHeader("X-CSRF-Token", zone.dataset.csrf);
    xhr.setRequestHeader("X-File-Name", encodeURIComponent(file.name));
    xhr.upload.onprogress = function (e) {
      if (e.lengthComputable && e.total) {
        bar.value = e.loaded / e.total;
        setState(item, "uploading", zone.dataset.tUploading + " · " + Math.round(100 * bar.value) + " %");
      }
    };
    function next() { up.active -= 1; pump(up); }
    xhr.onload = function () {
      var body = {};
      try { body = JSON.parse(xhr.responseText); } catch (e) { body = { detail: xhr.responseText }; }
      bar.value = 1;
      if (xhr.status === 200 || xhr.status === 202) {
        item.dataset.flight = body.flight; item.dataset.job = body.job;
        setState(item, "queued", (body.duplicate ? zone.dataset.tDuplicate + " · " : "") + zone.dataset.tQueued);
        watch(up, item);
      } else {
        item.finished = true;
        item.classList.add("bad"); item.dataset.status = "rejected";
        if (body.reason) item.dataset.reason = body.reason;
        var why = body.reason === "empty_file" ? zone.dataset.tEmpty : (body.detail || "");
        setState(item, "rejected", zone.dataset.tRejected + " (" + xhr.status + "): " + why);
        if (body.reason !== "empty_file") showProblems(item, body);
      }
      next();
    };
    xhr.onerror = function () {
      item.finished = true;
      item.classList.add("bad"); setState(item, "rejected", zone.dataset.tNetwork);
      next();
    };
    xhr.send(fd);
  }

  function pump(up) {
    while (up.active < UPLOADS_AT_ONCE && up.waiting.length) {
      var w = up.waiting.shift();
      send(up, w.item, w.file);
    }
  }

  function uploadOne(up, file) {
    var zone = up.zone, list = document.getElementById("upload-list");
    var item = mk("li", "upload");
    item.appendChild(text(mk("span", "name userdata"), file.name + " (" + Math.round(file.size / 1024) + " " + zone.dataset.tKib + ")"));
    var bar = mk("progress", "upload"); bar.max = 1; bar.value = 0; item.appendChild(bar);
    var job = mk("progress", "job"); job.max = 1; job.value = 0; item.appendChild(job);
    item.appendChild(mk("span", "status"));
    setState(item, "waiting", zone.dataset.tWaiting);
    list.appendChild(item);
    up.waiting.push({ item: item, file: file });
  }

  function wireUpload() {
    var zone = document.getElementById("dropzone");
    if (!zone) return;
    var up = { zone: zone, waiting: [], active: 0, jobs: {}, stream: null, reopen: null,
               polling: typeof window.EventSource !== "function" };
    var input = document.getElementById("file-input");
    function files(list) {
      Array.prototype.forEach.call(list, function (f) { uploadOne(up, f); });
      pump(up);
    }
    zone.addEventListener("dragover", function (e) { e.preventDefault(); zone.classList.add("over"); });
    zone.addEventListener("dragleave", function () { zone.classList.remove("over"); });
    zone.addEventListener("drop", function (e) {
      e.preventDefault(); zone.classList.remove("over"); files(e.dataTransfer.files);
    });
    input.addEventListener("change", function () { files(input.files); input.value = ""; });
  }

  document.addEventListener("DOMContentLoaded", function () {
    drawAll();
    document.querySelectorAll("details").forEach(function (d) {
      d.addEventListener("toggle", function () { if (d.open) drawAll(d); });
    });
    document.querySelectorAll("th[data-sort]").forEach(function (th) {
      th.addEventListener("click", function () { sortTable(th); });
      th.classList.add("clickable");
    });
    document.querySelectorAll("input.filter").forEach(function (i) {
      i.addEventListener("input", function () { filterTable(i); });
    });
    var pb = document.getElementById("print-button");
    if (pb) pb.addEventListener("click", function () { window.print(); });
    wireUpload();
    var jt = document.getElementById("jobs-table");
    var it = document.getElementById("identification-jobs-table");
    if ((jt && jt.dataset.refresh === "1") || (it && it.dataset.refresh === "1")) {
      setTimeout(function () { location.reload(); }, 3000);
    }
    window.addEventListener("beforeprint", function () {
      document.querySelectorAll("details").forEach(function (d) { d.open = true; });
      drawAll();
    });
  });
})();
