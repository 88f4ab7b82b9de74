(function () {
  "use strict";
  var errors = [];
  function showErrors() {
    var box = document.getElementById("js-errors");
    if (box) { box.textContent = errors.join("\n"); box.hidden = errors.length === 0; }
  }
  window.onerror = function (message, source, line, column) {
    errors.push(String(message) + " at " + String(source) + ":" + line + ":" + column);
    showErrors();
    return false;
  };
  window.addEventListener("unhandledrejection", function (event) {
    errors.push("unhandled rejection: " + String(event.reason));
    showErrors();
  });
  document.addEventListener("DOMContentLoaded", function () {
    var toggle = document.getElementById("toggle-sources");
    if (toggle) {
      toggle.addEventListener("click", function () {
        var open = toggle.textContent.indexOf("show") === 0;
        document.querySelectorAll("details.src").forEach(function (d) { d.open = open; });
        toggle.textContent = open ? "hide all sources" : "show all sources";
      });
    }
    var filter = document.getElementById("feature-filter");
    if (filter) {
      filter.addEventListener("input", function () {
        var needle = filter.value.toLowerCase();
        document.querySelectorAll("table.library tbody tr").forEach(function (row) {
          row.hidden = needle !== "" && row.textContent.toLowerCase().indexOf(needle) < 0;
        });
      });
    }
    showErrors();
    document.body.dataset.loaded = "yes";
  });
})();
