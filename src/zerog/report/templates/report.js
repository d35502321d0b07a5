(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("zerog-data").textContent);
  window.zerogReport = {figuresDrawn: 0, figuresFailed: [], sceneFrame: -1};
  var config = {responsive: true, displaylogo: false, showLink: false, showSendToCloud: false,
                modeBarButtonsToRemove: ["sendDataToCloud"], toImageButtonOptions: {format: "png"}};
  data.figures.forEach(function (f) {
    var el = document.getElementById(f.id);
    if (!el) { return; }
    f.figure.data.forEach(function (tr) { if (tr.x === "@t") { tr.x = data.t; } });
    try {
      Plotly.newPlot(el, f.figure.data, f.figure.layout, config).then(function () {
        window.zerogReport.figuresDrawn += 1;
      });
    } catch (err) {
      window.zerogReport.figuresFailed.push(f.id);
      el.textContent = "this figure could not be drawn: " + err;
    }
  });

  var S = data.scene;
  var canvas = document.getElementById("scene");
  if (!S || !canvas) { return; }
  var ctx = canvas.getContext("2d");
  var slider = document.getElementById("slider");
  var label = document.getElementById("time-label");
  var play = document.getElementById("play");
  var ex = document.getElementById("exaggerate");
  var nF = S.t.length, n = S.joints;
  slider.max = String(nF - 1);
  var view = {az: -0.9, el: 0.45, zoom: 1.0};
  var frame = 0, timer = null;

  // the centre of the drawing: the middle of every origin over the run (and the rig's top)
  var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  function grow(p) { for (var k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); } }
  for (var f = 0; f < nF; f++) { for (var i = 0; i <= n; i++) { grow(S.origins[f].slice(3 * i, 3 * i + 3)); } }
  if (S.rig) { grow([S.rig.pivot[0], S.rig.pivot[1], S.rig.top]); }
  var centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
  var size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], S.reach, 1e-3);

  function project(p) {
    var x = p[0] - centre[0], y = p[1] - centre[1], z = p[2] - centre[2];
    var ca = Math.cos(view.az), sa = Math.sin(view.az), ce = Math.cos(view.el), se = Math.sin(view.el);
    var xr = ca * x - sa * y, yr = sa * x + ca * y;
    var u = xr, v = ce * z - se * yr;
    var s = view.zoom * 0.8 * Math.min(canvas.width, canvas.height) / size;
    return [canvas.width / 2 + s * u, canvas.height / 2 - s * v];
  }
  function seg(a, b, color, width, dash) {
    var A = project(a), B = project(b);
    ctx.beginPath(); ctx.setLineDash(dash || []); ctx.strokeStyle = color; ctx.lineWidth = width;
    ctx.moveTo(A[0], A[1]); ctx.lineTo(B[0], B[1]); ctx.stroke(); ctx.setLineDash([]);
  }
  function dot(p, color, r) {
    var A = project(p); ctx.beginPath(); ctx.fillStyle = color; ctx.arc(A[0], A[1], r, 0, 2 * Math.PI); ctx.fill();
  }
  function pt(arr, i) { return [arr[3 * i], arr[3 * i + 1], arr[3 * i + 2]]; }

  function draw() {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#fcfcff"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    // the floor grid at the base's height
    var zf = lo[2], g = size;
    for (var k = -4; k <= 4; k++) {
      seg([centre[0] + k * g / 8, centre[1] - g / 2, zf], [centre[0] + k * g / 8, centre[1] + g / 2, zf], "#e6e6ee", 1);
      seg([centre[0] - g / 2, centre[1] + k * g / 8, zf], [centre[0] + g / 2, centre[1] + k * g / 8, zf], "#e6e6ee", 1);
    }
    var O = S.origins[frame], Z = S.zaxes[frame], C = S.coms[frame];
    // world axes at frame 0
    var o0 = pt(O, 0), a = 0.15 * size;
    seg(o0, [o0[0] + a, o0[1], o0[2]], "#d62728", 1.5); seg(o0, [o0[0], o0[1] + a, o0[2]], "#2ca02c", 1.5);
    seg(o0, [o0[0], o0[1], o0[2] + a], "#1f77b4", 1.5);
    for (var i = 0; i < n; i++) { seg(pt(O, i), pt(O, i + 1), "#333344", 6); }
    for (i = 0; i <= n; i++) {
      var p = pt(O, i), z = pt(Z, i), h = 0.06 * size;
      seg([p[0] - h * z[0], p[1] - h * z[1], p[2] - h * z[2]], [p[0] + h * z[0], p[1] + h * z[1], p[2] + h * z[2]], "#ff7f0e", 4);
      dot(p, "#111111", 3.5);
    }
    for (i = 0; i < n; i++) { dot(pt(C, i), "#9467bd", 5); }
    if (S.rig) {
      var R = S.rig, psi = R.psi[frame], top = R.top, piv = [R.pivot[0], R.pivot[1], top];
      var factor = ex ? Math.max(1, Number(ex.value) || 1) : 1;
      var far = 0;
      var m = R.links.length;
      for (i = 0; i < m; i++) {
        var cx = R.carriages[frame][2 * i] - R.pivot[0], cy = R.carriages[frame][2 * i + 1] - R.pivot[1];
        far = Math.max(far, Math.sqrt(cx * cx + cy * cy));
      }
      var bl = 1.15 * far + 0.05 * size;
      seg([R.pivot[0], R.pivot[1], lo[2]], piv, "#777777", 3);  // the boom's mast
      seg(piv, [R.pivot[0] + bl * Math.cos(psi), R.pivot[1] + bl * Math.sin(psi), top], "#555555", 5);  // the boom
      for (i = 0; i < m; i++) {
        var c = [R.carriages[frame][2 * i], R.carriages[frame][2 * i + 1], top];
        var q = pt(R.points[frame], i);
        var d = [c[0] + (factor - 1) * (c[0] - q[0]), c[1] + (factor - 1) * (c[1] - q[1]), top];
        if (factor > 1) { seg(c, d, "#17becf", 1.5, [5, 4]); }
        var w = 0.03 * size;
        seg([d[0] - w * Math.cos(psi), d[1] - w * Math.sin(psi), top], [d[0] + w * Math.cos(psi), d[1] + w * Math.sin(psi), top], "#17becf", 9);  // carriage
        seg([d[0], d[1], top], [d[0], d[1], top + 0.08 * size], "#8c564b", 4);  // unloader above it
        dot([d[0], d[1], top + 0.08 * size], "#8c564b", 5);
        seg(d, q, "#1f77b4", 1.5);  // the cable
        dot(q, "#e377c2", 4);
      }
    }
    label.textContent = "t = " + S.t[frame].toFixed(3) + " s";
    window.zerogReport.sceneFrame = frame;
  }
  function setFrame(k) { frame = Math.max(0, Math.min(nF - 1, k)); slider.value = String(frame); draw(); }
  slider.addEventListener("input", function () { setFrame(Number(slider.value)); });
  if (ex) { ex.addEventListener("input", draw); }
  play.addEventListener("click", function () {
    if (timer) { clearInterval(timer); timer = null; play.textContent = "play"; return; }
    if (frame >= nF - 1) { setFrame(0); }
    play.textContent = "pause";
    timer = setInterval(function () {
      if (frame >= nF - 1) { clearInterval(timer); timer = null; play.textContent = "play"; return; }
      setFrame(frame + 1);
    }, 40);
  });
  var drag = null;
  canvas.addEventListener("mousedown", function (e) { drag = [e.clientX, e.clientY, view.az, view.el]; });
  window.addEventListener("mouseup", function () { drag = null; });
  window.addEventListener("mousemove", function (e) {
    if (!drag) { return; }
    view.az = drag[2] - (e.clientX - drag[0]) * 0.01;
    view.el = Math.max(-1.5, Math.min(1.5, drag[3] + (e.clientY - drag[1]) * 0.01));
    draw();
  });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault(); view.zoom *= Math.exp(-e.deltaY * 0.001); draw();
  }, {passive: false});
  draw();
})();
