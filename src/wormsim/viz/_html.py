"""The page of ``wormsim animate --out worm.html``: inline script, data embedded as JSON, no network."""

TEMPLATE = r"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>__TITLE__</title>
<style>
  body { font-family: system-ui, sans-serif; margin: 16px; color: #222; background: #fff; }
  h1 { font-size: 16px; font-weight: 600; margin: 0 0 8px 0; }
  canvas { border: 1px solid #ccc; display: block; }
  .controls { display: flex; gap: 10px; align-items: center; margin-top: 6px; width: 800px; }
  .controls input[type=range] { flex: 1; }
  .controls span { font-family: monospace; font-size: 13px; min-width: 7em; }
</style>
<script>
  // record script errors where a test (or a curious reader) can see them
  window.addEventListener("error", function (e) {
    var b = document.body || document.documentElement;
    b.setAttribute("data-errors", (b.getAttribute("data-errors") || "") + (e.message || "error") + "; ");
  });
</script>
</head>
<body data-frames-shown="0">
<h1>__TITLE__</h1>
<canvas id="worm" width="800" height="__HEIGHT__" aria-label="animation of the worm"></canvas>
<div class="controls">
  <button id="play" type="button">pause</button>
  <input id="slider" type="range" min="0" max="0" value="0" step="1" aria-label="frame">
  <span id="label"></span>
</div>
<script id="worm-data" type="application/json">__DATA__</script>
<script>
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("worm-data").textContent);
  const canvas = document.getElementById("worm");
  const W = D.view.px[0], H = D.view.px[1], M = D.view.margin;
  const dpr = window.devicePixelRatio || 1;
  canvas.width = W * dpr; canvas.height = H * dpr;
  canvas.style.width = W + "px"; canvas.style.height = H + "px";
  const ctx = canvas.getContext("2d");
  ctx.scale(dpr, dpr);
  const aw = W - M.left - M.right, ah = H - M.top - M.bottom;
  const zmin = D.view.zmin, zmax = D.view.zmax, width = D.view.width;
  const n = D.t.length, rod = D.rod, C = D.colours;
  const slider = document.getElementById("slider"), label = document.getElementById("label");
  const button = document.getElementById("play");
  slider.max = String(n - 1);

  function niceStep(span, count) {
    const raw = span / count, p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const f of [1, 2, 5, 10]) { if (f * p >= raw) return f * p; }
    return 10 * p;
  }
  function fmt(v, step) {
    const digits = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
    return v.toFixed(digits);
  }

  function draw(k) {
    const x0 = D.com[k] - width / 2;
    const X = (x) => M.left + (x - x0) / width * aw;
    const Y = (z) => M.top + (zmax - z) / (zmax - zmin) * ah;
    ctx.clearRect(0, 0, W, H);
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
    ctx.save();
    ctx.beginPath(); ctx.rect(M.left, M.top, aw, ah); ctx.clip();
    // ground, with marks every rod length fixed to the world
    ctx.fillStyle = C.ground; ctx.fillRect(M.left, Y(0), aw, Y(zmin) - Y(0));
    ctx.strokeStyle = "#8C8270"; ctx.lineWidth = 0.8; ctx.beginPath();
    const depth = 0.15 * rod;
    for (let u = Math.floor(x0 / rod) * rod; u <= x0 + width + rod; u += rod) {
      ctx.moveTo(X(u), Y(0)); ctx.lineTo(X(u - depth), Y(-depth));
    }
    ctx.stroke();
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1.2; ctx.beginPath();
    ctx.moveTo(M.left, Y(0)); ctx.lineTo(M.left + aw, Y(0)); ctx.stroke();
    // normal forces: bars below the ground line
    const xs = D.x[k], zs = D.z[k], fn = D.fn[k], ft = D.ft[k], st = D.s[k];
    ctx.strokeStyle = C.normal; ctx.lineWidth = 3; ctx.lineCap = "butt"; ctx.beginPath();
    for (let i = 0; i < xs.length; i++) {
      if (fn[i] > 0) {
        ctx.moveTo(X(xs[i]), Y(0)); ctx.lineTo(X(xs[i]), Y(-Math.min(fn[i] * D.force.scale, D.force.clip)));
      }
    }
    ctx.stroke();
    // friction: arrows along the ground
    const level = -0.5 * rod, head = 0.25 * rod;
    ctx.strokeStyle = C.friction; ctx.lineWidth = 1.8; ctx.beginPath();
    for (let i = 0; i < xs.length; i++) {
      const len = Math.min(Math.abs(ft[i]) * D.force.scale, D.force.clip);
      if (len < 1e-3 * rod) continue;
      const s = ft[i] > 0 ? 1 : -1, tip = xs[i] + s * len, h = Math.min(head, 0.6 * len);
      ctx.moveTo(X(xs[i]), Y(level)); ctx.lineTo(X(tip), Y(level));
      ctx.moveTo(X(tip - s * h), Y(level + 0.5 * h)); ctx.lineTo(X(tip), Y(level));
      ctx.lineTo(X(tip - s * h), Y(level - 0.5 * h));
    }
    ctx.stroke();
    // rods and masses
    ctx.strokeStyle = C.rod; ctx.lineWidth = 2; ctx.lineJoin = "round"; ctx.lineCap = "round"; ctx.beginPath();
    for (let i = 0; i < xs.length; i++) {
      if (i === 0) ctx.moveTo(X(xs[i]), Y(zs[i])); else ctx.lineTo(X(xs[i]), Y(zs[i]));
    }
    ctx.stroke();
    ctx.strokeStyle = "#000"; ctx.lineWidth = 0.6;
    for (let i = 0; i < xs.length; i++) {
      ctx.fillStyle = C.states[Math.max(0, Math.min(2, st[i]))];
      ctx.beginPath(); ctx.arc(X(xs[i]), Y(zs[i]), 4, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    }
    ctx.restore();
    // axes, ticks, labels
    ctx.strokeStyle = "#000"; ctx.lineWidth = 0.8; ctx.strokeRect(M.left, M.top, aw, ah);
    ctx.fillStyle = "#000"; ctx.font = "10px sans-serif";
    const xstep = niceStep(width, 8);
    ctx.textAlign = "center"; ctx.textBaseline = "top"; ctx.beginPath();
    for (let u = Math.ceil(x0 / xstep) * xstep; u <= x0 + width; u += xstep) {
      ctx.moveTo(X(u), M.top + ah); ctx.lineTo(X(u), M.top + ah + 4); ctx.fillText(fmt(u, xstep), X(u), M.top + ah + 6);
    }
    const zstep = niceStep(zmax - zmin, 4);
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (let v = Math.ceil(zmin / zstep) * zstep; v <= zmax; v += zstep) {
      ctx.moveTo(M.left - 4, Y(v)); ctx.lineTo(M.left, Y(v)); ctx.fillText(fmt(v, zstep), M.left - 6, Y(v));
    }
    ctx.stroke();
    ctx.font = "11px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "bottom";
    ctx.fillText("x (m)", M.left + aw / 2, H - 2);
    ctx.save(); ctx.translate(12, M.top + ah / 2); ctx.rotate(-Math.PI / 2); ctx.textBaseline = "middle";
    ctx.fillText("z (m)", 0, 0); ctx.restore();
    // caption and legend
    ctx.font = "13px monospace"; ctx.textAlign = "left"; ctx.textBaseline = "top";
    const sign = D.dist[k] >= 0 ? "+" : "";
    ctx.fillText("t = " + D.t[k].toFixed(2).padStart(6) + " s   distance travelled " + sign
      + D.dist[k].toFixed(3) + " m", M.left, 8);
    ctx.font = "11px sans-serif"; ctx.textBaseline = "middle";
    let lx = W - M.right - 400;
    for (let j = 0; j < 3; j++) {
      ctx.fillStyle = C.states[j]; ctx.strokeStyle = "#000"; ctx.lineWidth = 0.6;
      ctx.beginPath(); ctx.arc(lx + 5, 30, 4, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      ctx.fillStyle = "#000"; ctx.fillText(C.labels[j], lx + 13, 30); lx += 58;
    }
    ctx.strokeStyle = C.normal; ctx.lineWidth = 3; ctx.beginPath(); ctx.moveTo(lx, 30); ctx.lineTo(lx + 16, 30);
    ctx.stroke(); ctx.fillText("normal force", lx + 20, 30); lx += 98;
    ctx.strokeStyle = C.friction; ctx.lineWidth = 1.8; ctx.beginPath(); ctx.moveTo(lx, 30); ctx.lineTo(lx + 16, 30);
    ctx.moveTo(lx + 12, 27); ctx.lineTo(lx + 16, 30); ctx.lineTo(lx + 12, 33); ctx.stroke();
    ctx.fillText("friction", lx + 20, 30);
    ctx.font = "9px sans-serif"; ctx.fillStyle = "#555"; ctx.textAlign = "right"; ctx.textBaseline = "bottom";
    ctx.fillText("force: " + D.force.reference + " N \u2259 " + (2 * rod).toPrecision(3) + " m (clipped at "
      + (D.force.clip / D.force.scale).toPrecision(3) + " N)", M.left + aw - 3, M.top + ah - 3);
    slider.value = String(k);
    label.textContent = "t = " + D.t[k].toFixed(2) + " s";
  }

  let frame = 0, shown = 0, playing = true, timer = null;
  function show(k) {
    draw(k);
    shown += 1;
    document.body.setAttribute("data-frames-shown", String(shown));
    document.title = "__TITLE__ (" + shown + " frames shown)";
  }
  function tick() {
    if (!playing) return;
    show(frame);
    frame = (frame + 1) % n;
    timer = setTimeout(tick, 1000 / D.fps);
  }
  button.addEventListener("click", function () {
    playing = !playing;
    button.textContent = playing ? "pause" : "play";
    if (playing) tick(); else clearTimeout(timer);
  });
  slider.addEventListener("input", function () {
    playing = false; clearTimeout(timer); button.textContent = "play";
    frame = parseInt(slider.value, 10); show(frame);
  });
  document.body.setAttribute("data-frame-count", String(n));
  tick();
})();
</script>
</body>
</html>
"""
