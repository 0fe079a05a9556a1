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
    if (el.offsetParent === null) return; // hidden (closed <details>): drawn when opened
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
  function text(el, s) { el.textContent = s; return el; }
  function mk(tag, cls) { var e = document.createElement(tag); if (cls) e.className = cls; return e; }

  function words(zone) {
    if (!zone._words) { try { zone._words = JSON.parse(zone.dataset.tWords || "{}"); } catch (e) { zone._words = {}; } }
    return zone._words;
  }
  function word(zone, prefix, value) { var w = words(zone)[prefix + value]; return w || value; }

  function poll(zone, item, jobId, flightId) {
    var bar = item.querySelector("progress.job"), status = item.querySelector(".status");
    fetch("/jobs/" + encodeURIComponent(jobId) + "/status", { credentials: "same-origin" })
      .then(function (r) { return r.json(); })
      .then(function (j) {
        bar.value = j.progress || 0;
        item.dataset.status = j.status;
        text(status, word(zone, "status_", j.status) + (j.stage ? " · " + word(zone, "stage_", j.stage) : "") + " · " + Math.round(100 * (j.progress || 0)) + " %");
        if (j.status === "succeeded") {
          text(status, zone.dataset.tSucceeded + " ");
          var a = mk("a", "result"); a.href = "/flights/" + encodeURIComponent(flightId);
          status.appendChild(text(a, zone.dataset.tOpen));
          item.classList.add("ok");
        } else if (j.status === "failed") {
          text(status, zone.dataset.tFailed + ": " + (j.error || ""));
          item.classList.add("bad");
        } else {
          setTimeout(function () { poll(zone, item, jobId, flightId); }, 1000);
        }
      })
      .catch(function () { setTimeout(function () { poll(zone, item, jobId, flightId); }, 2000); });
  }

  function showProblems(item, body) {
    var ul = mk("ul", "problems");
    (body.problems || []).slice(0, 50).forEach(function (p) {
      var where = p.member ? p.member + (p.line ? ":" + p.line : "") + (p.column ? " [" + p.column + "]" : "") + " — " : "";
      ul.appendChild(text(mk("li"), where + (p.message || JSON.stringify(p))));
    });
    item.appendChild(ul);
  }

  function uploadOne(zone, file) {
    var list = document.getElementById("upload-list");
    var item = mk("li", "upload");
    item.appendChild(text(mk("span", "name"), file.name + " (" + Math.round(file.size / 1024) + " " + zone.dataset.tKib + ")"));
    var up = mk("progress", "upload"); up.max = 1; up.value = 0; item.appendChild(up);
    var job = mk("progress", "job"); job.max = 1; job.value = 0; item.appendChild(job);
    var status = text(mk("span", "status"), "0 %"); item.appendChild(status);
    list.appendChild(item);
    var fd = new FormData(); fd.append("file", file, file.name);
    var xhr = new XMLHttpRequest();
    xhr.open("POST", "/upload/file");
    xhr.setRequestHeader("X-CSRF-Token", zone.dataset.csrf);
    xhr.setRequestHeader("X-File-Name", encodeURIComponent(file.name));
    xhr.upload.onprogress = function (e) {
      if (e.lengthComputable) { up.value = e.loaded / e.total; text(status, Math.round(100 * up.value) + " %"); }
    };
    xhr.onload = function () {
      var body = {};
      try { body = JSON.parse(xhr.responseText); } catch (e) { body = { detail: xhr.responseText }; }
      up.value = 1;
      if (xhr.status === 200 || xhr.status === 202) {
        item.dataset.flight = body.flight; item.dataset.job = body.job;
        text(status, (body.duplicate ? zone.dataset.tDuplicate + " · " : "") + zone.dataset.tQueued);
        poll(zone, item, body.job, body.flight);
      } else {
        item.classList.add("bad"); item.dataset.status = "rejected";
        text(status, zone.dataset.tRejected + " (" + xhr.status + "): " + (body.detail || ""));
        showProblems(item, body);
      }
    };
    xhr.onerror = function () { item.classList.add("bad"); text(status, zone.dataset.tNetwork); };
    xhr.send(fd);
  }

  function wireUpload() {
    var zone = document.getElementById("dropzone");
    if (!zone) return;
    var input = document.getElementById("file-input");
    function files(list) { Array.prototype.forEach.call(list, function (f) { uploadOne(zone, f); }); }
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
