// MDLe bank pages: the little JavaScript there is. Browsing works without it;
// it keeps the API token for this tab (sessionStorage), reads uploaded files
// into the submit form, and follows running missions over Server-Sent Events.
"use strict";
(function () {
  var KEY = "mdle-token";

  // Token fields: pre-filled from this tab's storage, saved when a form is sent.
  function tokens() {
    var saved = sessionStorage.getItem(KEY) || "";
    document.querySelectorAll("input[name=token]").forEach(function (input) {
      if (!input.value) input.value = saved;
      if (input.form) {
        input.form.addEventListener("submit", function () {
          if (input.value) sessionStorage.setItem(KEY, input.value);
        });
      }
    });
  }

  // Submit page: a chosen file fills the text area.
  function upload() {
    var file = document.getElementById("file");
    var text = document.getElementById("document");
    if (!file || !text) return;
    file.addEventListener("change", function () {
      var f = file.files && file.files[0];
      if (!f) return;
      f.text().then(function (t) { text.value = t; });
    });
  }

  function fmt(v) {
    return (Math.round(v * 100) / 100).toString();
  }

  // Follows one mission: `el` is any element with data-live="ID"; inside it,
  // [data-field=...] elements are updated.
  function follow(el, reload, draw) {
    var id = el.getAttribute("data-live");
    var src = new EventSource("/v1/missions/" + id + "/events");
    function field(name) { return el.querySelector("[data-field=" + name + "]"); }
    function set(name, text) { var f = field(name); if (f) f.textContent = text; }
    src.addEventListener("status", function (e) {
      var s = JSON.parse(e.data).status;
      var f = field("status");
      if (f) { f.textContent = s; f.className = "status status-" + s; }
    });
    src.addEventListener("progress", function (e) {
      var p = JSON.parse(e.data);
      var bar = field("progress");
      if (bar) { bar.max = p.max_time; bar.value = p.time; }
      set("time", "t = " + fmt(p.time) + " / " + fmt(p.max_time) + " s");
      if (p.atom) set("atom", p.atom);
      if (draw) draw(p.state, p.machine);
      el.setAttribute("data-updates", String(Number(el.getAttribute("data-updates") || 0) + 1));
    });
    src.addEventListener("node", function (e) {
      var n = JSON.parse(e.data);
      if (n.kind === "atom") set("atom", n.name);
      var list = field("events");
      if (list) {
        var li = document.createElement("li");
        li.textContent = n.kind + " " + n.name + ": " + n.reason +
          (n.level === null || n.level === undefined ? "" : " (level " + n.level + ")") +
          " at t = " + fmt(n.end);
        list.insertBefore(li, list.firstChild);
        while (list.children.length > 50) list.removeChild(list.lastChild);
      }
    });
    src.addEventListener("result", function (e) {
      var r = JSON.parse(e.data);
      var f = field("status");
      if (f) { f.textContent = r.status; f.className = "status status-" + r.status; }
      set("outcome", r.outcome || "");
      var bar = field("progress");
      if (bar && r.final_time !== undefined) { bar.value = bar.max ? Math.min(r.final_time, bar.max) : 1; }
      set("time", "ended at t = " + fmt(r.final_time) + " s");
      el.setAttribute("data-ended", r.status);
    });
    src.addEventListener("end", function () {
      src.close();
      if (reload) window.location.reload();
    });
    src.onerror = function () { if (src.readyState === EventSource.CLOSED) el.setAttribute("data-stream", "closed"); };
  }

  // The running mission's position on its picture: a growing path, the robot
  // and its heading (the picture's plot carries its world-to-pixel map).
  function livePicture() {
    var several = document.querySelector("#picture[data-machines]");
    if (several) return liveMachines(several);
    var fig = document.querySelector("#picture[data-pose]");
    var plot = fig && fig.querySelector("svg.plot[data-map]");
    if (!plot) return null;
    var m = plot.getAttribute("data-map").split(" ").map(Number);
    var pose = fig.getAttribute("data-pose").split(" ").map(Number);
    return drawer(plot, m, pose, "#1f6feb", "#f4a261");
  }

  // A mission with several machines: one path and robot per machine, in the
  // colour of its legend line (data-machines: "name color x y th;...").
  function liveMachines(fig) {
    var plot = fig.querySelector("svg.plot[data-map]");
    if (!plot) return null;
    var m = plot.getAttribute("data-map").split(" ").map(Number);
    var byName = {};
    fig.getAttribute("data-machines").split(";").forEach(function (row) {
      var f = row.split(" ");
      var pose = [Number(f[2]), Number(f[3])];
      if (Number(f[4]) >= 0) pose.push(Number(f[4]));
      byName[f[0]] = drawer(plot, m, pose, f[1], f[1]);
    });
    return function (state, machine) {
      var d = byName[machine];
      if (d) d(state);
    };
  }

  // One robot's live drawing on the plot: its path, its disk and its heading.
  function drawer(plot, m, pose, pathColor, robotColor) {
    var NS = "http://www.w3.org/2000/svg";
    var line = document.createElementNS(NS, "polyline");
    line.setAttribute("class", "live-path");
    line.setAttribute("fill", "none");
    line.setAttribute("stroke", pathColor);
    line.setAttribute("stroke-width", "1.6");
    var robot = document.createElementNS(NS, "circle");
    robot.setAttribute("r", "6");
    robot.setAttribute("fill", robotColor);
    robot.setAttribute("class", "live-robot");
    var head = document.createElementNS(NS, "line");
    head.setAttribute("stroke", "#0b3d91");
    head.setAttribute("stroke-width", "2");
    plot.appendChild(line);
    plot.appendChild(robot);
    plot.appendChild(head);
    var points = [], last = null;
    return function (state) {
      var x = m[1] + (state[pose[0]] - m[0]) * m[2];
      var y = m[4] + (state[pose[1]] - m[3]) * m[5];
      if (!isFinite(x) || !isFinite(y)) return;
      if (!last || Math.hypot(x - last[0], y - last[1]) >= 1) {
        points.push(x.toFixed(1) + "," + y.toFixed(1));
        if (points.length > 5000) points.shift();
        line.setAttribute("points", points.join(" "));
        last = [x, y];
      }
      robot.setAttribute("cx", x.toFixed(1));
      robot.setAttribute("cy", y.toFixed(1));
      var th = pose.length > 2 ? state[pose[2]] : null;
      if (th !== null && isFinite(th)) {
        head.setAttribute("x1", x.toFixed(1));
        head.setAttribute("y1", y.toFixed(1));
        head.setAttribute("x2", (x + 16 * Math.cos(th)).toFixed(1));
        head.setAttribute("y2", (y - 16 * Math.sin(th)).toFixed(1));
      }
    };
  }

  // The missions table: every running row over one stream (/missions/live).
  function followRows(rows) {
    if (!rows.length) return;
    var byId = {};
    rows.forEach(function (r) { byId[r.getAttribute("data-live")] = r; });
    var src = new EventSource("/missions/live?ids=" + Object.keys(byId).join(","));
    function row(e) { var d = JSON.parse(e.data); return [byId[String(d.id)], d]; }
    function set(el, name, text) { var f = el.querySelector("[data-field=" + name + "]"); if (f) f.textContent = text; }
    src.addEventListener("progress", function (e) {
      var x = row(e), el = x[0], p = x[1];
      if (!el) return;
      var bar = el.querySelector("[data-field=progress]");
      if (bar) { bar.max = p.max_time; bar.value = p.time; }
      set(el, "time", "t = " + fmt(p.time) + " / " + fmt(p.max_time) + " s");
      if (p.atom) set(el, "atom", p.atom);
      el.setAttribute("data-updates", String(Number(el.getAttribute("data-updates") || 0) + 1));
    });
    src.addEventListener("node", function (e) {
      var x = row(e);
      if (x[0] && x[1].kind === "atom") set(x[0], "atom", x[1].name);
    });
    function status(el, st) {
      var f = el.querySelector("[data-field=status]");
      if (f && st) { f.textContent = st; f.className = "status status-" + st; }
    }
    src.addEventListener("status", function (e) { var x = row(e); if (x[0]) status(x[0], x[1].status); });
    src.addEventListener("finished", function (e) {
      var x = row(e), el = x[0], d = x[1];
      if (!el) return;
      status(el, d.status);
      set(el, "outcome", d.outcome || "");
      set(el, "time", "ended");
      el.setAttribute("data-ended", d.status || "");
    });
    src.addEventListener("end", function () { src.close(); });
  }

  function live() {
    followRows(Array.prototype.slice.call(document.querySelectorAll("tr[data-live]")));
    // Browsers allow six connections per server over HTTP/1.1: follow at most
    // four missions one by one, leaving room for the page's own requests.
    var els = Array.prototype.slice.call(document.querySelectorAll("[data-live]:not(tr)"), 0, 4);
    var draw = document.getElementById("live") ? livePicture() : null;
    els.forEach(function (el) { follow(el, el.hasAttribute("data-reload"), el.id === "live" ? draw : null); });
  }

  document.addEventListener("DOMContentLoaded", function () {
    tokens();
    upload();
    live();
  });
})();
