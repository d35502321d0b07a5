(function () {
  "use strict";
  var imgs = Array.from(document.querySelectorAll("img.figure"));
  window.zerogReport = {figuresDrawn: 0, figuresFailed: [], kind: document.body.dataset.kind};
  imgs.forEach(function (img) {
    function done() {
      if (img.naturalWidth > 0) { window.zerogReport.figuresDrawn += 1; } else { window.zerogReport.figuresFailed.push(img.id); }
    }
    if (img.complete) { done(); } else { img.addEventListener("load", done); img.addEventListener("error", done); }
  });
})();
