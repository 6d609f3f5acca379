"""One self-contained HTML page of a plan: an interactive map that works offline.

Everything is in the file: the exposure (or hazard) field as an inline PNG, and the
threats, range rings, no-fly zones, routes and candidate topologies as SVG drawn by a
few lines of inline JavaScript (no library, no tiles, no network). Hovering a route shows
the cumulative length and exact exposure at the nearest route point (and its lat/lon
for a geographic scenario); checkboxes toggle the layers and each candidate topology; a
bar chart gives each threat's share of the exposure.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math

import numpy as np

from .io.export import cumulative_profile, jsonable, route_points

__all__ = ["plan_html", "write_html"]

_COLOURS = ["#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]


def _raster(scenario, bounds, size=420):
    """The log density field over ``bounds`` as a base64 PNG (transparent where zero)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib import colormaps
    from matplotlib.image import imsave

    xmin, ymin, xmax, ymax = bounds
    aspect = (ymax - ymin) / (xmax - xmin)
    nx = size if aspect <= 1 else max(2, int(size / aspect))
    ny = max(2, int(nx * aspect))
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny))
    rate = scenario.field.density(np.stack([gx, gy], axis=-1)) if scenario.threats else np.zeros(gx.shape)
    with np.errstate(divide="ignore"):
        logr = np.log10(rate)
    finite = logr[np.isfinite(logr)]
    top = float(np.percentile(finite, 99.5)) if finite.size else 0.0
    norm = np.clip((logr - (top - 6.0)) / 6.0, 0.0, 1.0)
    rgba = colormaps["magma_r"](np.nan_to_num(norm, nan=0.0))
    rgba[..., 3] = np.where(np.isfinite(logr) & (norm > 0), 0.75, 0.0)
    buf = io.BytesIO()
    imsave(buf, rgba[::-1], format="png")
    return base64.b64encode(buf.getvalue()).decode("ascii"), (top - 6.0, top)


def _route_entry(name, result, scenario, colour, primary):
    pts = route_points(result)
    length, exposure = cumulative_profile(result, scenario)
    entry = {"name": name, "colour": colour, "primary": primary, "points": np.asarray(pts).tolist(),
             "length": np.asarray(length).tolist(), "exposure": np.asarray(exposure).tolist(),
             "total": {"exposure": result.exposure, "length": result.length, "objective": result.objective,
                       "status": result.status.name.lower()}}
    if scenario.frame is not None:
        entry["latlon"] = scenario.frame.points_to_geo(pts).tolist()
    if result.detection_probability is not None:
        entry["total"]["detection_probability"] = result.detection_probability
    return entry


def _data(scenario, results):
    """The page's data: bounds, raster, threats, rings, zones, routes, candidates."""
    xmin, ymin, xmax, ymax = scenario.bounds
    png, decades = _raster(scenario, scenario.bounds)
    threats = []
    for t in scenario.threats:
        ring = None
        if t.max_range is not None:
            dz = scenario.altitude - t.elevation
            ring = math.sqrt(max(t.max_range**2 - dz * dz, 0.0)) or None
        threats.append({"id": t.id, "kind": t.kind, "power": t.power, "x": float(t.position[0]),
                        "y": float(t.position[1]), "ring": ring, "keep_out": t.keep_out})
    routes, candidates = [], []
    for k, (name, res) in enumerate(results):
        routes.append(_route_entry(name, res, scenario, _COLOURS[k % len(_COLOURS)], k == 0))
        details = res.details
        for i, rec in enumerate(getattr(details, "candidates", ()) or ()):
            run = rec.refined or rec.coarse
            wp = (run.waypoints if run is not None else rec.candidate.waypoints)
            candidates.append({"name": f"{name}: candidate {i} {list(map(list, rec.candidate.signature))}",
                               "points": np.asarray(wp).tolist(), "pruned": bool(rec.pruned),
                               "objective": float(run.objective if run is not None else rec.candidate.objective)})
    per = {tid: v for tid, v in results[0][1].per_threat_exposure.items()} if results else {}
    return jsonable({
        "title": scenario.name, "bounds": [xmin, ymin, xmax, ymax], "units": scenario.units or "",
        "raster": png, "decades": list(decades), "threats": threats,
        "zones": [{"id": z.id, "points": np.asarray(z.polygon).tolist()} for z in scenario.no_fly],
        "routes": routes, "candidates": candidates, "per_threat": per,
        "objective": scenario.objective,
    })


_CSS = """
body{font:13px/1.35 system-ui,sans-serif;margin:0;display:flex;height:100vh;color:#222}
#map{flex:1;background:#fafafa;position:relative}
#side{width:310px;padding:10px 12px;overflow:auto;border-left:1px solid #ddd;background:#fff}
h1{font-size:15px;margin:0 0 6px} h2{font-size:13px;margin:12px 0 4px}
#tip{position:absolute;pointer-events:none;background:rgba(255,255,255,.95);border:1px solid #888;
padding:4px 6px;border-radius:3px;display:none;font-size:12px;white-space:nowrap}
label{display:block} .sw{display:inline-block;width:12px;height:3px;margin-right:5px;vertical-align:middle}
#bars text{font-size:11px}
"""

