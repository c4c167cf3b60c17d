(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("armbench-data").textContent);
  var shapes = [], notes = [];
  data.events.forEach(function (ev) {
    var line = {color: "rgba(60,60,60,0.75)", width: 1.2, dash: "dot"};
    if (ev.t_end !== undefined && ev.t_end > ev.t) {
      shapes.push({type: "rect", xref: "x", yref: "paper", x0: ev.t, x1: ev.t_end, y0: 0, y1: 1,
                   fillcolor: "rgba(120,120,120,0.12)", line: {width: 0}, layer: "below"});
    }
    shapes.push({type: "line", xref: "x", yref: "paper", x0: ev.t, x1: ev.t, y0: 0, y1: 1,
                 line: line});
    notes.push({x: ev.t, xref: "x", y: 1, yref: "paper", text: ev.label, showarrow: false,
                xanchor: "left", yanchor: "top", font: {size: 10, color: "#444"}});
  });
  var divs = [];
  var syncing = false;
  data.plots.forEach(function (p) {
    var div = document.getElementById(p.id);
    var traces = p.traces.map(function (tr) {
      return {x: tr.x, y: tr.y, name: tr.name, type: "scatter", mode: "lines",
              line: {color: tr.color, width: 1.4, dash: tr.dash}, hoverlabel: {namelength: -1}};
    });
    var layout = {
      title: {text: p.title, font: {size: 14}, x: 0.01, xanchor: "left"},
      margin: {l: 62, r: 14, t: 36, b: 70},
      xaxis: {title: {text: "t [s]"}, zeroline: false},
      yaxis: {title: {text: p.ylabel}, zeroline: false},
      legend: {orientation: "h", x: 0, y: -0.22, yanchor: "top", font: {size: 11}},
      hovermode: "x",
      shapes: shapes, annotations: notes,
      paper_bgcolor: "#fff", plot_bgcolor: "#fff"
    };
    Plotly.newPlot(div, traces, layout, {responsive: true, displaylogo: false});
    divs.push(div);
  });
  // zooming the time axis of one plot zooms them all, to compare at the same instants
  divs.forEach(function (div) {
    div.on("plotly_relayout", function (ev) {
      if (syncing) { return; }
      var upd = {};
      if (ev["xaxis.range[0]"] !== undefined) {
        upd = {"xaxis.range": [ev["xaxis.range[0]"], ev["xaxis.range[1]"]]};
      } else if (ev["xaxis.autorange"]) {
        upd = {"xaxis.autorange": true};
      } else { return; }
      syncing = true;
      Promise.all(divs.filter(function (d) { return d !== div; })
        .map(function (d) { return Plotly.relayout(d, upd); }))
        .then(function () { syncing = false; }, function () { syncing = false; });
    });
  });
  document.body.setAttribute("data-rendered", String(divs.length));
})();
