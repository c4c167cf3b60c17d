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
  // one animated stick figure per run: play/pause and a time slider (plotly frames)
  var arms = 0;
  (data.arms || []).forEach(function (a) {
    var div = document.getElementById(a.id);
    var f0 = a.arm[0];
    var traces = [
      {type: "scatter3d", mode: "lines", name: "reference path", x: a.ref[0], y: a.ref[1],
       z: a.ref[2], line: {color: "#000000", width: 3, dash: "dash"}},
      {type: "scatter3d", mode: "lines", name: "tool path", x: a.tool[0], y: a.tool[1],
       z: a.tool[2], line: {color: a.color, width: 4}},
      {type: "scatter3d", mode: "lines+markers", name: "arm", x: f0[0], y: f0[1], z: f0[2],
       line: {color: "#444444", width: 9}, marker: {size: 4, color: "#222222"}}
    ];
    var frames = a.arm.map(function (fr, k) {
      return {name: String(k), data: [{x: fr[0], y: fr[1], z: fr[2]}], traces: [2]};
    });
    var dt = a.t.length > 1 ? (a.t[a.t.length - 1] - a.t[0]) / (a.t.length - 1) : 0.1;
    var still = {mode: "immediate", frame: {duration: 0, redraw: true}, transition: {duration: 0}};
    var steps = a.t.map(function (t, k) {
      return {label: t.toFixed(2), method: "animate", args: [[String(k)], still]};
    });
    var axis = function (k, name) {
      return {range: a.bounds[k], title: {text: name + " [m]"}, autorange: false};
    };
    var layout = {
      title: {text: a.title, font: {size: 14}, x: 0.01, xanchor: "left"},
      margin: {l: 0, r: 0, t: 64, b: 0},
      legend: {orientation: "h", x: 0, y: 1.02, yanchor: "bottom", font: {size: 11}},
      scene: {aspectmode: "cube", xaxis: axis(0, "x"), yaxis: axis(1, "y"), zaxis: axis(2, "z")},
      updatemenus: [{type: "buttons", showactive: false, direction: "left", x: 0, y: 0,
        xanchor: "left", yanchor: "top", pad: {t: 8, r: 8},
        buttons: [
          {label: "play", method: "animate", args: [null, {fromcurrent: true,
            frame: {duration: Math.max(40, 1000 * dt), redraw: true}, transition: {duration: 0}}]},
          {label: "pause", method: "animate", args: [[null], {mode: "immediate",
            frame: {duration: 0, redraw: false}, transition: {duration: 0}}]}
        ]}],
      sliders: [{active: 0, steps: steps, x: 0.18, len: 0.8, y: 0, yanchor: "top",
        pad: {t: 8}, ticklen: 2, font: {color: "rgba(0,0,0,0)"},
        currentvalue: {prefix: "t = ", suffix: " s", font: {size: 12, color: "#333"}}}],
      paper_bgcolor: "#fff"
    };
    Plotly.newPlot(div, traces, layout, {responsive: true, displaylogo: false})
      .then(function () { return Plotly.addFrames(div, frames); });
    arms += 1;
  });
  document.body.setAttribute("data-arms", String(arms));
  document.body.setAttribute("data-rendered", String(divs.length));
})();