_JS = r"""
(function(){
const D = JSON.parse(document.getElementById('plan-data').textContent);
const NS = 'http://www.w3.org/2000/svg';
const [x0,y0,x1,y1] = D.bounds, W = x1-x0, H = y1-y0, S = Math.max(W,H)/700;
function el(tag, attrs, parent){const e=document.createElementNS(NS,tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]); if (parent) parent.appendChild(e); return e;}
const svg = el('svg', {id:'plan-svg', viewBox:`${x0} ${-y1} ${W} ${H}`, width:'100%', height:'100%',
  preserveAspectRatio:'xMidYMid meet'}, document.getElementById('map'));
const root = el('g', {transform:'scale(1,-1)'}, svg);
const layers = {};
function layer(name){ return layers[name] = el('g', {id:'layer-'+name}, root); }
const field = layer('field');
el('image', {href:'data:image/png;base64,'+D.raster, x:x0, y:y0, width:W, height:H,
  transform:`translate(0,${y0+y1}) scale(1,-1)`, preserveAspectRatio:'none'}, field);
el('rect', {x:x0, y:y0, width:W, height:H, fill:'none', stroke:'#999', 'stroke-width':S}, field);
const zones = layer('zones');
for (const z of D.zones) el('polygon', {points:z.points.map(p=>p.join(',')).join(' '), fill:'rgba(0,0,255,.18)',
  stroke:'#0033cc', 'stroke-width':1.5*S, id:'zone-'+z.id}, zones);
const rings = layer('rings');
for (const t of D.threats){
  if (t.ring) el('circle', {cx:t.x, cy:t.y, r:t.ring, fill:'none', stroke:'#d62728', 'stroke-dasharray':`${4*S} ${3*S}`,
    'stroke-width':S}, rings);
  if (t.keep_out) el('circle', {cx:t.x, cy:t.y, r:t.keep_out, fill:'rgba(0,0,255,.18)', stroke:'#0033cc',
    'stroke-width':S}, zones);
}
const cands = layer('candidates');
D.candidates.forEach((c,i)=>{ el('polyline', {id:'candidate-'+i, points:c.points.map(p=>p.join(',')).join(' '),
  fill:'none', stroke:'#777', 'stroke-width':1.2*S, 'stroke-dasharray':c.pruned?`${3*S} ${3*S}`:'none',
  opacity:.8}, cands); });
const routes = layer('routes');
D.routes.forEach((r,i)=>{ el('polyline', {id:'route-'+i, class:'route', points:r.points.map(p=>p.join(',')).join(' '),
  fill:'none', stroke:r.colour, 'stroke-width':(r.primary?3:2)*S, 'stroke-linejoin':'round'}, routes); });
const marks = layer('threats');
for (const t of D.threats){
  const s = 7*S;
  if (t.kind === 'radar') el('polygon', {points:`${t.x},${t.y+s} ${t.x-s},${t.y-s*.8} ${t.x+s},${t.y-s*.8}`,
    fill:'#d62728', stroke:'#fff', 'stroke-width':S, id:'threat-'+t.id}, marks);
  else el('circle', {cx:t.x, cy:t.y, r:s*.8, fill:'#1f77b4', stroke:'#fff', 'stroke-width':S, id:'threat-'+t.id}, marks);
  const lab = el('text', {x:t.x+9*S, y:-(t.y+5*S), transform:'scale(1,-1)', 'font-size':11*S, fill:'#600'}, marks);
  lab.textContent = t.id;
}
if (D.routes.length){ const r = D.routes[0], a = r.points[0], b = r.points[r.points.length-1];
  el('circle', {cx:a[0], cy:a[1], r:5*S, fill:'#000'}, marks);
  el('rect', {x:b[0]-5*S, y:b[1]-5*S, width:10*S, height:10*S, fill:'#000'}, marks); }
// hover: the nearest point of any shown route
const tip = document.getElementById('tip');
svg.addEventListener('mousemove', ev=>{
  const pt = svg.createSVGPoint(); pt.x = ev.clientX; pt.y = ev.clientY;
  const p = pt.matrixTransform(root.getScreenCTM().inverse());
  let best = null;
  D.routes.forEach((r,i)=>{ if (layers.routes.style.display==='none') return;
    r.points.forEach((q,k)=>{ const d = Math.hypot(q[0]-p.x, q[1]-p.y);
      if (!best || d < best.d) best = {d, r, k}; }); });
  if (!best || best.d > 25*S){ tip.style.display='none'; return; }
  const r = best.r, k = best.k;
  let txt = `<b>${r.name}</b><br>length ${r.length[k].toPrecision(6)} ${D.units}<br>exposure ${r.exposure[k].toPrecision(6)}`;
  if (r.latlon) txt += `<br>${r.latlon[k][0].toFixed(6)}, ${r.latlon[k][1].toFixed(6)}`;
  tip.innerHTML = txt; tip.style.display='block';
  tip.style.left = (ev.offsetX+14)+'px'; tip.style.top = (ev.offsetY+10)+'px';
});
svg.addEventListener('mouseleave', ()=>{ tip.style.display='none'; });
// wheel zoom about the cursor
svg.addEventListener('wheel', ev=>{ ev.preventDefault();
  const vb = svg.viewBox.baseVal, f = ev.deltaY > 0 ? 1.15 : 1/1.15;
  const pt = svg.createSVGPoint(); pt.x = ev.clientX; pt.y = ev.clientY;
  const p = pt.matrixTransform(svg.getScreenCTM().inverse());
  vb.x = p.x - (p.x - vb.x)*f; vb.y = p.y - (p.y - vb.y)*f; vb.width *= f; vb.height *= f; }, {passive:false});
// side panel: totals, toggles, legend, bar chart
const side = document.getElementById('side');
function add(tag, text, parent){ const e = document.createElement(tag); if (text) e.textContent = text;
  (parent||side).appendChild(e); return e; }
add('h1', D.title);
for (const r of D.routes){ const p = add('div', '');
  p.innerHTML = `<span class="sw" style="background:${r.colour}"></span><b>${r.name}</b> (${r.total.status}):
  exposure ${r.total.exposure.toPrecision(6)}, length ${r.total.length.toPrecision(6)} ${D.units}` +
  (r.total.detection_probability !== undefined ? `, P(detect) ${r.total.detection_probability.toPrecision(4)}` : ''); }
add('h2', 'Layers');
for (const name of ['field','zones','rings','candidates','routes','threats']){
  const l = add('label', ''); const c = document.createElement('input'); c.type='checkbox'; c.checked=true;
  c.id='toggle-'+name; c.onchange = ()=>{ layers[name].style.display = c.checked ? '' : 'none'; };
  l.appendChild(c); l.appendChild(document.createTextNode(' '+name)); }
if (D.candidates.length){ add('h2', 'Candidate topologies');
  D.candidates.forEach((cd,i)=>{ const l = add('label',''); const c = document.createElement('input');
    c.type='checkbox'; c.checked=true; c.id='toggle-candidate-'+i;
    c.onchange = ()=>{ document.getElementById('candidate-'+i).style.display = c.checked ? '' : 'none'; };
    l.appendChild(c); l.appendChild(document.createTextNode(` ${cd.name}: ${cd.objective.toPrecision(5)}${cd.pruned?' (pruned)':''}`)); }); }
add('h2', 'Legend');
add('div', `field: log10 of the ${D.objective === 'detection' ? 'hazard' : 'exposure'} rate, ${D.decades[0].toFixed(1)} to ${D.decades[1].toFixed(1)} (light to dark)`);
add('div', 'red triangles: radars; blue discs: passive sensors; dashed red: range at the route altitude; blue: no-fly zones and keep-out discs; grey: candidates (dashed: pruned)');
add('h2', 'Exposure by threat');
const ids = Object.keys(D.per_threat), vals = ids.map(k=>D.per_threat[k]), top = Math.max(...vals, 1e-300);
const bar = document.createElementNS(NS, 'svg'); bar.setAttribute('id','bars'); bar.setAttribute('width', 285);
bar.setAttribute('height', 18*ids.length+4); side.appendChild(bar);
ids.forEach((k,i)=>{ const w = Math.max(1, 140*vals[i]/top);
  el('rect', {x:70, y:18*i+2, width:w, height:13, fill:'#d62728', id:'bar-'+k}, bar);
  const t1 = el('text', {x:66, y:18*i+13, 'text-anchor':'end'}, bar); t1.textContent = k;
  const t2 = el('text', {x:74+w, y:18*i+13}, bar); t2.textContent = vals[i].toPrecision(3); });
})();
"""


def plan_html(scenario, results):
    """The HTML page (a string) of ``results``: a PlanResult or a list of (name, PlanResult),
    the first drawn as the plan and with its candidate topologies (``keep_details=True``)."""
    if not isinstance(results, (list, tuple)):
        results = [(results.method, results)]
    data = json.dumps(_data(scenario, list(results)), allow_nan=False).replace("</", "<\\/")
    title = html.escape(f"routeplan: {scenario.name}")
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>"
            f"<style>{_CSS}</style></head><body><div id=\"map\"><div id=\"tip\"></div></div><div id=\"side\"></div>"
            f"<script type=\"application/json\" id=\"plan-data\">{data}</script><script>{_JS}</script></body></html>\n")


def write_html(scenario, results, path):
    """Write :func:`plan_html` to ``path``."""
    from pathlib import Path

    path = Path(path)
    path.write_text(plan_html(scenario, results), encoding="utf-8")
    return path
